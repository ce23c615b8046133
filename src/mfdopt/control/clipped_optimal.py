"""Clipped-optimal control (Dyke, Spencer, Sain, Carlson 1996) as a symbolic law.

Design (from a :class:`~mfdopt.control.context.ControllerContext`)
-------------------------------------------------------------------
1. **LQR on the structure** with the device forces ``F`` as inputs
   (``sdot = A s + B Lam F``). The regulated output ``z = Cz s + Dz F`` is a
   list of named outputs, each divided by its scale so that every weight is
   dimensionless (:class:`~mfdopt.control.clipped_optimal_settings.ClippedOptimalSettings`:
   story drifts or drift ratios, floor displacements and velocities relative
   to the ground, absolute floor accelerations ``A[n:] s + (B Lam)[n:] F``
   under ground motion, device forces), and the forces are scaled by each
   device's force scale ``F_ref`` (:func:`mfdopt.control.semiactive.reference_force`)::

       J = int  sum_i w_i (z_i / s_i)^2 + sum_j r_j (F_j / F_ref,j)^2  dt

   giving ``Q = Cz' W Cz``, ``N = Cz' W Dz``, ``R = Dz' W Dz + diag(r_j / F_ref,j^2)``,
   solved by ``control.lqr`` (python-control). Desired forces
   ``f_des = -K s_hat``. The default design [OURS, :class:`LQRWeights`]
   weighs the story drift ratios (``q_d = 1``) and the accelerations in g
   (``q_a = 0``) with ``r = 1e-4``::

       J = int  q_d |drift ratios|^2 + q_a |a_abs / g|^2 + r |F / F_ref|^2  dt

2. **Kalman filter** on the measured channels (absolute floor accelerations,
   device strokes, device forces, as in Dyke et al.), discretised at the
   control period: ``Ad = expm(A dt)``, ``Bd`` the zero-order hold of ``F``;
   the ground acceleration is the process noise (white, intensity ``q_g``
   [m^2/s^3], discretised as ``G q_g G' dt``) and every channel has an
   independent measurement noise ``r_y`` (per unit of each channel kind). The
   direct feedthrough of the ground acceleration into the accelerometers is
   left in the measurement noise (its correlation with the process noise is
   ignored) [decision, as in Dyke et al.]. The a priori covariance ``P`` comes
   from ``scipy.linalg.solve_discrete_are``; the current-estimate gain is
   ``Lc = P C' (C P C' + R)^-1``.
3. **Law** at each control period, with the measured device forces ``Fm``
   (channels ``force:j``, required)::

       s_k|k   = c + Lc (y - Cy c - DyF Fm)       (c = s_k|k-1, the state of the law)
       f_des   = -K s_k|k
       command = semi-active rule (clipping, bang-bang by default)
       c_next  = Ad s_k|k + Bd Fm

Settings [decision]
-------------------
A design is chosen by one
:class:`~mfdopt.control.clipped_optimal_settings.ClippedOptimalSettings`
(outputs and weights, control weight, measured channels, Kalman noise,
semi-active rule and command limits), read from TOML by
:func:`~mfdopt.control.clipped_optimal_settings.load_clipped_optimal_settings`.
``design_clipped_optimal(ctx, settings)`` requires the context's sensors to
be exactly ``settings.sensors`` (run the engine with them); without settings
(``design_clipped_optimal(ctx)``, or the older ``weights=``, ``noise=``,
``semiactive=`` arguments) it designs on whatever channels the context
measures, as before. On a context that measures ``accel:all``, ``stroke:all``,
``force:all``, ``ClippedOptimalSettings()`` gives exactly the design of
``design_clipped_optimal(ctx)``, bit for bit (tests/test_clipped_optimal_settings.py).
The controller of a settings file for one run::

    s = load_clipped_optimal_settings("design.toml")
    ctx = controller_context(structure, s.sensors, dt_control)   # run the engine with s.sensors
    ctrl = clipped_optimal_controller(ctx, s)

Gains as inputs [decision]: the law's state vector carries the gains,
``c = [s_hat (2n); vec(K) (k*2n); vec(Lc) (2n*ny)]`` (column-major ``vec``),
passed through unchanged; so one compiled law serves every weight set, and
the engine's current protocol (``law(y, c)``) runs it. The same law with an
explicit parameter input, ``law_p(y, s_hat, p) -> (u, s_hat_next)`` with
``p = [vec(K); vec(Lc)]``, is :meth:`ClippedOptimalController.parametric_law`,
for when the engine exposes parameter inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import control
import numpy as np
import scipy.linalg

from mfdopt.control.base import SymbolicController
from mfdopt.control.clipped_optimal_settings import (
    ClippedOptimalSettings,
    KalmanNoise,
    RegulatedOutput,
    load_clipped_optimal_settings,
)
from mfdopt.control.context import ControllerContext
from mfdopt.control.semiactive import (
    SemiActiveOptions,
    device_rule,
    reference_force,
    semiactive_command,
    switch_width,
)
from mfdopt.errors import InputError, SolverError
from mfdopt.units import G0

__all__ = [
    "ClippedOptimalController",
    "ClippedOptimalDesign",
    "ClippedOptimalSettings",
    "KalmanNoise",
    "LQRWeights",
    "RegulatedOutput",
    "check_sensors",
    "clipped_optimal_controller",
    "design_clipped_optimal",
    "discretize_plant",
    "first_frequency",
    "force_channels",
    "kalman_design",
    "load_clipped_optimal_settings",
    "lqr_design",
    "regulated_output",
    "settings_from_weights",
]


@dataclass(frozen=True)
class LQRWeights:
    """Weights of the LQR cost (see the module docstring) [OURS].

    Attributes
    ----------
    drift : float [-]
        Weight ``q_d`` of the squared story drift ratios.
    accel : float [-]
        Weight ``q_a`` of the squared absolute accelerations in g.
    control : float [-]
        Weight ``r`` of the squared forces relative to each device's scale.
        Default 1e-4: a drift ratio of 1% costs as much as a full device force,
        so the clipped law commands full force at moderate drifts.
    """

    drift: float = 1.0
    accel: float = 0.0
    control: float = 1e-4

    def __post_init__(self) -> None:
        if self.drift < 0 or self.accel < 0 or self.drift + self.accel <= 0:
            raise InputError("LQR weights: drift and accel must be >= 0, not both 0")
        if not self.control > 0:
            raise InputError("LQR weights: control must be > 0")


def settings_from_weights(weights: LQRWeights | None = None, noise: KalmanNoise | None = None,
                          semiactive: SemiActiveOptions | None = None,
                          measured: tuple[str, ...] | None = None) -> ClippedOptimalSettings:
    """The settings of an :class:`LQRWeights` design (drift ratios and accelerations in g).

    Parameters
    ----------
    weights : LQRWeights, optional
    noise : KalmanNoise, optional
    semiactive : SemiActiveOptions, optional
        Default: Dyke's clipping rule, bang-bang.
    measured : tuple of str, optional
        Measured channels (default: those of :class:`ClippedOptimalSettings`).
    """
    w = weights or LQRWeights()
    kw = {} if measured is None else {"measured": measured}
    return ClippedOptimalSettings(
        outputs=(RegulatedOutput("drift_ratio", "all", w.drift),
                 RegulatedOutput("accel", "all", w.accel)),
        control_weight=w.control, noise=noise or KalmanNoise(),
        semiactive=semiactive or SemiActiveOptions(rule="clipped"), **kw)


def _settings(weights) -> ClippedOptimalSettings:
    if weights is None:
        return ClippedOptimalSettings()
    if isinstance(weights, LQRWeights):
        return settings_from_weights(weights)
    return weights


def first_frequency(ctx: ControllerContext) -> float:
    """First natural frequency of the controller's plant ``omega_1`` [rad/s] (undamped)."""
    n = ctx.n_floors
    lam = np.linalg.eigvals(-ctx.A[n:, :n])
    return float(np.sqrt(np.min(np.abs(lam))))


