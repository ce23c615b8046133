"""Sliding mode control (Yang, Wu, Agrawal 1995) with a Riccati sliding surface.

Yang, J. N., Wu, J. C., Agrawal, A. K. (1995), "Sliding mode control for
nonlinear and hysteretic structures", J. Eng. Mech. 121(12), 1330-1339 [STD].

Design (from a :class:`~mfdopt.control.context.ControllerContext`)
-------------------------------------------------------------------
Plant ``Zdot = A Z + Bf F + E ag`` with ``Z = [x; xd]``, ``Bf = B Lam`` the
device-force input and ``E`` the ground input.

1. **Regular form.** An orthogonal ``T`` (from the QR factorisation of ``Bf``)
   gives ``T Bf = [0; B2]`` with ``B2`` (k x k) nonsingular, and
   ``[z1; z2] = T Z``: the control enters only the last block,
   ``z1dot = A11 z1 + A12 z2``, ``z2dot = A21 z1 + A22 z2 + B2 F``.
2. **Sliding surface.** On the surface ``S = K1 z1 + z2 = 0`` the reduced
   system ``z1dot = (A11 - A12 K1) z1`` is the closed loop of a state feedback
   ``z2 = -K1 z1``. With the quadratic cost ``int Z' Q Z dt`` written in the
   new coordinates (``T Q T'`` = ``[[Q11, Q12], [Q12', Q22]]``), the optimal
   ``K1 = Q22^-1 (A12' P + Q12')`` with ``P`` the solution of the reduced
   Riccati equation (``scipy.linalg.solve_continuous_are`` with the cross
   term)::

       At' P + P At - P A12 Q22^-1 A12' P + Qt = 0,
       At = A11 - A12 Q22^-1 Q12',   Qt = Q11 - Q12 Q22^-1 Q12'.

   The surface matrix is ``Lambda = [K1, I] T`` (``S = Lambda Z``), so
   ``Lambda Bf = B2``.
3. **Control.** Equivalent control plus a continuous switching term
   (boundary layer)::

       F = -B2^-1 (Lambda A Z + rho sat(S / delta)),   rho = |Lambda E| ag_max + eta

   Outside the boundary layer every component satisfies
   ``S_i Sdot_i <= -eta |S_i|`` for any ground acceleration with
   ``|ag| <= ag_max``, so it reaches the layer ``|S_i| <= delta`` within
   ``(|S_i(0)| - delta) / eta`` (the bound the tests check). ``S`` has the
   unit of a velocity [m/s]: ``z2`` is a combination of floor velocities
   (``Bf`` acts only on the velocity rows) and ``K1`` weighs ``z1`` to match;
   ``delta`` [m/s] is :attr:`SMCOptions.boundary_layer`.
4. **Semi-active realisation**: the desired forces go through
   :mod:`mfdopt.control.semiactive` (dissipative inverse for friction devices
   by default, Dyke's clipping for the MR damper).

Full-state and observer-based variants: the full-state law reads ``Z`` from
the measurements (sensor ``state`` channels, :func:`state_channels`); the
observer-based law runs the Kalman filter of
:mod:`mfdopt.control.clipped_optimal` (measured accelerations, strokes and
forces).

Gains as inputs: as for the clipped-optimal law, the law's state vector
carries the gains after the estimate: ``c = [Z_hat (observer only); p]`` with
``p = [vec(Lambda); vec(B2^-1 Lambda A); vec(B2^-1); rho; delta; vec(Lc)
(observer only)]`` (column-major).

Weight sets [OURS]: the thesis compares five weight sets (its Table 4.15),
whose values are not available. We ship five of our own that span drift-,
velocity- and acceleration-weighted designs, as plain TOML data in
``control/smc_sets/smc1..5.toml`` with provenance "ours"; see
:func:`load_smc_weights` and :class:`SMCWeights`. The cost is written on
dimensionless outputs: story drift ratios ``d_i / h_i``, story velocities
``(xd_i - xd_{i-1}) / (h_i omega_1)`` and absolute accelerations (the state
part ``A[n:] Z``) in g, plus ``regularization`` times the sum of squared
floor displacements over the mean story height squared and of velocities
over ``(h omega_1)^2``, which keeps ``Q`` positive definite.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.linalg

from mfdopt.control.base import SymbolicController
from mfdopt.control.clipped_optimal import (
    KalmanNoise,
    check_period,
    discretize_plant,
    force_channels,
    kalman_design,
    semiactive_commands,
)
from mfdopt.control.context import ControllerContext
from mfdopt.control.semiactive import SemiActiveOptions, device_rule, switch_width
from mfdopt.errors import InputError, SolverError
from mfdopt.textio import finite_number, read_toml
from mfdopt.units import G0

__all__ = [
    "SMC_SET_DIR",
    "SMCController",
    "SMCDesign",
    "SMCGainController",
    "SMCOptions",
    "SMCWeights",
    "available_smc_sets",
    "design_smc",
    "load_smc_weights",
    "regular_form",
    "sliding_surface",
    "smc_state_weight",
    "state_channels",
]

SMC_SET_DIR = Path(__file__).with_name("smc_sets")


@dataclass(frozen=True)
class SMCWeights:
    """One named weight set of the sliding surface design (see the module docstring).

    Attributes
    ----------
    name : str
    drift : float [-]
        Weight of the squared story drift ratios.
    velocity : float [-]
        Weight of the squared normalised story velocities.
    accel : float [-]
        Weight of the squared absolute accelerations in g (state part).
    regularization : float [-]
        Weight of the normalised floor displacements and velocities, > 0.
    description, provenance : str
    surface_scale : float [-]
        Factor on the designed surface ``Lambda`` (and so on the equivalent-control
        gain ``G_eq``, proportional to it).
    switching_scale, boundary_layer_scale : float or tuple of float [-]
        Factors on the switching gain ``rho`` and the boundary layer ``delta``, one
        for all devices or one per device (tuned by :mod:`mfdopt.control.tune`).
    smooth_switch : bool
        The semi-active rule's continuous switch
        (:class:`~mfdopt.control.semiactive.SemiActiveOptions` ``smooth``), the
        surrogate the gradient tuning differentiates.
    """

    name: str
    drift: float = 1.0
    velocity: float = 0.0
    accel: float = 0.0
    regularization: float = 1e-4
    description: str = ""
    provenance: str = "ours"
    surface_scale: float = 1.0
    switching_scale: float | tuple[float, ...] = 1.0
    boundary_layer_scale: float | tuple[float, ...] = 1.0
    smooth_switch: bool = False

    def __post_init__(self) -> None:
        for f in ("drift", "velocity", "accel", "regularization"):
            v = getattr(self, f)
            x = finite_number(v)
            if x is None or x < 0:
                raise InputError(f"SMC weight set {self.name!r}: {f} = {v!r} must be a number "
                                 ">= 0")
        for f in ("surface_scale", "switching_scale", "boundary_layer_scale"):
            v = getattr(self, f)
            vals = v if isinstance(v, tuple) else (v,)
            if not vals or any(finite_number(x) is None or not finite_number(x) > 0
                               for x in vals):
                raise InputError(f"SMC weight set {self.name!r}: {f} = {v!r} must be a number "
                                 "> 0 or one per device")
        if not isinstance(self.smooth_switch, bool):
            raise InputError(f"SMC weight set {self.name!r}: smooth_switch must be true or "
                             "false")
        if self.regularization <= 0:
            raise InputError(f"SMC weight set {self.name!r}: regularization must be > 0 "
                             "(it keeps the state weight positive definite)")


@dataclass(frozen=True)
class SMCOptions:
    """Switching part of the sliding mode law.

    Attributes
    ----------
    boundary_layer : float [m/s]
        Width ``delta`` of the saturation (boundary layer) of every sliding variable.
    reaching_rate : float [m/s^2]
        ``eta``: guaranteed decrease rate of ``|S_i|`` outside the layer.
    ag_max : float [m/s^2]
        Bound of the ground acceleration the switching gain covers.
    observer : bool
        Estimate the state with the Kalman filter (True) or read it from the
        ``state`` channels (False).
    semiactive : SemiActiveOptions
        How desired forces become commands.
    noise : KalmanNoise
        Noise model of the observer.
    """

    boundary_layer: float = 0.01
    reaching_rate: float = 0.5
    ag_max: float = 0.5 * G0
    observer: bool = True
    semiactive: SemiActiveOptions = field(default_factory=SemiActiveOptions)
    noise: KalmanNoise = field(default_factory=KalmanNoise)

    def __post_init__(self) -> None:
        for f in ("boundary_layer", "reaching_rate"):
            if not getattr(self, f) > 0:
                raise InputError(f"SMC option {f} must be > 0")
        if not self.ag_max >= 0:
            raise InputError("SMC option ag_max must be >= 0 [m/s^2]")


# ---------------------------------------------------------------------------
# weight sets as plain data
# ---------------------------------------------------------------------------


def available_smc_sets() -> list[str]:
    """Names of the shipped SMC weight sets."""
    return sorted(p.stem for p in SMC_SET_DIR.glob("*.toml"))


_KEYS = {f.name for f in fields(SMCWeights)}


def load_smc_weights(name_or_path: str | Path) -> SMCWeights:
    """A shipped weight set by name (``"smc1"`` .. ``"smc5"``) or a user TOML file.

    The file holds one ``[smc]`` table with the fields of :class:`SMCWeights`.

    Raises
    ------
    InputError
        One line naming the file and the problem.
    """
    p = Path(name_or_path)
    if p.suffix != ".toml" and not p.exists():
        cand = SMC_SET_DIR / f"{name_or_path}.toml"
        if not cand.exists():
            raise InputError(f"unknown SMC weight set {str(name_or_path)!r}; use a TOML file "
                             f"or one of {', '.join(available_smc_sets())}")
        p = cand
    doc = read_toml(p, "SMC weight file")
    t = doc.get("smc")
    if not isinstance(t, dict):
        raise InputError(f"{p}: missing [smc] table; add one with name, drift, velocity, accel")
    unknown = sorted(set(t) - _KEYS)
    if unknown:
        raise InputError(f"{p}: unknown key(s) {', '.join(unknown)} in [smc]; known: "
                         f"{', '.join(sorted(_KEYS))}")
    if "name" not in t:
        raise InputError(f"{p}: [smc] needs a name")
    for k in ("drift", "velocity", "accel", "regularization"):
        if k in t and finite_number(t[k]) is None:
            raise InputError(f"{p}: [smc] {k} = {repr(t[k])[:40]} must be a number >= 0")
    def value(k, v):
        if k in ("drift", "velocity", "accel", "regularization", "surface_scale"):
            return finite_number(v)
        if k in ("switching_scale", "boundary_layer_scale"):
            if isinstance(v, list):
                return tuple(finite_number(x) for x in v)
            return finite_number(v)
        if k == "smooth_switch":
            return v
        return str(v)

    try:
        return SMCWeights(**{k: value(k, v) for k, v in t.items()})
    except InputError as exc:
        raise InputError(f"{p}: {exc}") from None


# ---------------------------------------------------------------------------
# design
# ---------------------------------------------------------------------------


def smc_state_weight(ctx: ControllerContext, weights: SMCWeights) -> np.ndarray:
    """State weight ``Q`` (2n x 2n) of a weight set (module docstring)."""
    n = ctx.n_floors
    D = np.eye(n) - np.eye(n, k=-1)
    h = ctx.heights
    w1 = _first_frequency(ctx)
    Z = np.zeros((n, n))
    Cd = np.hstack([D / h[:, None], Z])
    Cv = np.hstack([Z, D / (h[:, None] * w1)])
    Ca = ctx.A[n:] / G0
    hm = float(np.mean(h))
    Creg = np.diag(np.r_[np.full(n, 1.0 / hm), np.full(n, 1.0 / (hm * w1))])
    Q = (weights.drift * Cd.T @ Cd + weights.velocity * Cv.T @ Cv + weights.accel * Ca.T @ Ca
         + weights.regularization * Creg.T @ Creg)
    return 0.5 * (Q + Q.T)


def _first_frequency(ctx: ControllerContext) -> float:
    n = ctx.n_floors
    K_over_M = -ctx.A[n:, :n]  # M^-1 K
    lam = np.linalg.eigvals(K_over_M).real
    return float(np.sqrt(np.min(lam[lam > 0])))


def regular_form(Bf: np.ndarray):
    """Orthogonal ``T`` with ``T Bf = [0; B2]``.

    Parameters
    ----------
    Bf : ndarray (N, k)
        Input matrix of full column rank.

    Returns
    -------
    T : ndarray (N, N)
    B2 : ndarray (k, k)
    """
    N, k = Bf.shape
    Qf, Rf = np.linalg.qr(Bf, mode="complete")
    if np.linalg.matrix_rank(Rf[:k]) < k:
        raise SolverError("SMC: the device forces are not independent (input matrix rank "
                          f"{np.linalg.matrix_rank(Rf[:k])} < {k}); merge devices that act alike")
    T = np.vstack([Qf[:, k:].T, Qf[:, :k].T])
    return T, T[N - k:] @ Bf


def sliding_surface(A: np.ndarray, Bf: np.ndarray, Q: np.ndarray):
    """Riccati sliding surface on the regular form (module docstring, step 2).

    Parameters
    ----------
    A : ndarray (N, N)
    Bf : ndarray (N, k)
    Q : ndarray (N, N)
        State weight, positive definite.

    Returns
    -------
    dict
        ``Lambda`` (k, N) surface matrix, ``K1`` (k, N-k), ``P`` (N-k, N-k)
        reduced Riccati solution, ``T``, ``B2``, and the reduced blocks
        ``A11, A12, Q11, Q12, Q22``.
    """
    N, k = Bf.shape
    T, B2 = regular_form(Bf)
    At = T @ A @ T.T
    Qt = T @ Q @ T.T
    r = N - k
    A11, A12 = At[:r, :r], At[:r, r:]
    Q11, Q12, Q22 = Qt[:r, :r], Qt[:r, r:], Qt[r:, r:]
    Q11 = 0.5 * (Q11 + Q11.T)
    Q22 = 0.5 * (Q22 + Q22.T)
    try:
        P = scipy.linalg.solve_continuous_are(A11, A12, Q11, Q22, s=Q12)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"SMC: reduced Riccati equation has no stabilising solution ({exc});"
                          " raise the regularization of the weight set") from None
    K1 = np.linalg.solve(Q22, A12.T @ P + Q12.T)
    Lam = np.hstack([K1, np.eye(k)]) @ T
    return {"Lambda": Lam, "K1": K1, "P": P, "T": T, "B2": B2, "A11": A11, "A12": A12,
            "Q11": Q11, "Q12": Q12, "Q22": Q22}


def state_channels(ctx: ControllerContext) -> np.ndarray:
    """Channels that hold the state ``[x; xd]`` in order (sensor ``state``), (2n,).

    Raises
    ------
    InputError
        When some state component is not measured.
    """
    N = ctx.A.shape[0]
    idx = []
    for i in range(N):
        e = np.zeros(N)
        e[i] = 1.0
        pure = (np.all(ctx.Cy == e, axis=1) & np.all(ctx.DyF == 0, axis=1)
                & np.all(ctx.Dyp == 0, axis=1) & (ctx.Dyg == 0))
        hits = np.flatnonzero(pure)
        if hits.size == 0:
            raise InputError("full-state SMC needs the whole state measured; add the sensor "
                             "channel 'state' or use the observer (SMCOptions(observer=True))")
        idx.append(int(hits[0]))
    return np.array(idx, dtype=int)


@dataclass(frozen=True, eq=False)
class SMCDesign:
    """Everything the sliding mode law needs (see :func:`design_smc`).

    Attributes
    ----------
    Lambda : ndarray (k, 2n)
        Surface matrix, ``S = Lambda Z`` [m/s].
    G_eq : ndarray (k, 2n)
        Equivalent-control gain ``B2^-1 Lambda A``.
    B2inv : ndarray (k, k)
    rho : ndarray (k,) [m/s^2]
        Switching gain.
    delta : ndarray (k,) [m/s]
        Boundary layer.
    surface : dict
        Output of :func:`sliding_surface`.
    weights : SMCWeights
    options : SMCOptions
    Lc, Ad, Bd : ndarray or None
        Observer (``options.observer``).
    state_index : ndarray of int or None
        Channels of the state (full-state variant).
    force_index : ndarray of int or None
        Channels of the device forces (observer variant and clipped rule).
    """

    Lambda: np.ndarray
    G_eq: np.ndarray
    B2inv: np.ndarray
    rho: np.ndarray
    delta: np.ndarray
    surface: dict
    weights: SMCWeights
    options: SMCOptions
    Lc: np.ndarray | None
    Ad: np.ndarray | None
    Bd: np.ndarray | None
    Cy: np.ndarray
    DyF: np.ndarray
    state_index: np.ndarray | None
    force_index: np.ndarray | None
    S: np.ndarray
    rules: tuple
    thetas: tuple
    models: tuple
    u_min: np.ndarray
    u_max: np.ndarray
    widths: np.ndarray
    smooth: bool
    dt_control: float

    @property
    def gains(self) -> np.ndarray:
        """``p`` (module docstring), the parameter input of the law."""
        parts = [self.Lambda.ravel(order="F"), self.G_eq.ravel(order="F"),
                 self.B2inv.ravel(order="F"), self.rho, self.delta]
        if self.Lc is not None:
            parts.append(self.Lc.ravel(order="F"))
        return np.concatenate(parts)


def _per_device(v, k: int, what: str, name: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if a.size == 1:
        return np.full(k, a[0])
    if a.size != k:
        raise InputError(f"SMC weight set {name!r}: {what} has {a.size} values for {k} "
                         "devices; give one or one per device")
    return a


def design_smc(ctx: ControllerContext, weights: SMCWeights | str = "smc1",
               options: SMCOptions | None = None) -> SMCDesign:
    """Sliding surface, switching gains and semi-active map of an SMC controller.

    Parameters
    ----------
    ctx : ControllerContext
    weights : SMCWeights or str
        A weight set or its name / TOML path (:func:`load_smc_weights`).
    options : SMCOptions
    """
    w = load_smc_weights(weights) if isinstance(weights, (str, Path)) else weights
    o = options or SMCOptions()
    if w.smooth_switch and not o.semiactive.smooth:
        o = replace(o, semiactive=replace(o.semiactive, smooth=True))
    Bf = ctx.B @ ctx.Lam
    Q = smc_state_weight(ctx, w)
    sf = sliding_surface(ctx.A, Bf, Q)
    Lam, B2 = sf["Lambda"], sf["B2"]
    B2inv = np.linalg.inv(B2)
    k = Bf.shape[1]
    rho = np.abs(Lam @ ctx.E_ground) * o.ag_max + o.reaching_rate
    delta = np.full(k, o.boundary_layer)
    # the tuned factors (1 by default: the design as it is)
    Lam = Lam * float(w.surface_scale)
    rho = rho * _per_device(w.switching_scale, k, "switching_scale", w.name)
    delta = delta * _per_device(w.boundary_layer_scale, k, "boundary_layer_scale", w.name)
    if o.observer:
        Lc, _, _, _ = kalman_design(ctx, o.noise)
        Ad, Bd, _ = discretize_plant(ctx)
        state_index = None
    else:
        Lc = Ad = Bd = None
        state_index = state_channels(ctx)
    rules = tuple(device_rule(ps, o.semiactive) for ps in ctx.params)
    need_force = o.observer or "clipped" in rules
    force_index = force_channels(ctx) if need_force else None
    widths = np.array([switch_width(r, ps, o.semiactive)
                       for r, ps in zip(rules, ctx.params, strict=True)])
    return SMCDesign(
        Lambda=Lam, G_eq=B2inv @ Lam @ ctx.A, B2inv=B2inv, rho=rho, delta=delta, surface=sf,
        weights=w, options=o, Lc=Lc, Ad=Ad, Bd=Bd, Cy=ctx.Cy, DyF=ctx.DyF,
        state_index=state_index, force_index=force_index, S=ctx.S, rules=rules,
        thetas=tuple(np.asarray(ps.vector()) for ps in ctx.params),
        models=tuple(ps.model for ps in ctx.params), u_min=np.asarray(ctx.actuation_min),
        u_max=np.asarray(ctx.actuation_max), widths=widths, smooth=o.semiactive.smooth,
        dt_control=ctx.dt_control,
    )


def _sat(x):
    return ca.fmin(ca.fmax(x, -1), 1)


def smc_force_expression(Z, p, k: int, N: int):
    """Desired forces and sliding variables from the state and the gains (expressions).

    Parameters
    ----------
    Z : SX (N,)
        State ``[x; xd]`` [m, m/s].
    p : SX
        Gains, the first part of :attr:`SMCDesign.gains` (without ``Lc``).
    k, N : int
        Number of devices and of states.

    Returns
    -------
    f_des : SX (k,) [N]
    S : SX (k,) [m/s]
    """
    o = 0
    Lam = ca.reshape(p[o:o + k * N], k, N)
    o += k * N
    G = ca.reshape(p[o:o + k * N], k, N)
    o += k * N
    B2inv = ca.reshape(p[o:o + k * k], k, k)
    o += k * k
    rho = p[o:o + k]
    delta = p[o + k:o + 2 * k]
    S = ca.mtimes(Lam, Z)
    f_des = -ca.mtimes(G, Z) - ca.mtimes(B2inv, rho * _sat(S / delta))
    return f_des, S


class SMCController(SymbolicController):
    """Sliding mode controller (full-state or observer-based) with semi-active realisation.

    Parameters
    ----------
    design : SMCDesign
        From :func:`design_smc`.
    name : str
    """

    def __init__(self, design: SMCDesign, name: str | None = None) -> None:
        super().__init__()
        self.design = design
        self.name = name or f"smc-{design.weights.name}"

    @property
    def n_states(self) -> int:
        """Size of the structure state (2n)."""
        return int(self.design.Lambda.shape[1])

    def _n_gains_surface(self) -> int:
        k, N = self.design.Lambda.shape
        return 2 * k * N + k * k + 2 * k

    def parametric_law(self, n_measurements: int) -> ca.Function:
        """``law_p(y, z_hat, p) -> (u, z_hat_next, f_des, S)``.

        ``z_hat`` is the state estimate (size 0 for the full-state variant)
        and ``p`` the gains (:attr:`SMCDesign.gains`).
        """
        d = self.design
        k, N = d.Lambda.shape
        ng = self._n_gains_surface()
        y = ca.SX.sym("y", n_measurements)
        obs = d.Lc is not None
        zh = ca.SX.sym("z_hat", N if obs else 0)
        p = ca.SX.sym("p", ng + (N * n_measurements if obs else 0))
        fm = (ca.vertcat(*[y[int(i)] for i in d.force_index]) if d.force_index is not None
              else ca.SX.zeros(k))
        if obs:
            Lc = ca.reshape(p[ng:], N, n_measurements)
            innov = y - ca.mtimes(ca.DM(d.Cy), zh) - ca.mtimes(ca.DM(d.DyF), fm)
            Z = zh + ca.mtimes(Lc, innov)
            z_next = ca.mtimes(ca.DM(d.Ad), Z) + ca.mtimes(ca.DM(d.Bd), fm)
        else:
            Z = ca.vertcat(*[y[int(i)] for i in d.state_index])
            z_next = zh
        f_des, S = smc_force_expression(Z, p[:ng], k, N)
        v = ca.mtimes(ca.DM(d.S), Z[N // 2:])
        u = semiactive_commands(d, f_des, fm, v)
        return ca.Function("law_smc_p", [y, zh, p], [u, z_next, f_des, S],
                           ["y", "z_hat", "p"], ["u", "z_hat_next", "f_des", "S"])

    def _check_run(self, n_devices: int, n_measurements: int, dt_control: float) -> None:
        """One-line error when the run is not the one the law was designed for."""
        d = self.design
        k = d.Lambda.shape[0]
        if n_devices != k or n_measurements != d.Cy.shape[0]:
            raise InputError(
                f"{self.name}: designed for {k} devices and {d.Cy.shape[0]} channels, run "
                f"with {n_devices} and {n_measurements}; design it from the context of this "
                "run")
        if d.Lc is not None:
            check_period(self.name, d.dt_control, dt_control)

    def build_law(self, n_devices: int, n_measurements: int, dt_control: float):
        """``law(y, c) -> (u, c_next, force, sliding)`` with ``c = [z_hat; p]`` (module docstring).

        ``force`` (k,) [N] the desired device forces and ``sliding`` (k,) [m/s]
        the sliding variables ``S``: internal outputs the engine records.
        """
        d = self.design
        k, N = d.Lambda.shape
        self._check_run(n_devices, n_measurements, dt_control)
        law_p = self.parametric_law(n_measurements)
        nz = N if d.Lc is not None else 0
        g = d.gains
        y = ca.SX.sym("y", n_measurements)
        c = ca.SX.sym("c", nz + g.size)
        u, z_next, f_des, S = law_p(y, c[:nz], c[nz:])
        law = ca.Function("law_smc", [y, c], [u, ca.vertcat(z_next, c[nz:]), f_des, S],
                          ["y", "c"], ["u", "c_next", "force", "sliding"])
        return law, np.concatenate([np.zeros(nz), g])


class SMCGainController(SMCController):
    """The same sliding mode law with its gains ``p`` as the law's input ``g``.

    ``law(y, c, g) -> (u, c_next, force, sliding)`` with ``c`` the state
    estimate and ``g`` :attr:`SMCDesign.gains`: the engine can then take
    derivatives of a run with respect to every gain
    (:meth:`mfdopt.simulate.engine.Engine.gradient`, ``wrt="gains[i]"``).
    Numerically the same law as :class:`SMCController` (whose gains sit in
    its state).
    """

    def gains(self) -> np.ndarray:
        """:attr:`SMCDesign.gains`."""
        return self.design.gains

    def build_law(self, n_devices: int, n_measurements: int, dt_control: float):
        """``law(y, c, g)`` (class docstring) and ``c0`` (the estimate's start, zeros)."""
        d = self.design
        k, N = d.Lambda.shape
        self._check_run(n_devices, n_measurements, dt_control)
        law_p = self.parametric_law(n_measurements)
        nz = N if d.Lc is not None else 0
        y = ca.SX.sym("y", n_measurements)
        c = ca.SX.sym("c", nz)
        g = ca.SX.sym("g", d.gains.size)
        u, z_next, f_des, S = law_p(y, c, g)
        law = ca.Function("law_smc_g", [y, c, g], [u, z_next, f_des, S],
                          ["y", "c", "g"], ["u", "c_next", "force", "sliding"])
        return law, np.zeros(nz)
