"""Fixed-step integrators of the device models, built once and reused.

The bristle equation ``zdot = v - a(v) z`` is stiff: its rate
``a = sigma0 |v| / g(v)`` reaches thousands of 1/s at high velocity or low
actuation. An explicit Runge-Kutta step would need a step far below the
sampling interval. We integrate it instead with the **exponential (exact
linear) step**: over a step of length ``tau`` the coefficients are frozen at
the mid-step velocity and the linear equation is solved exactly,

    z(t + tau) = z exp(-a tau) + v tau phi(a tau),   phi(y) = (1 - exp(-y)) / y,

which is unconditionally stable, exact for constant velocity and second-order
accurate otherwise. The step can therefore be the sampling interval of the
test (100 Hz to 1 kHz) whatever the stiffness.

A reversal inside a step is located at the zero crossing of the (linearly
interpolated) velocity; the step is split there, the latch is updated from the
state at the crossing, and the rest of the step follows. Splitting is written
branch-free (a 0/1 flag and a fraction), so one CasADi Function serves every
step and the whole history is one ``mapaccum``.

Two drivers use the same step:

* ``detect="flags"``: reversal flags, fractions and directions are inputs,
  computed beforehand from the displacement (use (a): lab tests).
* ``detect="velocity"``: the step detects a reversal itself from the sign of
  the stroke velocity against the latched direction (use (b): device block).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.signal import savgol_filter

from mfdopt.errors import InputError, SolverError
from mfdopt.models.friction import DeviceModel, Smoothing
from mfdopt.models.parameters import ParameterSet
from mfdopt.simulate.reversals import find_reversals

#: number of scalar inputs of one step: x0, x1, v0, v1, u, flag, frac, new_dir, h
N_STEP_INPUTS = 9


def _phi(y):
    """``(1 - exp(-y)) / y`` with its series near 0."""
    ysafe = ca.fmax(y, 1e-12)
    return ca.if_else(y > 1e-8, -ca.expm1(-ysafe) / ysafe, 1 - 0.5 * y)


def bristle_advance(model: DeviceModel, z, v_mid, theta, u, tau):
    """Exponential step of the bristle state over ``tau`` [s] at frozen velocity ``v_mid``."""
    if model.nz == 0:
        return z
    a = model.decay_rate(v_mid, theta, u)
    y = a * tau
    return z * ca.exp(-y) + v_mid * tau * _phi(y)


def build_step(model: DeviceModel, detect: str = "flags") -> ca.Function:
    """One integration step of a device model as a CasADi Function.

    Parameters
    ----------
    model : DeviceModel
        Symbolic device definition.
    detect : {"flags", "velocity"}
        Where reversals come from (see module docstring).

    Returns
    -------
    casadi.Function
        ``step(state, inp, theta) -> (state_next, out)`` with
        ``state = [z; latch]``, ``inp`` the :data:`N_STEP_INPUTS` scalars
        ``[x0, x1, v0, v1, u, flag, frac, new_dir, h]`` (``flag``, ``frac``
        and ``new_dir`` ignored when ``detect="velocity"``) and
        ``out = [force [N], stage, z]`` at the end of the step.
    """
    nz, nl = model.nz, model.nlatch
    state = ca.SX.sym("state", nz + nl)
    inp = ca.SX.sym("inp", N_STEP_INPUTS)
    theta = ca.SX.sym("theta", model.np)
    # casadi slices a 1-vector to 1x0 with [:0]; build the empty state explicitly
    z0 = state[:nz] if nz else ca.SX(0, 1)
    latch0 = state[nz:]
    x0, x1, v0, v1, u, flag, frac, new_dir, h = (inp[i] for i in range(N_STEP_INPUTS))
    d_idx = model.latch_names.index("d_r")
    if detect == "velocity":
        d_r = latch0[d_idx]
        flag = ca.if_else(d_r * v1 < 0, 1, 0)
        frac = ca.if_else(flag > 0, v0 / ca.if_else(v0 - v1 == 0, 1, v0 - v1), 1)
        frac = ca.fmin(ca.fmax(frac, 0), 1)
        new_dir = -d_r
    elif detect != "flags":
        raise ValueError("detect must be 'flags' or 'velocity'")
    frac_eff = flag * frac + (1 - flag)
    tau1 = frac_eff * h
    tau2 = h - tau1
    # cubic Hermite interpolation: exact at both ends, third order inside, so
    # the latched stroke at a reversal (an extremum) is not cut by the chord
    th_ = frac_eff
    xs = (
        (2 * th_**3 - 3 * th_**2 + 1) * x0
        + (th_**3 - 2 * th_**2 + th_) * h * v0
        + (-2 * th_**3 + 3 * th_**2) * x1
        + (th_**3 - th_**2) * h * v1
    )
    vs = v0 + frac_eff * (v1 - v0)
    z_s = bristle_advance(model, z0, 0.5 * (v0 + vs), theta, u, tau1)
    latch_rev = model.on_reversal(z_s, xs, vs, latch0, theta, u, new_dir)
    latch1 = flag * latch_rev + (1 - flag) * latch0
    z1 = bristle_advance(model, z_s, 0.5 * (vs + v1), theta, u, tau2)
    f1 = model.force(z1, x1, v1, latch1, theta, u)
    stage = model.stage(z1, x1, v1, latch1, theta, u)
    zout = z1[0] if nz else ca.SX(0)
    return ca.Function(
        f"{model.name}_step_{detect}",
        [state, inp, theta],
        [ca.vertcat(z1, latch1), ca.vertcat(f1, stage, zout)],
        ["state", "inp", "theta"],
        ["state_next", "out"],
    )


def build_initial_state(model: DeviceModel) -> ca.Function:
    """``init(x0, f0, dir0, u0, theta) -> state``: force ``f0`` held, shoes centred."""
    x0, f0, d0, u0 = (ca.SX.sym(n) for n in ("x0", "f0", "dir0", "u0"))
    theta = ca.SX.sym("theta", model.np)
    st = ca.vertcat(model.initial_z(f0, theta, u0), model.initial_latch(x0, f0, d0, theta))
    return ca.Function(f"{model.name}_init", [x0, f0, d0, u0, theta], [st])


@dataclass(frozen=True)
class DriveInput:
    """Displacement-driven input of a device test, ready for the step Function.

    Attributes
    ----------
    time : array [s]
    displacement : array [m]
    velocity : array [m/s]
    actuation : array [Pa or N]
        Actuation per sample (held over each step).
    flags : array of {0, 1}
        1 on the step (k-1 -> k) that contains a reversal.
    fractions : array
        Where in that step the reversal lies (0..1).
    directions : array of {-1, +1}
        Direction of motion after the reversal of that step.
    initial_direction : int
        Direction of motion at the start.
    """

    time: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray
    actuation: np.ndarray
    flags: np.ndarray
    fractions: np.ndarray
    directions: np.ndarray
    initial_direction: int

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time.size)

    def step_inputs(self) -> np.ndarray:
        """Matrix of step inputs, one column per step (``N_STEP_INPUTS x (n-1)``)."""
        x, v, t = self.displacement, self.velocity, self.time
        return np.vstack(
            [
                x[:-1],
                x[1:],
                v[:-1],
                v[1:],
                self.actuation[:-1],
                self.flags[1:],
                self.fractions[1:],
                self.directions[1:],
                np.diff(t),
            ]
        )


def smoothing_window(time: np.ndarray, window_s: float = 0.1) -> int:
    """Odd Savitzky-Golay window length [samples] for ``window_s`` [s], at least 7."""
    dt = float(np.median(np.diff(time)))
    return max(7, int(round(window_s / dt)) | 1)


def reversal_threshold(raw: np.ndarray, smoothed: np.ndarray) -> float:
    """Travel hysteresis [m] for turning points of a measured stroke.

    Six times the robust noise level of the raw signal around its smoothed
    version (median absolute deviation), at least 5 micrometres: small enough
    to keep the partial reversals of an earthquake test, large enough that
    noise makes no false ones.
    """
    r = np.asarray(raw, float) - np.asarray(smoothed, float)
    sigma = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    return max(6.0 * sigma, 5e-6)


def _refine_reversals(rev_index, rev_dir, v):
    """Move each turning point to the nearest sign change of the velocity.

    Returns the sample after each crossing and where in the step (0..1) it lies.
    """
    steps, fracs = [], []
    n = v.size
    for i, d in zip(rev_index, rev_dir, strict=True):
        # a crossing into direction d: v[k-1] * d <= 0 < v[k] * d
        lo, hi = max(1, i - 200), min(n - 1, i + 200)
        k = np.arange(lo, hi + 1)
        ok = (v[k - 1] * d <= 0) & (v[k] * d > 0)
        if not ok.any():
            steps.append(max(i, 1))
            fracs.append(1.0)
            continue
        kk = k[ok][np.argmin(np.abs(k[ok] - i))]
        den = v[kk - 1] - v[kk]
        steps.append(int(kk))
        fracs.append(float(np.clip(v[kk - 1] / den, 0.0, 1.0)) if den != 0 else 1.0)
    return np.asarray(steps, int), np.asarray(fracs)


def noise_level(x: np.ndarray) -> float:
    """Robust RMS of white noise on a smooth signal, from its second differences."""
    d2 = np.diff(np.asarray(x, float), 2)
    return 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / np.sqrt(6.0)


#: candidate smoothing windows [s], from light to heavy
SMOOTHING_WINDOWS = (0.05, 0.1, 0.2, 0.4)


def adaptive_window(time: np.ndarray, x: np.ndarray) -> int:
    """Savitzky-Golay window [samples] adapted to the noise of ``x``.

    The heaviest candidate of :data:`SMOOTHING_WINDOWS` whose removed part is
    still consistent with noise alone (RMS below 1.2 times the noise level
    from second differences): it smooths as much as the signal allows, so the
    noise left in the stroke, which biases the friction levels through the
    nonlinear model, is as small as possible without cutting real motion.
    """
    sigma = noise_level(x)
    best = smoothing_window(time, SMOOTHING_WINDOWS[0])
    if sigma <= 0:
        return best
    for w_s in SMOOTHING_WINDOWS:
        win = smoothing_window(time, w_s)
        if x.size <= 2 * win:
            break
        removed = x - savgol_filter(x, win, 3)
        if float(np.sqrt(np.mean(removed**2))) > 1.2 * sigma:
            break
        best = win
    return best


def drive_from_samples(
    time: np.ndarray,
    displacement: np.ndarray,
    velocity: np.ndarray | None = None,
    actuation: float | np.ndarray = 0.0,
    *,
    threshold: float | None = None,
    smooth: bool = True,
) -> DriveInput:
    """Build a :class:`DriveInput` from a measured displacement history.

    Measured strokes carry sensor noise. When ``smooth`` is true the model is
    driven by the Savitzky-Golay smoothed displacement (cubic, window chosen by
    :func:`adaptive_window`) and, if no velocity is given, its derivative.
    Turning points are found on
    that signal with a travel hysteresis ``threshold`` [m] (default from
    :func:`reversal_threshold`: a few times the noise left after smoothing,
    so that small partial reversals count) and then placed at the zero
    crossing of the velocity next to them, inside the step: at a slow reversal
    the displacement is flat and its noisy extremum sample can be far from the
    real turning point.

    Parameters
    ----------
    time : array [s]
    displacement : array [m]
    velocity : array [m/s], optional
        Measured velocity; derived from the displacement when absent.
    actuation : float or array [Pa or N]
    threshold : float [m], optional
    smooth : bool
        Smooth the displacement before use.
    """
    t = np.asarray(time, dtype=float)
    x = np.asarray(displacement, dtype=float)
    win = adaptive_window(t, x) if smooth else 0
    if smooth and x.size > win:
        x = savgol_filter(x, win, 3)
    if velocity is None:
        dt = float(np.median(np.diff(t)))
        v = savgol_filter(x, win, 3, deriv=1, delta=dt) if win else np.gradient(x, t)
        velocity = v
    v = np.asarray(velocity, float)
    u = np.broadcast_to(np.asarray(actuation, dtype=float), t.shape).astype(float)
    if threshold is None:
        threshold = reversal_threshold(np.asarray(displacement, float), x)
    rev = find_reversals(x, threshold)
    keep = rev.index > 0
    steps, fracs = _refine_reversals(rev.index[keep], rev.direction[keep], v)
    flags = np.zeros(t.size)
    dirs = np.zeros(t.size)
    frac = np.ones(t.size)
    flags[steps] = 1.0
    dirs[steps] = rev.direction[keep]
    frac[steps] = fracs
    return DriveInput(t, x, v, u, flags, frac, dirs, rev.initial_direction)


def drive_from_function(
    time: np.ndarray, displacement, velocity, actuation: float | np.ndarray = 0.0
) -> DriveInput:
    """Build a :class:`DriveInput` from analytic displacement and velocity functions.

    Reversals are the sign changes of the velocity, located inside the step by
    linear interpolation.

    Parameters
    ----------
    time : array [s]
    displacement, velocity : callables of time returning [m] and [m/s]
    actuation : float or array [Pa or N]
    """
    t = np.asarray(time, dtype=float)
    x = np.asarray(displacement(t), dtype=float)
    v = np.asarray(velocity(t), dtype=float)
    u = np.broadcast_to(np.asarray(actuation, dtype=float), t.shape).astype(float)
    d0 = 1 if v[np.argmax(np.abs(v) > 0)] >= 0 else -1
    flags = np.zeros(t.size)
    fracs = np.ones(t.size)
    dirs = np.zeros(t.size)
    direction = d0
    for k in range(1, t.size):
        if direction * v[k] < 0:
            flags[k] = 1
            fracs[k] = v[k - 1] / (v[k - 1] - v[k]) if v[k - 1] != v[k] else 1.0
            direction = -direction
            dirs[k] = direction
    return DriveInput(t, x, v, u, flags, fracs, dirs, d0)


@dataclass(frozen=True)
class DeviceResponse:
    """Simulated device response.

    Attributes
    ----------
    time : array [s]
    displacement : array [m]
    velocity : array [m/s]
    force : array [N]
    stage : array
        Diagnostic stage (1, 2, 3) per sample.
    z : array [m]
        Bristle state.
    """

    time: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray
    force: np.ndarray
    stage: np.ndarray
    z: np.ndarray


class DeviceSimulator:
    """Displacement-driven simulator of one device model.

    The step Function is built at construction; the ``mapaccum`` over a given
    number of steps is built on first use and cached, so repeated simulations
    (identification, campaigns) reuse compiled graphs.

    Parameters
    ----------
    model : str or DeviceModel
        Model name or definition.
    smoothing : Smoothing, optional
        Branch widths, when ``model`` is a name.
    """

    def __init__(self, model: str | DeviceModel, smoothing: Smoothing | None = None) -> None:
        self.model = model if isinstance(model, DeviceModel) else DeviceModel(model, smoothing)
        self.step = build_step(self.model, "flags")
        self.init = build_initial_state(self.model)
        self._sims: dict[int, ca.Function] = {}

    def trajectory_function(self, n_steps: int) -> ca.Function:
        """``sim(state0, inputs, theta) -> (states, outs)`` over ``n_steps`` steps."""
        if n_steps not in self._sims:
            self._sims[n_steps] = self.step.mapaccum(f"{self.model.name}_sim", n_steps)
        return self._sims[n_steps]

    def initial_state(self, drive: DriveInput, theta, f0: float = 0.0):
        """Initial state vector for ``drive`` holding force ``f0`` [N]."""
        return self.init(
            drive.displacement[0], f0, drive.initial_direction, drive.actuation[0], theta
        )

    def simulate(
        self, params: ParameterSet | np.ndarray, drive: DriveInput, *, f0: float = 0.0
    ) -> DeviceResponse:
        """Simulate the device along ``drive``.

        Parameters
        ----------
        params : ParameterSet or array
            Parameters (vector in model order when an array) [SI].
        drive : DriveInput
            Displacement history and reversal flags.
        f0 : float [N]
            Force held at the start (e.g. the first measured force).
        """
        if isinstance(params, ParameterSet):
            if params.model != self.model.name:
                raise InputError(
                    f"parameter set {params.name!r} is for model {params.model}, "
                    f"not {self.model.name}; pick a matching set or model"
                )
            theta = np.asarray(params.vector())
        else:
            theta = np.asarray(params, dtype=float)
        if drive.n < 2:
            raise InputError("a simulated test needs at least two samples")
        st0 = self.initial_state(drive, theta, f0)
        sim = self.trajectory_function(drive.n - 1)
        _, outs = sim(st0, drive.step_inputs(), theta)
        outs = np.asarray(outs)
        f_init = float(self._force0(st0, drive, theta))
        force = np.concatenate([[f_init], outs[0]])
        if not np.all(np.isfinite(force)):
            k = int(np.argmax(~np.isfinite(force)))
            raise SolverError(
                f"device simulation produced a non-finite force at t = {drive.time[k]:.4g} s; "
                "check the parameters (sigma0 > 0, vs > 0) and the input"
            )
        stage = np.concatenate([[1.0], outs[1]])
        z = np.concatenate([[float(np.asarray(st0)[0, 0]) if self.model.nz else 0.0], outs[2]])
        return DeviceResponse(drive.time, drive.displacement, drive.velocity, force, stage, z)

    def _force0(self, st0, drive: DriveInput, theta):
        if not hasattr(self, "_f0fun"):
            m = self.model
            st = ca.SX.sym("st", m.nz + m.nlatch)
            x, v, u = ca.SX.sym("x"), ca.SX.sym("v"), ca.SX.sym("u")
            th = ca.SX.sym("th", m.np)
            z = st[: m.nz] if m.nz else ca.SX(0, 1)
            f = m.force(z, x, v, st[m.nz :], th, u)
            self._f0fun = ca.Function("force0", [st, x, v, u, th], [f])
        return self._f0fun(st0, drive.displacement[0], drive.velocity[0], drive.actuation[0], theta)