def regulated_output(ctx: ControllerContext,
                     weights: LQRWeights | ClippedOptimalSettings | None = None,
                     force_scale: np.ndarray | None = None):
    """``z = Cz s + Dz F`` and its weight matrix (see the module docstring).

    Every output row is divided by its scale (the default scales of
    :mod:`mfdopt.control.clipped_optimal_settings`), in the order of the
    settings' outputs, ``"all"`` expanded floor by floor.

    Parameters
    ----------
    ctx : ControllerContext
    weights : ClippedOptimalSettings or LQRWeights, optional
        Default: ``ClippedOptimalSettings()``.
    force_scale : array (k,) [N], optional
        Force scale of each device (default: :func:`reference_force`).

    Returns
    -------
    Cz : ndarray (nz, 2n) [1/m, s/m]
    Dz : ndarray (nz, k) [1/N]
    W : ndarray (nz, nz) [-]
        Diagonal weights.

    Raises
    ------
    InputError
        An output index beyond the stories, floors or devices of the plant.
    """
    s = _settings(weights)
    n, k = ctx.n_floors, ctx.n_devices
    fs = _force_scale(ctx) if force_scale is None else np.asarray(force_scale, float)
    D = np.eye(n) - np.eye(n, k=-1)
    BL = ctx.B @ ctx.Lam
    elev = np.cumsum(ctx.heights)
    w1 = first_frequency(ctx) if any(o.kind == "velocity" and o.scale is None
                                     for o in s.outputs) else None
    zero_s, zero_f = np.zeros(2 * n), np.zeros(k)
    rows_c, rows_d, wts = [], [], []
    for o in s.outputs:
        size = k if o.kind == "force" else n
        if o.index != "all" and o.index > size:
            what = {"force": "device", "drift": "story", "drift_ratio": "story"}.get(o.kind,
                                                                                 "floor")
            raise InputError(f"clipped-optimal settings {s.name!r}: output {o.spec}: {what} "
                             f"{o.index} is out of range 1..{size}; fix the output index")
        for i in range(size) if o.index == "all" else (o.index - 1,):
            c, d = zero_s.copy(), zero_f.copy()
            if o.kind in ("drift", "drift_ratio"):
                c[:n] = D[i]
                div = (ctx.heights[i] * (1.0 if o.scale is None else o.scale)
                       if o.kind == "drift_ratio" else
                       (ctx.heights[i] if o.scale is None else o.scale))
            elif o.kind == "displacement":
                c[i] = 1.0
                div = elev[i] if o.scale is None else o.scale
            elif o.kind == "velocity":
                c[n + i] = 1.0
                div = elev[i] * w1 if o.scale is None else o.scale
            elif o.kind == "accel":
                c, d = ctx.A[n + i].copy(), BL[n + i].copy()
                div = G0 if o.scale is None else o.scale
            else:  # force
                d[i] = 1.0
                div = fs[i] if o.scale is None else o.scale
            rows_c.append(c / div)
            rows_d.append(d / div)
            wts.append(float(o.weight))
    Cz = np.vstack(rows_c)
    Dz = np.vstack(rows_d).reshape(len(rows_d), k)
    W = np.diag(wts)
    return Cz, Dz, W


