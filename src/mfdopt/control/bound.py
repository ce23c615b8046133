"""The clairvoyant bound: the best command history for one building, layout and hazard.

The decision is the whole command schedule ``U`` (one command per model
device and control period, within ``[0, actuation_max]``), chosen with the
excitation known in advance: a controller that sees the future and is not
bound to any law. The problem, in ``x = U / actuation_max`` (``m x P``
values in ``[0, 1]``)::

    minimise  w1 J1s(x) + w2 J2s(x)        (smooth J1, J2: mfdopt.simulate.open_loop)
    subject to 0 <= x <= 1

is solved by IPOPT (limited-memory Hessian, bounds only) on the exact
gradient of the engine's own loop (one reverse sweep through the compiled
open-loop run per iteration, :mod:`mfdopt.simulate.open_loop`). The start is
the best constant schedule of a sweep of ``BoundOptions.levels`` (passive
cases at constant fractions of full actuation, off and on included), so the
result is never worse than the best of them on the smooth objective; the
reported ``J1``, ``J2`` and ``objective`` are the true peak ratios of the
returned schedule, and when the solver's point is worse than its start in
the true objective the start is returned (``message`` says so).

What "bound" means here [decision]: IPOPT finds a local optimum of a
non-convex problem, so the result is a schedule that *achieves* its
objective: the true optimum is at most that value. No causal controller can
beat the true optimum; beating our value would show the local search fell
short, and tests/test_control_bound.py checks on a small case that no
passive level and no shipped controller does. The objective weights use the
same J1, J2 as :mod:`mfdopt.simulate.indices` (peaks over the uncontrolled
run of the same building and hazard).
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from mfdopt.control.nlp_callbacks import objective_function
from mfdopt.errors import InputError

__all__ = ["BoundOptions", "BoundResult", "clairvoyant_bound", "parse_objective"]

_TERM = re.compile(r"^\s*(?:([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*\*\s*)?(J1|J2)\s*$")


def parse_objective(text: str) -> tuple[float, float]:
    """Weights ``(w1, w2)`` of an objective such as ``"J1"``, ``"J2"`` or ``"J1+0.5*J2"``.

    Parameters
    ----------
    text : str
        A sum of terms ``[weight*]J1`` and ``[weight*]J2`` (weights >= 0).

    Returns
    -------
    (float, float) [-]
    """
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"objective {text!r}: give J1, J2 or a weighted sum such as "
                         "'J1+0.5*J2'")
    w = {"J1": 0.0, "J2": 0.0}
    for term in text.split("+"):
        m = _TERM.match(term)
        if m is None:
            raise InputError(f"objective {text!r}: term {term.strip()!r} is not [weight*]J1 or "
                             "[weight*]J2; e.g. 'J1+0.5*J2'")
        w[m.group(2)] += float(m.group(1)) if m.group(1) else 1.0
    if w["J1"] + w["J2"] <= 0:
        raise InputError(f"objective {text!r}: the weights sum to 0; give a positive weight")
    return w["J1"], w["J2"]


@dataclass(frozen=True)
class BoundOptions:
    """Options of :func:`clairvoyant_bound` (IPOPT options in :meth:`solver_options`).

    Parameters
    ----------
    sharpness : float [-]
        ``a`` of the KS aggregate over stories (on ratios to the reference).
    levels : tuple of float [-]
        Constant fractions of full actuation evaluated first; the best is the start.
    max_iter : int
        IPOPT iterations.
    tol : float
        IPOPT ``tol``.
    acceptable_tol : float
        IPOPT ``acceptable_tol`` (with ``acceptable_iter`` 5).
    max_wall_s : float [s]
        IPOPT ``max_wall_time``.
    history : int
        IPOPT ``limited_memory_max_history``.
    print_level : int
        IPOPT ``print_level``.
    ipopt : dict
        Further IPOPT options, over these.
    """

    sharpness: float = 300.0
    levels: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
    max_iter: int = 300
    tol: float = 1e-6
    acceptable_tol: float = 1e-4
    max_wall_s: float = 3600.0
    history: int = 20
    print_level: int = 0
    ipopt: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sharpness) and self.sharpness > 0):
            raise InputError(f"bound sharpness {self.sharpness!r}: give a positive number")
        if not self.levels or any(not (0.0 <= v <= 1.0) for v in self.levels):
            raise InputError(f"bound levels {self.levels!r}: give fractions in [0, 1]")
        if self.max_iter < 1 or self.history < 1:
            raise InputError(f"bound max_iter {self.max_iter!r}, history {self.history!r}: "
                             "need whole numbers >= 1")
        for name in ("tol", "acceptable_tol", "max_wall_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"bound {name} {v!r}: give a positive number")

    def solver_options(self) -> dict:
        """Options of ``casadi.nlpsol(..., "ipopt", ...)``."""
        # the start is a constant schedule, often on a bound (full actuation): a small
        # barrier and bound push keep IPOPT near it instead of moving every command to
        # mid-range first (with IPOPT's defaults it did, and needed more than twice the
        # evaluations for a worse schedule on the short building under El Centro)
        ip = {"hessian_approximation": "limited-memory", "tol": self.tol,
              "acceptable_tol": self.acceptable_tol, "acceptable_iter": 5,
              "limited_memory_max_history": int(self.history), "max_iter": int(self.max_iter),
              "max_wall_time": float(self.max_wall_s), "print_level": int(self.print_level),
              "sb": "yes", "mu_strategy": "monotone", "mu_init": 1e-4, "bound_push": 1e-6,
              "bound_frac": 1e-6, "nlp_scaling_method": "none"}
        ip.update(self.ipopt)
        return {"ipopt": ip, "print_time": False}


@dataclass(frozen=True, eq=False)
class BoundResult:
    """Outcome of :func:`clairvoyant_bound` (returned also when IPOPT did not converge).

    Attributes
    ----------
    status : str
        ``optimal`` (IPOPT ``Solve_Succeeded``), ``acceptable``
        (``Solved_To_Acceptable_Level``), ``max_iterations`` (iteration or time
        budget) or ``failed``.
    message : str
    success : bool
        ``optimal`` or ``acceptable``.
    objective : float [-]
        ``w1 J1 + w2 J2`` of the returned schedule (true peaks).
    J1, J2 : float [-]
    weights : (float, float)
    objective_text : str
    commands : ndarray (m, P) [Pa, N or V]
    time : ndarray (P,) [s]
        Start of each control period.
    dt_control : float [s]
    device_labels : list of str
    levels : list of dict
        The constant schedules evaluated first: ``level``, ``J1``, ``J2``, ``objective``.
    start_level : float [-]
    solver_status : str
    iterations, evaluations : int
        IPOPT iterations; objective-and-gradient evaluations (each one
        forward and one reverse sweep of the whole run).
    wall_s : float [s]
    peak_drift_ratio_per_story, peak_accel_per_floor : ndarray [-, m/s^2]
    reference : dict
        ``peak_drift_ratio`` [-] and ``peak_accel`` [m/s^2] of the uncontrolled run.
    """

    status: str
    message: str
    success: bool
    objective: float
    J1: float
    J2: float
    weights: tuple[float, float]
    objective_text: str
    commands: np.ndarray
    time: np.ndarray
    dt_control: float
    device_labels: list
    levels: list
    start_level: float
    solver_status: str
    iterations: int
    evaluations: int
    wall_s: float
    peak_drift_ratio_per_story: np.ndarray
    peak_accel_per_floor: np.ndarray
    reference: dict

    def summary(self) -> dict:
        """JSON-ready scalars (no arrays but the per-story peaks)."""
        return {"status": self.status, "success": self.success, "message": self.message,
                "objective": self.objective, "objective_text": self.objective_text,
                "J1": self.J1, "J2": self.J2, "weights": list(self.weights),
                "start_level": self.start_level, "levels": self.levels,
                "solver_status": self.solver_status, "iterations": self.iterations,
                "evaluations": self.evaluations, "wall_s": self.wall_s,
                "n_devices": int(self.commands.shape[0]),
                "n_periods": int(self.commands.shape[1]), "dt_control_s": self.dt_control,
                "reference": self.reference}


class _Objective:
    """Objective and gradient in ``x`` (flattened ``m x P``, scaled), one evaluation per point."""

    def __init__(self, ol, w, ref, a, progress) -> None:
        self.ol, self.w, self.ref, self.a = ol, w, ref, a
        self.scale = ol.actuation_max[:, None]
        self.n_eval = 0
        self.last = None
        self.best = None  # (objective_true, x, result)
        self.progress = progress
        self._t0 = self._told = time.perf_counter()

    def at(self, x: np.ndarray) -> dict:
        # IPOPT relaxes the bounds by about 1e-8: commands are never below 0 or above full
        x = np.clip(x, 0.0, 1.0)
        if self.last is not None and np.array_equal(self.last[0], x):
            return self.last[1]
        U = x.reshape(self.ol.n_periods, self.ol.n_devices).T * self.scale
        r = self.ol.evaluate(U, self.w, self.ref, self.a)
        r["grad_x"] = (r["grad"] * self.scale).T.ravel()
        self.n_eval += 1
        true = self.w[0] * r["J1"] + self.w[1] * r["J2"]
        if self.best is None or true < self.best[0]:
            self.best = (true, x.copy(), r)
        self.last = (x.copy(), r)
        now = time.perf_counter()
        if self.progress is not None and now - self._told >= 4.0:
            self._told = now
            self.progress(f"bound: {now - self._t0:.0f} s, {self.n_eval} evaluations; "
                          f"last J1 {r['J1']:.4f} J2 {r['J2']:.4f}, best objective "
                          f"{self.best[0]:.4f}")
        return r


def _classify(ipopt_status: str) -> str:
    if ipopt_status == "Solve_Succeeded":
        return "optimal"
    if ipopt_status == "Solved_To_Acceptable_Level":
        return "acceptable"
    if ipopt_status in ("Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded"):
        return "max_iterations"
    return "failed"


def clairvoyant_bound(structure, scenario, objective: str = "J1", *, reference=None,
                      engine_options=None, options: BoundOptions | None = None,
                      progress: Callable[[str], None] | None = None) -> BoundResult:
    """The best command schedule found for one building, layout and hazard (module docstring).

    Parameters
    ----------
    structure : Structure
        Building with its devices (at least one friction or MR device).
    scenario : HazardScenario
        The hazard on this building (``excitation``, ``duration``).
    objective : str
        ``"J1"``, ``"J2"`` or a weighted sum such as ``"J1+0.5*J2"``.
    reference : ResponsePeaks, optional
        The uncontrolled run's peaks (default: run here).
    engine_options : EngineOptions, optional
        Step, control period, rate limit (as the cases compared with).
    options : BoundOptions, optional
    progress : callable, optional
        ``progress(text)`` about every 4 s.

    Returns
    -------
    BoundResult
    """
    from mfdopt.simulate.engine import Engine, EngineOptions
    from mfdopt.simulate.open_loop import open_loop

    t0 = time.perf_counter()
    w = parse_objective(objective)
    o = options if options is not None else BoundOptions()
    eo = engine_options if engine_options is not None else EngineOptions()
    if reference is None:
        from mfdopt.control.cases import control_case
        from mfdopt.simulate.case import run_case
        # the device structure: the reference runs at its sub-step (run_case)
        reference = run_case(structure, scenario, control_case("uncontrolled"),
                             resolve=control_case, options=eo).peaks
    ref = (float(reference.peak_drift_ratio), float(reference.peak_accel))
    if not all(math.isfinite(v) and v > 0 for v in ref):
        raise InputError(f"uncontrolled peaks {ref}: need positive drift ratio and acceleration")
    ol = open_loop(Engine(structure, eo), scenario.excitation, duration=scenario.duration)
    obj = _Objective(ol, w, ref, o.sharpness, progress)
    m, P = ol.n_devices, ol.n_periods
    n = m * P
    levels = []
    for lv in o.levels:
        r = obj.at(np.full(n, float(lv)))
        levels.append({"level": float(lv), "J1": r["J1"], "J2": r["J2"],
                       "objective": w[0] * r["J1"] + w[1] * r["J2"], "smooth": r["f"]})
    start = min(levels, key=lambda d: d["smooth"])["level"]
    x0 = np.full(n, start)
    fcb = objective_function("mfdopt_bound_f", obj.at, n)
    x = ca.MX.sym("x", n)
    solver = ca.nlpsol("mfdopt_bound", "ipopt", {"x": x, "f": fcb(x)}, o.solver_options())
    sol = solver(x0=x0, lbx=0.0, ubx=1.0)
    stats = solver.stats()
    ipopt_status = str(stats.get("return_status", ""))
    xs = np.clip(np.asarray(sol["x"]).ravel(), 0.0, 1.0)
    r = obj.at(xs)
    true = w[0] * r["J1"] + w[1] * r["J2"]
    status = _classify(ipopt_status)
    msg = f"IPOPT {ipopt_status} after {int(stats.get('iter_count', 0))} iterations"
    best_true, best_x, best_r = obj.best
    if best_true < true * (1 - 1e-9):
        msg += (f"; its last point ({true:.7g}) is worse in the true objective than a point "
                f"it visited ({best_true:.7g}), which is returned")
        xs, r, true = best_x, best_r, best_true
    U = xs.reshape(P, m).T * ol.actuation_max[:, None]
    labels = [f"device{j + 1}" for j in range(m)]
    return BoundResult(
        status=status, message=msg, success=status in ("optimal", "acceptable"),
        objective=float(true), J1=r["J1"], J2=r["J2"], weights=w, objective_text=objective,
        commands=U, time=ol.time, dt_control=ol.dt_control, device_labels=labels,
        levels=levels, start_level=float(start), solver_status=ipopt_status,
        iterations=int(stats.get("iter_count", 0)), evaluations=obj.n_eval,
        wall_s=time.perf_counter() - t0, peak_drift_ratio_per_story=r["drift"],
        peak_accel_per_floor=r["accel"],
        reference={"peak_drift_ratio": ref[0], "peak_accel": ref[1]})
