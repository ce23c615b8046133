"""Open-loop runs: a given command history through the closed-loop engine's own graphs.

A *command schedule* ``U`` (``m x P``: one command per model device and
control period [Pa, N or V]) is played into the engine's control step
(:func:`mfdopt.simulate.graph.control_step`) in place of a controller law:
the same sub-step, the same clipping to ``[0, actuation_max]``, the same
actuator lag and rate limit (:mod:`mfdopt.simulate.loop_law`; no
computation delay, the schedule is issued when it acts), the same measure
accumulators (:mod:`mfdopt.simulate.measures`). The ``P`` periods are one
``mapaccum``, so one CasADi Function maps the schedule to the run's smooth
and true peaks, and its reverse derivative is the adjoint of the whole run:
one sweep gives the derivative of a measure with respect to every command.

This is what the clairvoyant bound (:mod:`mfdopt.control.bound`) optimises;
:class:`ScheduleController` replays a schedule through
:meth:`Engine.run` (the ordinary path of every control case), which is how
the tests check that both paths agree.

Objective of :func:`open_loop_objective` (inputs, not constants: the weights,
references and aggregate sharpness change without rebuilding)::

    J1s = KS_a(ks_drift_ratio_i / ref_drift)      over stories i
    J2s = KS_a(ks_acceleration_i / ref_accel)     over floors i
    f   = w1 J1s + w2 J2s

with ``KS_a(r) = max r + log(sum exp(a (r - max r))) / a`` (at most
``log(n) / a`` over the largest ratio) and the engine's KS peaks over time
(at most ``log(K) / rho`` over the true peak). The true ``J1 = max_drift /
ref_drift`` and ``J2 = max_accel / ref_accel`` come out of the same call.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mfdopt.errors import InputError
from mfdopt.simulate.compile import LRUCache, compile_functions, find_compiler
from mfdopt.simulate.graph import control_step
from mfdopt.simulate.loop_law import cached_loop_law
from mfdopt.simulate.measures import measure_expressions

__all__ = ["OpenLoop", "ScheduleController", "open_loop", "schedule_law"]

#: open-loop objective Functions by (configuration, loop law, periods, compiled)
_FUNCTIONS = LRUCache(8)


def schedule_law(n_devices: int, n_channels: int) -> ca.Function:
    """``law(y, c, g) -> (g, c)``: the command is the law's input ``g`` [Pa, N or V]."""
    y = ca.SX.sym("y", n_channels)
    c = ca.SX.sym("c", 0)
    g = ca.SX.sym("g", n_devices)
    return ca.Function("law_schedule", [y, c, g], [g, c], ["y", "c", "g"], ["u", "c_next"])


@dataclass(frozen=True, eq=False)
class OpenLoop:
    """A run prepared for command schedules (:func:`open_loop`).

    Attributes
    ----------
    function : casadi.Function
        ``f(U, w, ref, a) -> (f, grad, J1, J2, drift, accel)``: the objective
        of the module docstring and its gradient wrt ``U`` (``m x P``), the
        true J1 and J2, the true peak drift ratio per story [-] and peak
        absolute acceleration per floor [m/s^2]. ``w`` = (w1, w2), ``ref`` =
        (ref_drift [-], ref_accel [m/s^2]), ``a`` the aggregate sharpness [-].
    n_devices, n_periods : int
    dt_control : float [s]
    actuation_max : ndarray (m,) [Pa, N or V]
    time : ndarray (P,) [s]
        Start of each control period.
    compiled : bool
        The Function is generated C (else CasADi's virtual machine).
    """

    function: ca.Function
    n_devices: int
    n_periods: int
    dt_control: float
    actuation_max: np.ndarray
    time: np.ndarray
    compiled: bool

    def evaluate(self, U: np.ndarray, weights=(1.0, 0.0), reference=(1.0, 1.0),
                 sharpness: float = 500.0) -> dict:
        """Objective, gradient and peaks of one schedule (:attr:`function`, as numpy).

        Parameters
        ----------
        U : array (m, P) [Pa, N or V]
        weights : (float, float) [-]
        reference : (float, float) [-, m/s^2]
            Uncontrolled peak drift ratio and peak absolute acceleration.
        sharpness : float [-]

        Returns
        -------
        dict
            ``f``, ``grad`` (m, P), ``J1``, ``J2``, ``drift`` (n,), ``accel`` (n,).
        """
        U = np.asarray(U, dtype=float)
        if U.shape != (self.n_devices, self.n_periods):
            raise InputError(f"command schedule of shape {U.shape}: give ({self.n_devices}, "
                             f"{self.n_periods}), one command per device and control period")
        out = self.function(U, np.asarray(weights, float), np.asarray(reference, float),
                            float(sharpness))
        f, g, j1, j2, d, a = (np.asarray(v, dtype=float) for v in out)
        return {"f": f.item(), "grad": g.reshape(U.shape), "J1": j1.item(), "J2": j2.item(),
                "drift": d.ravel(), "accel": a.ravel()}


def _ks(r, a):
    m = ca.mmax(r)
    return m + ca.log(ca.sum1(ca.exp(a * (r - m)))) / a