def lqr_design(ctx: ControllerContext,
               weights: LQRWeights | ClippedOptimalSettings | None = None,
               force_scale: np.ndarray | None = None):
    """LQR gain on the structure with the device forces as inputs.

    Parameters
    ----------
    ctx : ControllerContext
    weights : ClippedOptimalSettings or LQRWeights, optional
        Regulated outputs and control weight (default: ``ClippedOptimalSettings()``).
    force_scale : array (k,) [N], optional
        Force scale of each device (default: :func:`reference_force`).

    Returns
    -------
    K : ndarray (k, 2n) [N/m, N s/m]
        ``f_des = -K s``.
    Q, R, N : ndarray
        The weights handed to ``control.lqr``.
    """
    s = _settings(weights)
    fs = _force_scale(ctx) if force_scale is None else np.asarray(force_scale, float)
    Cz, Dz, W = regulated_output(ctx, s, fs)
    Q = Cz.T @ W @ Cz
    Q = 0.5 * (Q + Q.T)  # symmetric to rounding, as the Riccati solvers require
    N = Cz.T @ W @ Dz
    r = np.asarray(s.control_weights(ctx.n_devices))
    R = Dz.T @ W @ Dz + np.diag(r * (1.0 / fs**2))
    R = 0.5 * (R + R.T)
    Bf = ctx.B @ ctx.Lam
    try:
        K, _, _ = control.lqr(ctx.A, Bf, Q, R, N)
    except Exception as exc:  # python-control raises several kinds on a singular problem
        raise SolverError(f"LQR design failed ({exc}); check the weights and that every "
                          "device strokes") from None
    return np.asarray(K), Q, R, N


