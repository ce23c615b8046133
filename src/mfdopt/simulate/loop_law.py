"""Controller laws in the loop: named law inputs, computation delay and actuator lag.

A symbolic controller's law is a CasADi Function. The engine accepts three
forms and turns every one into the same *normal law* (:func:`normal_law`)::

    law(y, c)                       -> (commands, c_next [, internals...])
    law(y, c, g)                    -> (commands, c_next [, internals...])
    law(<named inputs>)             -> (commands, c_next [, internals...])

Named inputs (:data:`LAW_INPUTS`, matched by the Function's input names, any
order, any subset that contains ``y`` and ``c``):

``y``          measurements of this control period, in sensor channel order;
``c``          the law's own state;
``g``          gains (:meth:`gains` of the controller), inputs of the loop;
``t``          time at the start of the control period [s];
``u_applied``  the actuation each model device really has at that time [Pa,
               N or V]: after clipping to ``[0, actuation_max]``, the rate
               limit, the computation delay and the actuator lag, so
               observers and clipping logic see what the device got, not what
               was asked.

A two- or three-input law whose input names are not all in
:data:`LAW_INPUTS` is read by position as before (``y, c[, g]``).

Outputs past the first two are *internals* the engine records every control
period (``SimulationResult.controller_history`` and the ``ctrl_*`` Parquet
columns): for example ``force`` (desired device forces [N]) and ``sliding``
(sliding variables [m/s]); each keeps its output name.

Computation delay and actuator lag (:func:`loop_law`)
-----------------------------------------------------
*Delay* ``D`` (whole control periods, ``EngineOptions.computation_delay``):
the command computed from the measurements of period ``j`` acts over period
``j + D``; until the first command arrives the devices hold the minimum
actuation (0). The pending commands live in the loop law's state.

*Actuator lag* (first order, time constant ``tau`` [s] per device, the
parameter set's ``actuator_tau_s``; hydraulic pressure build-up): the
applied actuation moves towards the clipped command ``c`` as
``du/dt = (c - u) / tau``. Over a sub-step ``h`` with ``c`` held this is
exact as ``u_i = c + (u_{i-1} - c) a`` with ``a = exp(-h / tau)``; with a
rate limit ``r`` the step is ``u_i = u_{i-1} + clip((c - u_{i-1})(1 - a), -r h, r h)``
(the lag first, then the rate limit, sub-step by sub-step). The values at the
ends of the ``N`` sub-steps of a period are computed from the actuation at
its start, so they go into the period Function as a per-sub-step command
sequence (:func:`mfdopt.simulate.graph.law_chunk`); the sub-step itself is
unchanged. Without a lag the command stays one held value per period, as
before. The time constants are compiled into the loop law (a change
recompiles the law, not the configuration).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from mfdopt.errors import InputError
from mfdopt.simulate.compile import LRUCache

__all__ = [
    "LAW_INPUTS",
    "LoopLaw",
    "actuator_function",
    "lag_factors",
    "law_with_gains",
    "loop_law",
    "normal_law",
]

#: names a law's inputs may have (module docstring)
LAW_INPUTS = ("y", "c", "g", "t", "u_applied")


def _named(law: ca.Function) -> bool:
    names = law.name_in()
    return ("y" in names and "c" in names and set(names) <= set(LAW_INPUTS)
            and len(set(names)) == len(names))


def _check(law: ca.Function) -> None:
    if law.n_out() < 2 or not (_named(law) or law.n_in() in (2, 3)):
        raise InputError(
            f"controller law {law.name()!r} has inputs {', '.join(law.name_in())} and "
            f"{law.n_out()} outputs; give law(y, c[, g]) -> (commands, c_next) or name its "
            f"inputs from {', '.join(LAW_INPUTS)}")


def normal_law(law: ca.Function, n_devices: int | None = None):
    """The normal law ``law(y, c, g, t, u_applied) -> (u, c_next, z)`` and its internals.

    Parameters
    ----------
    law : casadi.Function
        In one of the forms of the module docstring.
    n_devices : int, optional
        Size of ``u_applied`` (default: the number of commands).

    Returns
    -------
    law_n : casadi.Function
        Inputs ``y, c, g, t, u_applied`` (``g`` empty when the law has none);
        outputs ``u``, ``c_next`` and ``z``, the internals stacked.
    internals : tuple of (str, int)
        Name and size of each internal output, in the order stacked in ``z``.

    Raises
    ------
    InputError
        A law of another form.
    """
    _check(law)
    names = law.name_in() if _named(law) else ["y", "c", "g"][: law.n_in()]
    idx = {nm: i for i, nm in enumerate(names)}
    mm = int(law.size1_out(0) if n_devices is None else n_devices)
    y = ca.MX.sym("y", law.sparsity_in(idx["y"]))
    c = ca.MX.sym("c", law.sparsity_in(idx["c"]))
    g = ca.MX.sym("g", law.sparsity_in(idx["g"]) if "g" in idx else ca.Sparsity.dense(0, 1))
    t = ca.MX.sym("t")
    ua = ca.MX.sym("u_applied", mm)
    given = {"y": y, "c": c, "g": g, "t": t, "u_applied": ua}
    for nm in ("t", "u_applied"):
        if nm in idx and law.sparsity_in(idx[nm]).numel() != given[nm].numel():
            raise InputError(f"controller law {law.name()!r}: input {nm!r} has "
                             f"{law.sparsity_in(idx[nm]).numel()} entries; give "
                             f"{given[nm].numel()}")
    out = law.call([given[nm] for nm in names])
    internals = tuple((law.name_out(i), int(law.numel_out(i))) for i in range(2, law.n_out()))
    z = ca.vertcat(*[ca.vec(o) for o in out[2:]]) if internals else ca.MX(0, 1)
    law_n = ca.Function(f"{law.name()}_n", [y, c, g, t, ua], [out[0], out[1], z],
                        list(LAW_INPUTS), ["u", "c_next", "z"])
    return law_n, internals


def law_with_gains(law: ca.Function) -> ca.Function:
    """``law`` as a three-input Function ``law(y, c, g) -> (u, c_next)``.

    For laws without ``t`` and ``u_applied`` inputs (those get ``t = 0`` and
    ``u_applied = 0`` here; the engine itself uses :func:`normal_law`).

    Raises
    ------
    InputError
        A law of another form.
    """
    _check(law)
    if not _named(law) and law.n_in() == 3 and law.n_out() == 2:
        return law
    law_n, _ = normal_law(law)
    y = ca.MX.sym("y", law_n.sparsity_in(0))
    c = ca.MX.sym("c", law_n.sparsity_in(1))
    g = ca.MX.sym("g", law_n.sparsity_in(2))
    u, c1, _ = law_n(y, c, g, 0, ca.DM.zeros(law_n.size1_in(4)))
    return ca.Function(f"{law.name()}_g", [y, c, g], [u, c1], ["y", "c", "g"],
                       ["u", "c_next"])


def lag_factors(taus, h: float) -> np.ndarray:
    """``a = exp(-h / tau)`` per device; 0 where there is no lag (``tau`` None or 0).

    Parameters
    ----------
    taus : sequence of float or None [s]
    h : float [s]
        Sub-step.
    """
    a = []
    for tau in taus:
        if tau is None or tau == 0:
            a.append(0.0)
        elif not (math.isfinite(tau) and tau > 0):
            raise InputError(f"actuator time constant {tau!r} s must be > 0")
        else:
            a.append(math.exp(-h / float(tau)))
    return np.asarray(a, dtype=float)


def actuator_function(a: np.ndarray, n_sub: int, h: float, rate_limit: float) -> ca.Function:
    """``act(cmd, u0, umax) -> U`` (mm, n_sub): applied actuation at the sub-step ends.

    Clip ``cmd`` to ``[0, umax]``, then per sub-step the lag and the rate
    limit of the module docstring, from the actuation ``u0`` at the start of
    the period. Shared by the compiled loop and the Python-controller loop.
    """
    mm = int(np.size(a))
    cmd, u0, umax = (ca.SX.sym(n, mm) for n in ("cmd", "u0", "umax"))
    c = ca.fmin(ca.fmax(cmd, 0), umax)
    one_minus_a = ca.DM(1.0 - np.asarray(a, dtype=float))
    du = rate_limit * h
    u = u0
    cols = []
    for _ in range(int(n_sub)):
        step = (c - u) * one_minus_a
        if not math.isinf(rate_limit):
            step = ca.fmin(ca.fmax(step, -du), du)
        u = u + step
        cols.append(u)
    return ca.Function("mfdopt_actuator", [cmd, u0, umax], [ca.horzcat(*cols)],
                       ["cmd", "u0", "umax"], ["U"])


@dataclass(frozen=True, eq=False)
class LoopLaw:
    """A controller law with the engine's delay and lag (see :func:`loop_law`).

    Attributes
    ----------
    law : casadi.Function
        ``law(y, c_ext, g, u_applied, umax) -> (U, c_ext_next, cmd, z)``; ``U``
        (mm, 1) the command to hold over the period, or (mm, n_sub) the
        applied actuation per sub-step when a lag is present; ``cmd`` the
        command the controller issued this period; ``z`` its internals.
    c0 : ndarray
        Initial ``c_ext = [period counter (if the law reads t); c; pending
        commands (D * mm)]``.
    n_state : int
        Size of the controller's own state ``c``.
    internals : tuple of (str, int)
    delay : int
    lagged : bool
    """

    law: ca.Function
    c0: np.ndarray
    n_state: int
    internals: tuple
    delay: int
    lagged: bool


def loop_law(law: ca.Function, c0, *, n_devices: int, dt_control: float, h: float,
             n_sub: int, delay: int = 0, lag: np.ndarray | None = None,
             rate_limit: float = math.inf) -> LoopLaw:
    """The controller law with its time input, computation delay and actuator lag.

    Parameters
    ----------
    law : casadi.Function
        Any form of the module docstring.
    c0 : array
        Initial state of the law.
    n_devices : int
    dt_control : float [s]
    h : float [s]
        Sub-step.
    n_sub : int
        Sub-steps per control period.
    delay : int
        Computation delay [control periods], >= 0.
    lag : array (n_devices,), optional
        :func:`lag_factors`; None or all 0: no lag.
    rate_limit : float [Pa/s]
        The engine's rate limit (applied with the lag).

    Returns
    -------
    LoopLaw
    """
    mm = int(n_devices)
    law_n, internals = normal_law(law, mm)
    c0 = np.asarray(c0, dtype=float).ravel()
    nc = c0.size
    if law_n.numel_in(1) != nc:
        raise InputError(f"controller law {law.name()!r}: state has {law_n.numel_in(1)} "
                         f"entries, its initial value {nc}")
    uses_t = "t" in law.name_in() and _named(law)
    D = int(delay)
    a = np.zeros(mm) if lag is None else np.asarray(lag, dtype=float).ravel()
    lagged = bool(np.any(a > 0))
    nt = 1 if uses_t else 0
    y = ca.MX.sym("y", law_n.sparsity_in(0))
    ce = ca.MX.sym("c_ext", nt + nc + D * mm)
    g = ca.MX.sym("g", law_n.sparsity_in(2))
    ua = ca.MX.sym("u_applied", mm)
    umax = ca.MX.sym("umax", mm)
    k = ce[0] if uses_t else 0
    c = ce[nt : nt + nc]
    t = k * dt_control
    cmd, c1, z = law_n(y, c, g, t, ua)
    if cmd.size1() != mm:
        raise InputError(f"controller law returns {cmd.size1()} commands for {mm} devices")
    if D:
        pend = ce[nt + nc :]
        now = pend[:mm]
        pend1 = ca.vertcat(pend[mm:], cmd) if D > 1 else cmd  # (an empty slice is 1 x 0)
    else:
        now, pend1 = cmd, ca.MX(0, 1)
    if lagged:
        U = actuator_function(a, n_sub, h, rate_limit)(now, ua, umax)
    else:
        U = now
    parts = ([k + 1] if uses_t else []) + [c1, pend1]
    f = ca.Function(f"{law.name()}_loop", [y, ce, g, ua, umax],
                    [U, ca.vertcat(*parts), cmd, z],
                    ["y", "c", "g", "u_applied", "umax"], ["U", "c_next", "cmd", "z"])
    c_ext0 = np.concatenate([np.zeros(nt), c0, np.zeros(D * mm)])
    return LoopLaw(f, c_ext0, nc, internals, D, lagged)


#: loop laws built, by their inner law, loop settings and initial state
_LOOP_LAWS = LRUCache(32)


def cached_loop_law(law: ca.Function, c0, **settings) -> tuple[LoopLaw, str]:
    """:func:`loop_law` (same arguments) and its key, built once per law and settings.

    The key is a hash of the inner law's serialisation and the settings that
    shape the loop law (devices, control period, sub-steps, delay, lag,
    rate limit): the same key means the same loop Function, so the engine's
    compiled chunks are found again. Hashing the (small) inner law instead of
    building and serialising the loop law every run keeps this off each run's
    set-up.
    """
    c0 = np.asarray(c0, dtype=float).ravel()
    lag = settings.pop("lag", None)
    a = np.zeros(0) if lag is None else np.asarray(lag, dtype=float).ravel()
    h = hashlib.sha1(law.serialize().encode())
    h.update(repr(sorted(settings.items())).encode())
    h.update(a.tobytes())
    key = h.hexdigest()
    entry = key + ":" + hashlib.sha1(c0.tobytes()).hexdigest()
    loop = _LOOP_LAWS.peek(entry)
    if loop is None:
        loop = _LOOP_LAWS.put(entry, loop_law(law, c0, lag=lag, **settings))
    return loop, key