def open_loop(engine, excitation, *, duration: float | None = None,
              jit: bool | None = None) -> OpenLoop:
    """The open-loop objective Function of ``engine`` under ``excitation``.

    Parameters
    ----------
    engine : Engine
        Structure with at least one model device, options, sensors.
    excitation : Excitation
    duration : float [s], optional
    jit : bool, optional
        Generate and compile C (default: when a compiler is found).

    Returns
    -------
    OpenLoop
    """
    st = engine.structure
    mm = st.n_nonlinear
    if mm == 0:
        raise InputError("the structure has no commanded device: a command schedule needs "
                         "friction or MR devices in the layout")
    pr = engine.prepare(excitation, None, duration=duration, symbolic=True)
    cfg = pr.cfg
    loop, law_key = cached_loop_law(
        schedule_law(mm, cfg.ny), np.zeros(0), n_devices=mm, dt_control=pr.dtc, h=pr.h,
        n_sub=pr.n_sub, delay=0, lag=pr.lag, rate_limit=float(engine.options.rate_limit))
    use_jit = (find_compiler() is not None) if jit is None else bool(jit)
    P = pr.n_ctrl
    key = (cfg.key, law_key, P, float(pr.T), use_jit)

    def build():
        # generated as a whole from the SX sub-step: a compiled configuration's sub-step is an
        # external symbol the new library would not contain
        src = cfg.source() if cfg.jit else cfg
        step = control_step(src, loop.law, loop.c0.size, kind="ad")
        acc = step.mapaccum("mfdopt_open_acc", P, 3)
        n2 = cfg.Phi.shape[0]
        n = n2 // 2
        G = ca.MX.sym("U", mm, P)
        X0 = ca.MX.sym("X0", cfg.n_x)
        y0 = ca.MX.sym("y0", cfg.ny)
        c0 = ca.MX.sym("c0", loop.c0.size)
        E = ca.MX.sym("E", n2, cfg.n_sub * P)
        W = ca.MX.sym("W", n + 1, cfg.n_sub * P)
        N = ca.MX.sym("N", cfg.ny, P)
        D = ca.MX.sym("D", cfg.ny, P)
        Ps = ca.MX.sym("Ps", cfg.layout.n_sub_params)
        Pm = ca.MX.sym("Pm", cfg.layout.n_meas_params)
        w = ca.MX.sym("w", 2)
        ref = ca.MX.sym("ref", 2)
        a = ca.MX.sym("a")
        Xs = acc(X0, y0, c0, E, W, N, D, ca.repmat(Ps, 1, P), ca.repmat(Pm, 1, P), G)[0]
        Xe = Xs[:, -1]
        lo, hi = cfg.layout.offsets["rho"]
        ex = measure_expressions(Xe[cfg.n_x - cfg.na :], Ps[lo:hi], n, st.m, pr.T)
        j1s = _ks(ex["ks_drift_ratio"] / ref[0], a)
        j2s = _ks(ex["ks_acceleration"] / ref[1], a)
        f = w[0] * j1s + w[1] * j2s
        d, acc_pk = ex["max_drift_ratio"], ex["max_acceleration"]
        fun = ca.Function("mfdopt_open_loop", [G, X0, y0, c0, E, W, N, D, Ps, Pm, w, ref, a],
                          [f, ca.gradient(f, G), ca.mmax(d) / ref[0], ca.mmax(acc_pk) / ref[1],
                           d, acc_pk])
        if use_jit:
            (fun,), ok = compile_functions([fun])
            return fun, ok
        return fun, False

    fun, compiled = _FUNCTIONS.get(key, build)
    data = [pr.X0, pr.y0, loop.c0, pr.E, pr.W, np.zeros((cfg.ny, P)), np.zeros((cfg.ny, P)),
            pr.Ps, pr.Pm]

    # the run's data bound in: the objective is a function of the schedule and weights only
    G = ca.MX.sym("U", mm, P)
    w, ref, a = ca.MX.sym("w", 2), ca.MX.sym("ref", 2), ca.MX.sym("a")
    bound = ca.Function("mfdopt_open_loop_run", [G, w, ref, a],
                        fun(G, *[ca.DM(np.asarray(v, float)) for v in data], w, ref, a))
    umax = np.asarray(st.actuation_max, dtype=float)[:mm]
    return OpenLoop(bound, mm, P, pr.dtc, umax, np.arange(P) * pr.dtc, compiled)


class ScheduleController:
    """A Python controller that issues a given schedule (one column per control period).

    Parameters
    ----------
    commands : array (m, P) [Pa, N or V]
        Command of each device in each control period; after the last
        period the last column is held.
    """

    def __init__(self, commands: np.ndarray) -> None:
        U = np.asarray(commands, dtype=float)
        if U.ndim != 2 or not np.all(np.isfinite(U)):
            raise InputError("command schedule: give a finite 2-D array (devices x periods)")
        self.commands = U
        self._k = 0
        self._m = U.shape[0]

    def reset(self, n_devices: int, dt_control: float) -> None:
        """Start again from the first period; the schedule must have ``n_devices`` rows."""
        if n_devices != self._m:
            raise InputError(f"command schedule has {self._m} devices; the layout has "
                             f"{n_devices}")
        self._k = 0

    def command(self, t: float, measurements: np.ndarray) -> np.ndarray:
        """The schedule's column of this period [Pa, N or V]."""
        k = min(self._k, self.commands.shape[1] - 1)
        self._k += 1
        return self.commands[:, k].copy()