def _force_scale(ctx: ControllerContext) -> np.ndarray:
    return np.array([reference_force(ps) for ps in ctx.params])


def discretize_plant(ctx: ControllerContext):
    """``Ad = expm(A dt)`` and the zero-order hold ``Bd`` of the device forces.

    Returns
    -------
    Ad : ndarray (2n, 2n)
    Bd : ndarray (2n, k)
    Gd : ndarray (2n,)
        Zero-order hold of the ground acceleration.
    """
    N = ctx.A.shape[0]
    Bf = ctx.B @ ctx.Lam
    k = Bf.shape[1]
    M = np.zeros((N + k + 1, N + k + 1))
    M[:N, :N] = ctx.A
    M[:N, N:N + k] = Bf
    M[:N, N + k] = ctx.E_ground
    E = scipy.linalg.expm(M * ctx.dt_control)
    return E[:N, :N], E[:N, N:N + k], E[:N, N + k]


def force_channels(ctx: ControllerContext) -> np.ndarray:
    """Index of the measured channel of each device's force, (k,).

    Raises
    ------
    InputError
        A device whose force is not measured.
    """
    idx = []
    for j in range(ctx.n_devices):
        e = np.zeros(ctx.n_devices)
        e[j] = 1.0
        pure = (np.all(ctx.Cy == 0, axis=1) & np.all(ctx.Dyp == 0, axis=1) & (ctx.Dyg == 0)
                & np.all(ctx.DyF == e, axis=1))
        hits = np.flatnonzero(pure)
        if hits.size == 0:
            raise InputError(f"model-based control needs the force of device {j + 1} measured; "
                             f"add the sensor channel force:{j + 1}")
        idx.append(int(hits[0]))
    return np.array(idx, dtype=int)


def kalman_design(ctx: ControllerContext, noise: KalmanNoise | None = None):
    """Discrete Kalman filter of the structure at the control period.

    Returns
    -------
    Lc : ndarray (2n, ny)
        Current-estimate gain.
    P : ndarray (2n, 2n)
        A priori error covariance (discrete Riccati solution).
    Qd, Rd : ndarray
        Discrete process and measurement noise covariances.
    """
    nz = noise or KalmanNoise()
    Ad, _, _ = discretize_plant(ctx)
    G = ctx.E_ground[:, None]
    Qd = G @ G.T * nz.ground * ctx.dt_control
    fs = _force_scale(ctx)
    std = []
    fidx = {int(i): j for j, i in enumerate(force_channels(ctx))}
    for r, lab in enumerate(ctx.sensor_labels):
        kind = lab.rsplit("_", 1)[0]
        if r in fidx:
            std.append(nz.force * fs[fidx[r]])
        elif kind == "accel":
            std.append(nz.accel)
        elif kind == "stroke":
            std.append(nz.stroke)
        else:
            std.append(nz.other)
    Rd = np.diag(np.square(std))
    C = ctx.Cy
    # a tiny regularisation keeps the DARE well posed when Qd has rank one
    Qreg = Qd + 1e-12 * np.trace(Qd) * np.eye(Qd.shape[0]) / Qd.shape[0]
    try:
        P = scipy.linalg.solve_discrete_are(Ad.T, C.T, Qreg, Rd)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"Kalman design failed ({exc}); measure at least one acceleration "
                          "or stroke") from None
    Lc = P @ C.T @ np.linalg.inv(C @ P @ C.T + Rd)
    return Lc, P, Qd, Rd


