"""Semi-active realisation: from a desired device force to a device command.

A model-based controller (clipped-optimal, sliding mode) computes the force
``f_des`` [N] it wants from each device; a semi-active device can only resist
its stroke. This module turns ``f_des`` into a command, written once as
CasADi expressions and shared by every controller and every device kind.

Sign convention (the engine's): a device force is positive when it resists a
growing stroke, so a dissipating force has the sign of the stroke velocity
``v``: ``f v > 0``.

Two rules (:data:`RULES`)
-------------------------
``"inverse"`` (friction devices, MFD): command only when the desired force
    is dissipative, ``f_des v > 0``; then the actuation whose steady sliding
    friction equals ``|f_des|``, clipped to the device limits; otherwise the
    minimum actuation. The steady sliding force at velocity ``v`` comes from the
    device model itself (:meth:`mfdopt.models.friction.DeviceModel.friction_force`
    at the steady bristle state of :meth:`~mfdopt.models.friction.DeviceModel.zdot`,
    i.e. ``g(v) sgn v + sigma2 v`` with the Stribeck curve ``g`` of
    :meth:`~mfdopt.models.friction.DeviceModel.stribeck`). Its actuation laws
    are affine (thesis Table 2.2), so the inverse is exact:
    ``u = (|f_des| - F(v, 0)) / (F(v, 1) - F(v, 0))`` with ``F(v, u)`` the
    steady force magnitude.
``"clipped"`` (Dyke, Spencer, Sain, Carlson 1996, the MR damper; any device):
    ``u = u_max H((f_des - f) f)`` with ``f`` the measured device force:
    full command while the measured force is below the desired one in the
    same direction, the minimum otherwise (bang-bang).

Continuous variant [OURS]: the Heaviside step is replaced by
``H_w(s) = (1 + tanh(s / w)) / 2`` so that the law is smooth (for gradients
through a closed loop). The width ``w`` is a power for the inverse rule,
``w = width_v * F_ref`` [W], and a squared force for the clipped rule,
``w = (width_f * F_ref)^2`` [N^2], with ``F_ref`` the device's force at
maximum actuation; the defaults ``width_v = 1e-3`` m/s and ``width_f = 1e-2``
(1% of the capacity) change the command only within those bands of the
switching surface. ``smooth=False`` gives the exact rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mfdopt.errors import InputError
from mfdopt.models.friction import DeviceModel
from mfdopt.models.mr_damper import MR_MODEL, MRDamperModel
from mfdopt.models.parameters import MODEL_PARAMS, ParameterSet

__all__ = [
    "RULES",
    "SemiActiveOptions",
    "SemiActiveRealiser",
    "device_rule",
    "dissipative_inverse",
    "numeric_command",
    "reference_force",
    "semiactive_command",
    "steady_force_function",
    "switch_width",
]

#: semi-active rules (see the module docstring)
RULES = ("inverse", "clipped")


@dataclass(frozen=True)
class SemiActiveOptions:
    """How desired forces become commands.

    Attributes
    ----------
    rule : {"auto", "inverse", "clipped"}
        ``"auto"``: ``"inverse"`` for friction devices, ``"clipped"`` for the
        MR damper.
    smooth : bool
        Continuous switch instead of the Heaviside step.
    width_v : float [m/s]
        Width of the smooth switch of the inverse rule, at the reference force.
    width_f : float [-]
        Width of the smooth switch of the clipped rule, relative to the
        reference force.
    """

    rule: str = "auto"
    smooth: bool = False
    width_v: float = 1e-3
    width_f: float = 1e-2

    def __post_init__(self) -> None:
        if self.rule not in ("auto", *RULES):
            raise InputError(f"semi-active rule {self.rule!r}: use auto, inverse or clipped")
        if not (self.width_v > 0 and self.width_f > 0):
            raise InputError("semi-active widths width_v [m/s] and width_f [-] must be > 0")


def device_rule(ps: ParameterSet, options: SemiActiveOptions) -> str:
    """The rule used for the device of parameter set ``ps``."""
    if options.rule != "auto":
        if options.rule == "inverse" and ps.model not in MODEL_PARAMS:
            raise InputError(f"semi-active rule 'inverse' needs a friction device model; "
                             f"{ps.name!r} is {ps.model}: use rule 'clipped'")
        return options.rule
    return "inverse" if ps.model in MODEL_PARAMS else "clipped"


_STEADY: dict[str, ca.Function] = {}


def steady_force_function(model_name: str) -> ca.Function:
    """Steady sliding force of a friction device model, from its own expressions.

    Returns
    -------
    casadi.Function
        ``F(v, theta, u) -> f`` [N]: the force at constant stroke velocity
        ``v`` [m/s] once the bristle state has settled (``zdot = 0``), at
        actuation ``u`` [Pa or N]. Built once per model and cached.
    """
    if model_name not in _STEADY:
        if model_name not in MODEL_PARAMS:
            raise InputError(f"steady friction force: {model_name!r} is not a friction model; "
                             f"use one of {', '.join(MODEL_PARAMS)}")
        m = DeviceModel(model_name)
        v, u = ca.SX.sym("v"), ca.SX.sym("u")
        th = ca.SX.sym("theta", m.np)
        if m.nz:
            # zdot = v - a z is linear in z: the steady state is z = v / a
            z = ca.SX.sym("z")
            zd = m.zdot(z, v, th, u)
            zd0 = ca.substitute(zd, z, 0)
            slope = ca.jacobian(zd, z)
            z_ss = -zd0 / ca.if_else(slope == 0, -1, slope)
            f = m.friction_force(z_ss, v, th, u)
        else:
            f = m.friction_force(ca.SX(0, 1), v, th, u)
        _STEADY[model_name] = ca.Function(f"{model_name}_steady_force", [v, th, u], [f],
                                          ["v", "theta", "u"], ["f"])
    return _STEADY[model_name]


#: [m/s] the inverse rule reads the steady levels at |v| >= this (their limit at v -> 0)
_V_FLOOR = 1e-9


def _heaviside(s, width, smooth: bool):
    return 0.5 * (1 + ca.tanh(s / width)) if smooth else ca.if_else(s > 0, 1, 0)


def dissipative_inverse(model_name: str, f_des, v, theta, u_min, u_max,
                        smooth: bool = False, width=None):
    """Command of the inverse rule (expressions).

    Parameters
    ----------
    model_name : str
        Friction device model.
    f_des : SX/MX [N]
        Desired device force.
    v : SX/MX [m/s]
        Stroke velocity.
    theta : SX/MX or array
        Device parameters [SI].
    u_min, u_max : SX/MX or float [Pa or N]
        Command limits.
    smooth : bool
        Continuous switch (see the module docstring).
    width : float [W]
        Width of the continuous switch.

    Returns
    -------
    SX/MX [Pa or N]
        Command in ``[u_min, u_max]``.
    """
    F = steady_force_function(model_name)
    # the steady level at |v| (it is even in v up to the direction asymmetry of the
    # levels, which the sign picks); at v = 0 its limit, not sgn(0) = 0
    va = ca.if_else(v < 0, -1, 1) * ca.fmax(ca.fabs(v), _V_FLOOR)
    f0 = ca.fabs(F(va, theta, 0))
    f1 = ca.fabs(F(va, theta, 1))
    gain = f1 - f0
    u_lev = (ca.fabs(f_des) - f0) / ca.if_else(gain > 0, gain, 1)
    u_lev = ca.fmin(ca.fmax(u_lev, u_min), u_max)
    h = _heaviside(f_des * v, width if width is not None else 1.0, smooth)
    return u_min + h * (u_lev - u_min)


def semiactive_command(rule: str, f_des, f_meas, v, theta, u_min, u_max, model_name: str,
                       smooth: bool = False, width=None):
    """Command of one device from its desired force (expressions), by rule.

    Parameters
    ----------
    rule : {"inverse", "clipped"}
    f_des : SX/MX [N]
        Desired device force.
    f_meas : SX/MX [N]
        Measured device force (used by ``"clipped"``).
    v : SX/MX [m/s]
        Stroke velocity (used by ``"inverse"``).
    theta : array
        Device parameters [SI] (used by ``"inverse"``).
    u_min, u_max : float [Pa, N or V]
        Command limits.
    model_name : str
        Device model.
    smooth : bool
    width : float
        Width of the continuous switch, [W] for ``"inverse"``, [N^2] for ``"clipped"``.
    """
    if rule == "inverse":
        return dissipative_inverse(model_name, f_des, v, theta, u_min, u_max, smooth, width)
    if rule == "clipped":
        h = _heaviside((f_des - f_meas) * f_meas, width if width is not None else 1.0, smooth)
        return u_min + h * (u_max - u_min)
    raise InputError(f"semi-active rule {rule!r}: use one of {', '.join(RULES)}")


def reference_force(ps: ParameterSet) -> float:
    """Force scale of a device [N], used only to size the continuous switch.

    Friction devices: the model's steady sliding force at 0.1 m/s and full
    actuation. MR damper: the post-yield scale ``c0 v + alpha z_sat`` at
    0.1 m/s and full voltage (:meth:`~mfdopt.models.mr_damper.MRDamperModel.post_yield_force`).
    """
    if ps.model in MODEL_PARAMS:
        return float(abs(steady_force_function(ps.model)(0.1, ps.vector(), ps.actuation_max)))
    if ps.model == MR_MODEL:
        m = MRDamperModel()
        return float(ca.evalf(m.post_yield_force(ca.DM(ps.vector()), 0.1, ps.actuation_max)))
    raise InputError(f"no force scale for device model {ps.model!r}")


def switch_width(rule: str, ps: ParameterSet, options: SemiActiveOptions) -> float:
    """Width of the continuous switch of ``rule`` for device ``ps`` ([W] or [N^2])."""
    f_ref = reference_force(ps)
    if rule == "inverse":
        return options.width_v * f_ref
    return (options.width_f * f_ref) ** 2


def numeric_command(ps: ParameterSet, f_des, v, f_meas=0.0,
                    options: SemiActiveOptions | None = None) -> np.ndarray:
    """Evaluate the semi-active map numerically (for plots and checks).

    Parameters
    ----------
    ps : ParameterSet
    f_des, v, f_meas : array [N], [m/s], [N]
    options : SemiActiveOptions
    """
    o = options or SemiActiveOptions()
    rule = device_rule(ps, o)
    fd, vv, fm = (ca.SX.sym(n) for n in ("fd", "v", "fm"))
    expr = semiactive_command(rule, fd, fm, vv, ca.DM(ps.vector()), 0.0, ps.actuation_max,
                              ps.model, o.smooth, switch_width(rule, ps, o))
    f = ca.Function("semiactive", [fd, vv, fm], [expr])
    fd_a, v_a, fm_a = np.broadcast_arrays(np.asarray(f_des, float), np.asarray(v, float),
                                          np.asarray(f_meas, float))
    out = f.map(fd_a.size)(fd_a.ravel()[None, :], v_a.ravel()[None, :], fm_a.ravel()[None, :])
    return np.asarray(out).reshape(fd_a.shape)


class SemiActiveRealiser:
    """The semi-active rule as a realiser of the delay-feedback controllers.

    :mod:`mfdopt.control.mdc` calls ``realise(desired_force, stroke_velocity)``
    (arrays over devices); this maps each device's desired force through
    :func:`semiactive_command` with the ``"inverse"`` rule (the inverse of the
    model's steady friction level, minimum actuation when the force would
    push), the same expressions the model-based laws use. Friction devices
    only: the clipped rule needs the measured force, which a realiser does
    not receive.

    Parameters
    ----------
    params : sequence of ParameterSet
        Parameter set of each model device.
    options : SemiActiveOptions, optional
        ``rule`` must be ``"auto"`` or ``"inverse"``; ``smooth`` selects the
        continuous variant.

    Raises
    ------
    InputError
        A device that is not a friction model, or another rule.
    """

    def __init__(self, params, options: SemiActiveOptions | None = None) -> None:
        o = options or SemiActiveOptions()
        if o.rule not in ("auto", "inverse"):
            raise InputError(f"semi-active realiser: rule {o.rule!r}; a realiser gets no "
                             "measured force, use 'inverse'")
        fd, vv = ca.SX.sym("fd"), ca.SX.sym("v")
        self._f = []
        for ps in params:
            if ps.model not in MODEL_PARAMS:
                raise InputError(f"semi-active realiser: {ps.name!r} is {ps.model}, not a "
                                 "friction device; use mfdopt.control.mdc.ClippingRealiser")
            w = switch_width("inverse", ps, o)
            expr = dissipative_inverse(ps.model, fd, vv, ca.DM(ps.vector()), 0.0,
                                       ps.actuation_max, o.smooth, w)
            self._f.append(ca.Function(f"realise_{len(self._f)}", [fd, vv], [expr]))

    def __call__(self, desired_force, stroke_velocity) -> np.ndarray:
        """Commands (n_devices,) [Pa or N] from desired forces [N] and stroke velocities [m/s]."""
        if stroke_velocity is None:
            raise InputError("semi-active realiser needs the stroke velocities: set "
                             "stroke_rate_channels (sensors stroke_rate:all)")
        f = np.asarray(desired_force, dtype=float).ravel()
        v = np.asarray(stroke_velocity, dtype=float).ravel()
        if f.size != len(self._f) or v.size != f.size:
            raise InputError(f"semi-active realiser: {f.size} forces and {v.size} velocities "
                             f"for {len(self._f)} devices")
        return np.array([float(fn(f[j], v[j])) for j, fn in enumerate(self._f)])