@dataclass(frozen=True, eq=False)
class ClippedOptimalDesign:
    """Everything the clipped-optimal law needs.

    Attributes
    ----------
    K : ndarray (k, 2n)
        LQR gain, ``f_des = -K s_hat`` [N].
    Lc : ndarray (2n, ny)
        Kalman current-estimate gain.
    Ad, Bd : ndarray
        Discrete plant at the control period.
    Cy, DyF : ndarray
        Measurement matrices.
    force_index : ndarray of int (k,)
        Channel of each device's measured force.
    S : ndarray (k, n)
        Device strokes of the floor displacements.
    rules : tuple of str
        Semi-active rule per device.
    thetas : tuple of ndarray
        Device parameters (for the inverse rule).
    models : tuple of str
    u_min, u_max : ndarray (k,)
        Command limits.
    widths : ndarray (k,)
        Width of the continuous switch per device.
    smooth : bool
    dt_control : float [s]
        Control period of the discretisation.
    weights : LQRWeights or None
        The weights of a design made from :class:`LQRWeights` (None when it
        was made from settings with other outputs).
    noise : KalmanNoise
    settings : ClippedOptimalSettings
        Every design input (for a design without settings: its weights, noise,
        rule and the context's channels).
    """

    K: np.ndarray
    Lc: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Cy: np.ndarray
    DyF: np.ndarray
    force_index: np.ndarray
    S: np.ndarray
    rules: tuple
    thetas: tuple
    models: tuple
    u_min: np.ndarray
    u_max: np.ndarray
    widths: np.ndarray
    smooth: bool
    dt_control: float
    weights: LQRWeights | None = field(default_factory=LQRWeights)
    noise: KalmanNoise = field(default_factory=KalmanNoise)
    settings: ClippedOptimalSettings = field(default_factory=ClippedOptimalSettings)

    @property
    def gains(self) -> np.ndarray:
        """``p = [vec(K); vec(Lc)]`` (column-major), the parameter input of the law."""
        return np.concatenate([self.K.ravel(order="F"), self.Lc.ravel(order="F")])


def _channel_specs(labels) -> tuple[str, ...]:
    """``("accel:1", ...)`` from context labels ``("accel_1", ...)``."""
    return tuple(":".join(lab.rsplit("_", 1)) for lab in labels)


def check_sensors(ctx: ControllerContext, settings: ClippedOptimalSettings) -> None:
    """Raise unless the context measures exactly the settings' channels, in order.

    Raises
    ------
    InputError
        One line naming both channel lists and the fix (run with ``settings.sensors``).
    """
    idx = [int(lab.rsplit("_", 1)[1]) for lab in ctx.sensor_labels
           if lab.rsplit("_", 1)[0] in ("stroke", "stroke_rate", "force")]
    m = max([ctx.n_devices, *idx])  # device blocks the context's channels show
    try:
        want = tuple(settings.sensors.labels(ctx.n_floors, m))
    except InputError as exc:
        raise InputError(f"clipped-optimal settings {settings.name!r}: {exc}") from None
    if want != tuple(ctx.sensor_labels):
        raise InputError(
            f"clipped-optimal settings {settings.name!r} measure {', '.join(settings.measured)} "
            f"but the run measures {', '.join(_channel_specs(ctx.sensor_labels)) or 'nothing'}; "
            "run the engine with settings.sensors")


def _command_limits(ctx: ControllerContext, s: ClippedOptimalSettings):
    lo, hi = np.asarray(ctx.actuation_min, float), np.asarray(ctx.actuation_max, float)
    u_min, u_max = lo.copy(), hi.copy()
    for key, v in (("command_min", s.command_min), ("command_max", s.command_max)):
        if v is None:
            continue
        if np.any(v < lo - 1e-12 * np.abs(lo)) or np.any(v > hi * (1 + 1e-12)):
            raise InputError(f"clipped-optimal settings {s.name!r}: {key} = {v:g} is outside "
                             f"the device limits [{lo.min():g}, {hi.min():g}] (V, Pa or N); "
                             "give a command within them")
        (u_min if key == "command_min" else u_max)[:] = v
    if np.any(u_max <= u_min):
        raise InputError(f"clipped-optimal settings {s.name!r}: command_max must be > "
                         "command_min for every device")
    return u_min, u_max


def design_clipped_optimal(ctx: ControllerContext,
                           settings: ClippedOptimalSettings | LQRWeights | None = None,
                           noise: KalmanNoise | None = None,
                           semiactive: SemiActiveOptions | None = None, *,
                           weights: LQRWeights | None = None) -> ClippedOptimalDesign:
    """LQR gain, Kalman filter and semi-active map of a clipped-optimal controller.

    Parameters
    ----------
    ctx : ControllerContext
        Must measure every device's force (``force:j`` channels); with
        ``settings``, exactly the channels ``settings.sensors``.
    settings : ClippedOptimalSettings, optional
        The whole design (module docstring). None: the default weights on the
        context's channels, or ``weights``, ``noise``, ``semiactive``. An
        :class:`LQRWeights` here is taken as ``weights`` (the older signature).
    noise : KalmanNoise, optional
        Without settings only.
    semiactive : SemiActiveOptions, optional
        Without settings only. Default: Dyke's clipping rule, bang-bang
        (``rule="clipped"``).
    weights : LQRWeights, optional
        Without settings only.

    Raises
    ------
    InputError
        Settings together with weights, noise or semiactive; sensors other
        than the settings'; a control period other than the settings'; an
        output out of range; command limits outside the device's.
    """
    if isinstance(settings, LQRWeights):  # design_clipped_optimal(ctx, weights, noise, ...)
        if weights is not None:
            raise InputError("design_clipped_optimal: LQR weights given twice; pass them once")
        settings, weights = None, settings
    if settings is not None:
        if not isinstance(settings, ClippedOptimalSettings):
            raise InputError(f"design_clipped_optimal: settings must be ClippedOptimalSettings, "
                             f"not {type(settings).__name__}")
        if weights is not None or noise is not None or semiactive is not None:
            raise InputError("design_clipped_optimal: give settings or weights/noise/"
                             "semiactive, not both; put them in the settings")
        s, w = settings, None
        check_sensors(ctx, s)
        if s.control_period is not None and not np.isclose(s.control_period, ctx.dt_control,
                                                           rtol=1e-9):
            raise InputError(f"clipped-optimal settings {s.name!r}: designed for a control "
                             f"period of {s.control_period:g} s, the run controls every "
                             f"{ctx.dt_control:g} s; run at control_period_s or change it")
    else:
        w = weights or LQRWeights()
        s = settings_from_weights(w, noise, semiactive,
                                  measured=_channel_specs(ctx.sensor_labels) or None)
    sa = s.semiactive
    fidx = force_channels(ctx)
    K, _, _, _ = lqr_design(ctx, s)
    Lc, _, _, _ = kalman_design(ctx, s.noise)
    Ad, Bd, _ = discretize_plant(ctx)
    u_min, u_max = _command_limits(ctx, s)
    rules = tuple(device_rule(ps, sa) for ps in ctx.params)
    widths = np.array([switch_width(r, ps, sa) for r, ps in zip(rules, ctx.params, strict=True)])
    return ClippedOptimalDesign(
        K=K, Lc=Lc, Ad=Ad, Bd=Bd, Cy=ctx.Cy, DyF=ctx.DyF, force_index=fidx, S=ctx.S,
        rules=rules, thetas=tuple(np.asarray(ps.vector()) for ps in ctx.params),
        models=tuple(ps.model for ps in ctx.params), u_min=u_min,
        u_max=u_max, widths=widths, smooth=sa.smooth,
        dt_control=ctx.dt_control, weights=w, noise=s.noise, settings=s,
    )


def clipped_optimal_controller(ctx: ControllerContext, settings: ClippedOptimalSettings,
                               name: str = "clipped-optimal") -> ClippedOptimalController:
    """The controller of ``settings`` for the run of ``ctx``.

    ``ctx`` must come from the run's structure, ``settings.sensors`` and
    control period (:func:`mfdopt.control.context.controller_context`).

    Parameters
    ----------
    ctx : ControllerContext
    settings : ClippedOptimalSettings
    name : str
    """
    return ClippedOptimalController(design_clipped_optimal(ctx, settings), name=name)


def check_period(name: str, designed: float, run: float) -> None:
    """Raise when a law designed at one control period runs at another."""
    if run > 0 and not np.isclose(run, designed, rtol=1e-9):
        raise InputError(f"{name}: designed at a control period of {designed:g} s, run at "
                         f"{run:g} s; design it from the context of this run")


def semiactive_commands(design, f_des, f_meas, v):
    """Commands of every device from desired and measured forces (expressions)."""
    cmds = [semiactive_command(design.rules[j], f_des[j], f_meas[j], v[j],
                               ca.DM(design.thetas[j]), float(design.u_min[j]),
                               float(design.u_max[j]), design.models[j], design.smooth,
                               float(design.widths[j]))
            for j in range(len(design.rules))]
    return ca.vertcat(*cmds)


class ClippedOptimalController(SymbolicController):
    """Clipped-optimal controller: LQR + Kalman filter + semi-active clipping.

    Parameters
    ----------
    design : ClippedOptimalDesign
        From :func:`design_clipped_optimal`.
    name : str
    """

    def __init__(self, design: ClippedOptimalDesign, name: str = "clipped-optimal") -> None:
        super().__init__()
        self.design = design
        self.name = name

    @property
    def n_states(self) -> int:
        """Size of the estimated state (2n)."""
        return int(self.design.Ad.shape[0])

    def parametric_law(self, n_measurements: int) -> ca.Function:
        """``law_p(y, s_hat, p) -> (u, s_hat_next)`` with ``p = [vec(K); vec(Lc)]``."""
        d = self.design
        N, k = self.n_states, d.K.shape[0]
        y = ca.SX.sym("y", n_measurements)
        sh = ca.SX.sym("s_hat", N)
        p = ca.SX.sym("p", k * N + N * n_measurements)
        K = ca.reshape(p[: k * N], k, N)
        Lc = ca.reshape(p[k * N:], N, n_measurements)
        fm = ca.vertcat(*[y[int(i)] for i in d.force_index])
        innov = y - ca.mtimes(ca.DM(d.Cy), sh) - ca.mtimes(ca.DM(d.DyF), fm)
        s_now = sh + ca.mtimes(Lc, innov)
        f_des = -ca.mtimes(K, s_now)
        n = N // 2
        v = ca.mtimes(ca.DM(d.S), s_now[n:])
        u = semiactive_commands(d, f_des, fm, v)
        s_next = ca.mtimes(ca.DM(d.Ad), s_now) + ca.mtimes(ca.DM(d.Bd), fm)
        return ca.Function("law_clipped_optimal_p", [y, sh, p], [u, s_next, f_des],
                           ["y", "s_hat", "p"], ["u", "s_hat_next", "f_des"])

    def build_law(self, n_devices: int, n_measurements: int, dt_control: float):
        """``law(y, c) -> (u, c_next, force)``, the gains carried in ``c`` (module docstring).

        ``force`` (k,) [N], the desired device forces, is an internal output the
        engine records (``controller_history["force"]``).
        """
        d = self.design
        if n_devices != d.K.shape[0] or n_measurements != d.Cy.shape[0]:
            raise InputError(
                f"{self.name}: designed for {d.K.shape[0]} devices and {d.Cy.shape[0]} "
                f"channels, run with {n_devices} and {n_measurements}; design it from the "
                "context of this run")
        check_period(self.name, d.dt_control, dt_control)
        law_p = self.parametric_law(n_measurements)
        N = self.n_states
        y = ca.SX.sym("y", n_measurements)
        c = ca.SX.sym("c", N + d.gains.size)
        u, s_next, f_des = law_p(y, c[:N], c[N:])
        law = ca.Function("law_clipped_optimal", [y, c], [u, ca.vertcat(s_next, c[N:]), f_des],
                          ["y", "c"], ["u", "c_next", "force"])
        return law, np.concatenate([np.zeros(N), d.gains])
