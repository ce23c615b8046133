"""Solver drivers of a least-squares fit, with one rule of convergence for all of them.

Three solvers minimise ``0.5 |r(xi)|^2`` within box bounds on the same exact
Jacobians: the bounded Levenberg-Marquardt of :mod:`mfdopt.identification.lm`
(``"gauss-newton"``), scipy's trust-region reflective ``least_squares``
(``"trf"``) and IPOPT (``"ipopt"``). Each gets the same budgets (iterations and
residual evaluations) and goes through the same post-check:

* **Optimality** (:func:`optimality_check`): the Gauss-Newton decrement at the
  final point (the decrease of the cost an undamped Gauss-Newton step still
  promises, with the variables at a bound whose gradient pushes outwards held,
  i.e. on the projected gradient) must lie below ``optimality_tol`` times the
  cost.
* **Status** (:func:`classify`): ``"converged"`` when the solver stopped on its
  own and the optimality check passes; ``"stalled"`` when it stopped on its own
  (small steps, a cost that no longer decreases, no descent step found,
  IPOPT's tolerances) but the check fails; ``"max_iterations"`` or
  ``"max_evaluations"`` when it stopped at a budget (whatever the check says:
  the check is recorded too); ``"failed"`` when the solver broke down
  (non-finite values, internal errors).
* **Far above the best** (:func:`far_above_best`): a run whose final cost
  exceeds the best cost another start or solver reached on the same objective
  by more than ``FAR_ABOVE_BEST`` (1%, relative) is flagged
  ``"local_minimum"``. The cost itself is uncertain by about ``sqrt(2/N)``
  (0.6% for 55,000 residuals), so differences below 1% are not told apart by
  the data; larger ones mean the run ended in another basin or far from the
  minimum.

The problem object needs ``residual(x)``, ``residual_and_jacobian(x)`` and
``cost(x)`` (as :class:`~mfdopt.identification.problem.JointProblem` has).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from mfdopt.errors import InputError
from mfdopt.identification.lm import gauss_newton_decrement, levenberg_marquardt

#: relative excess over the best cost reached on the same objective that flags a run
FAR_ABOVE_BEST = 0.01

#: every status a solver run can end with
STATUSES = ("converged", "stalled", "max_iterations", "max_evaluations", "failed",
            "local_minimum")

METHODS = ("gauss-newton", "trf", "ipopt")

# IPOPT return codes that mean a breakdown, not a stop of the iterations
_IPOPT_FAILED = {"Invalid_Number_Detected", "Error_In_Step_Computation", "Internal_Error",
                 "Not_Enough_Degrees_Of_Freedom", "Infeasible_Problem_Detected",
                 "Insufficient_Memory", "Unrecoverable_Exception", "Invalid_Option",
                 "NonIpopt_Exception_Thrown"}


@dataclass
class SolverRun:
    """Outcome of one solver run (:func:`run_solver`).

    Attributes
    ----------
    x : array
        Final point (scaled variables).
    cost : float
        ``0.5 |r|^2`` at ``x``.
    status : str
        One of :data:`STATUSES` (see module docstring).
    message : str
        Why it stopped, with the solver's own words.
    n_iterations : int
        Iterations of the solver.
    n_evaluations : int
        Residual evaluations (every Jacobian evaluation computes one too).
    n_jacobians : int
        Jacobian evaluations.
    decrement : float
        Gauss-Newton decrement at ``x`` (the post-check's measure).
    optimal : bool
        The post-check passed.
    stop : str
        How the solver stopped before the post-check: ``"own"`` (its own
        tests), ``"max_iterations"``, ``"max_evaluations"`` or ``"failed"``.
    flags : list of str
        E.g. why it is a local minimum.
    """

    x: np.ndarray
    cost: float
    status: str
    message: str
    n_iterations: int
    n_evaluations: int
    n_jacobians: int
    decrement: float
    optimal: bool
    stop: str
    flags: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        """Converged and not flagged."""
        return self.status == "converged"


class CostTrace:
    """Best cost reached so far against wall time, fed by every residual evaluation.

    Parameters
    ----------
    t0 : float [s], optional
        ``time.perf_counter()`` origin (default: now).
    """

    def __init__(self, t0: float | None = None) -> None:
        self.t0 = time.perf_counter() if t0 is None else t0
        self.points: list[tuple[float, float, int]] = []
        self.objective = 0
        self._best = np.inf

    def new_objective(self) -> None:
        """The cost function changed (e.g. reweighting): start a new best-so-far."""
        self.objective += 1
        self._best = np.inf

    def record(self, cost: float) -> None:
        """Record ``cost`` [objective units] if it improves the best on this objective."""
        if np.isfinite(cost) and cost < self._best:
            self._best = float(cost)
            self.points.append((time.perf_counter() - self.t0, self._best, self.objective))

    def to_list(self) -> list[dict]:
        """``[{"t_s", "cost", "objective"}, ...]``."""
        return [{"t_s": t, "cost": c, "objective": k} for t, c, k in self.points]


class _Budget(Exception):
    """Raised inside a solver's callbacks when a budget is spent."""


class _Guard:
    """Counts evaluations, keeps the best point, enforces the budgets of trf."""

    def __init__(self, problem, max_iter: int, max_evaluations: int,
                 trace: CostTrace | None, tick: Callable[[int, float], None] | None) -> None:
        self.problem = problem
        self.max_iter, self.max_eval = max_iter, max_evaluations
        self.trace, self.tick = trace, tick
        self.n_eval = self.n_jac = 0
        self.best_x, self.best_cost = None, np.inf
        self.tripped = ""
        self.enforce = False
        self._last_key, self._last = b"", None

    def _seen(self, x, r) -> None:
        c = 0.5 * float(r @ r)
        if c < self.best_cost:
            self.best_x, self.best_cost = np.array(x, float), c
        if self.trace is not None:
            self.trace.record(c)
        if self.tick:
            self.tick(self.n_eval, c)

    def _check(self, jac: bool) -> None:
        if not self.enforce:
            return
        if self.n_eval >= self.max_eval:
            self.tripped = "max_evaluations"
            raise _Budget
        if jac and self.n_jac >= self.max_iter + 1:
            self.tripped = "max_iterations"
            raise _Budget

    def fun(self, x):
        self._check(False)
        r = self.problem.residual(x)
        self.n_eval += 1
        self._seen(x, r)
        return r

    def fun_jac(self, x):
        key = np.asarray(x, float).tobytes()
        if key == self._last_key:
            # IPOPT asks for the gradient and the Hessian at the same point
            return self._last
        self._check(True)
        r, J = self.problem.residual_and_jacobian(x)
        self.n_eval += 1
        self.n_jac += 1
        self._seen(x, r)
        self._last_key, self._last = key, (r, J)
        return r, J

    def jac(self, x):
        return self.fun_jac(x)[1]


def time_to_cost(trace: list[dict], target: float) -> float | None:
    """First time [s] at which a cost trace is at or below ``target``, None if never.

    ``trace`` is ``[{"t_s", "cost", ...}, ...]`` in time order (as
    :meth:`CostTrace.to_list` or the Nelder-Mead baseline's
    ``extra["trace"]``), on one objective.
    """
    for pt in trace:
        if pt["cost"] <= target:
            return float(pt["t_s"])
    return None


def compare_time_to_cost(traces: dict[str, list[dict]], rel: float = FAR_ABOVE_BEST) -> dict:
    """Time each method needs to come within ``rel`` of the best cost any of them reached.

    Parameters
    ----------
    traces : dict
        Method name -> cost trace on one shared objective.
    rel : float
        Relative tolerance on the best cost (1%).

    Returns
    -------
    dict
        ``best_cost`` (smallest final cost), ``target`` and per method
        ``final_cost`` (last point of its trace), ``t_to_target_s`` (first
        time at or below the target; None when never reached), ``reached``
        and ``end_s`` (time of its last point).
    """
    # what each method returns: the last point of its trace
    finals = {k: (tr[-1]["cost"] if tr else np.inf) for k, tr in traces.items()}
    best = min(finals.values())
    target = best + rel * abs(best)
    out: dict = {"best_cost": float(best), "target": float(target)}
    for k, tr in traces.items():
        t = time_to_cost(tr, target)
        out[k] = {"final_cost": float(finals[k]), "t_to_target_s": t, "reached": t is not None,
                  "end_s": float(tr[-1]["t_s"]) if tr else 0.0}
    return out


def optimality_check(r: np.ndarray, J: np.ndarray, x: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray, tol: float) -> tuple[bool, float]:
    """The post-check every solver's result goes through.

    Parameters
    ----------
    r, J : arrays
        Residual and Jacobian at ``x``.
    x, lower, upper : arrays
        Point and bounds.
    tol : float
        Largest Gauss-Newton decrement accepted, relative to the cost.

    Returns
    -------
    passed : bool
    decrement : float
        Decrease of ``0.5 |r|^2`` an undamped Gauss-Newton step promises, with
        the variables at a bound whose gradient pushes outwards held.
    """
    cost = 0.5 * float(r @ r)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J))):
        return False, float("inf")
    dec = gauss_newton_decrement(r, J, x, lower, upper)
    return bool(dec <= tol * max(cost, 1e-300)), float(dec)


def classify(stop: str, optimal: bool) -> str:
    """Status of a run from how the solver stopped and the post-check (module docstring)."""
    if stop == "own":
        return "converged" if optimal else "stalled"
    if stop in ("max_iterations", "max_evaluations", "failed"):
        return stop
    raise ValueError(f"unknown stop {stop!r}")


def far_above_best(costs: list[float], rel: float = FAR_ABOVE_BEST) -> list[bool]:
    """Which of ``costs`` (same objective) exceed the smallest by more than ``rel``."""
    finite = [c for c in costs if np.isfinite(c)]
    if not finite:
        return [False] * len(costs)
    best = min(finite)
    return [not (np.isfinite(c) and c <= best + rel * abs(best)) for c in costs]


def flag_local_minima(runs: list[SolverRun], labels: list[str] | None = None,
                      rel: float = FAR_ABOVE_BEST) -> None:
    """Flag the runs (same objective) that ended far above the best one, in place.

    A converged run far above the best becomes ``"local_minimum"``; a run that
    stopped otherwise keeps its status and gets the flag only.
    """
    labels = labels or [f"run {k + 1}" for k in range(len(runs))]
    far = far_above_best([r.cost for r in runs], rel)
    k_best = int(np.argmin([r.cost if np.isfinite(r.cost) else np.inf for r in runs]))
    for run, is_far in zip(runs, far, strict=True):
        if not is_far:
            continue
        note = (f"local_minimum: final cost {run.cost:.6g} is {run.cost / runs[k_best].cost:.4g}x "
                f"the best cost {runs[k_best].cost:.6g} reached by {labels[k_best]} "
                f"(threshold {1 + rel:g}x)")
        run.flags.append(note)
        if run.status == "converged":
            run.status = "local_minimum"
            run.message = f"{run.message}; {note}"


def run_solver(
    problem,
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    method: str = "gauss-newton",
    max_iter: int = 200,
    max_evaluations: int = 1000,
    ftol: float = 1e-6,
    xtol: float = 1e-8,
    gtol: float = 1e-8,
    optimality_tol: float = 1e-5,
    trace: CostTrace | None = None,
    progress: Callable[[str], None] | None = None,
    label: str = "",
) -> SolverRun:
    """Minimise ``0.5 |r|^2`` of ``problem`` with one solver, then apply the post-check.

    Parameters
    ----------
    problem : object
        With ``residual``, ``residual_and_jacobian`` and ``cost``.
    x0, lower, upper : arrays
        Start and bounds (scaled variables).
    method : {"gauss-newton", "trf", "ipopt"}
    max_iter : int
        Iterations (Levenberg-Marquardt: accepted steps; trf: Jacobian
        evaluations, one per iteration; IPOPT: its iterations).
    max_evaluations : int
        Residual evaluations (trial points included). IPOPT is checked once
        per iteration (it backtracks from an exception in a callback instead
        of stopping), so it may overrun by one line search.
    ftol, xtol, gtol : float
        The solver's own tolerances.
    optimality_tol : float
        Post-check: largest Gauss-Newton decrement, relative to the cost.
    trace : CostTrace, optional
        Receives the cost of every residual evaluation.
    progress : callable, optional
    label : str
        Prefix of progress lines.

    Returns
    -------
    SolverRun
    """
    if method not in METHODS:
        raise InputError(f"unknown fit method {method!r}; use gauss-newton, trf or ipopt")
    t_last = [0.0]

    def tick(n: int, cost: float) -> None:
        now = time.perf_counter()
        if progress and now - t_last[0] > 2.0:
            progress(f"  {label} evaluation {n}: cost {cost:.6g}")
            t_last[0] = now

    guard = _Guard(problem, max_iter, max_evaluations, trace, tick)
    stop, n_iter = "own", 0
    if method == "gauss-newton":
        res = levenberg_marquardt(guard.fun_jac, x0, lower, upper, fun=guard.fun,
                                  max_iter=max_iter, max_evaluations=max_evaluations,
                                  ftol=ftol, xtol=xtol, gtol=gtol)
        x, msg, n_iter = res.x, res.message, res.nit
        stop = {0: "max_iterations", 5: "max_evaluations"}.get(res.status, "own")
    elif method == "trf":
        guard.enforce = True
        try:
            res = least_squares(guard.fun, x0, jac=guard.jac, bounds=(lower, upper),
                                method="trf", x_scale="jac", ftol=ftol, xtol=xtol, gtol=gtol,
                                max_nfev=max_evaluations)
            x, msg, n_iter = res.x, str(res.message), int(res.njev or guard.n_jac)
            if res.status == 0:
                stop = "max_evaluations"
            elif res.status < 0:
                stop = "failed"
        except _Budget:
            x, n_iter, stop = guard.best_x, guard.n_jac, guard.tripped
            msg = f"{guard.tripped.replace('_', ' ')} budget spent"
    else:
        x, msg, n_iter, stop = _run_ipopt(guard, x0, lower, upper, max_iter)
    if x is None:
        x = np.asarray(x0, float)
    r, J = problem.residual_and_jacobian(x)
    cost = 0.5 * float(r @ r)
    optimal, dec = optimality_check(r, J, x, lower, upper, optimality_tol)
    status = classify(stop, optimal)
    if status == "stalled":
        msg = (f"{msg}; but a Gauss-Newton step would still lower the cost by "
               f"{100 * dec / max(cost, 1e-300):.3g}%: stalled before the least-squares minimum")
    elif status == "converged":
        msg = f"{msg} (Gauss-Newton decrement {dec / max(cost, 1e-300):.2g} of the cost)"
    return SolverRun(x, cost, status, str(msg), int(n_iter), guard.n_eval, guard.n_jac, dec,
                     optimal, stop)


def _run_ipopt(guard: _Guard, xi0, lo, hi, max_iter: int):
    """IPOPT on ``0.5 |r|^2`` with the exact gradient ``J^T r`` and the exact
    Gauss-Newton Hessian ``J^T J`` (``hessian_approximation="exact"``, the
    Hessian given by a callback; not limited-memory quasi-Newton).

    Returns ``(x, message, iterations, stop)``.
    """
    import casadi as ca

    n = xi0.size

    class _Hess(ca.Callback):
        # Jacobian of the gradient callback: J^T J (Gauss-Newton)
        def __init__(self, name):
            ca.Callback.__init__(self)
            self.construct(name, {})

        def get_n_in(self):
            return 3

        def get_n_out(self):
            return 2

        def get_sparsity_in(self, i):
            return [ca.Sparsity.dense(n, 1), ca.Sparsity.dense(1, 1),
                    ca.Sparsity.dense(1, n)][i]

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(n, n) if i == 0 else ca.Sparsity(n, 1)

        def eval(self, arg):
            _, J = guard.fun_jac(np.asarray(arg[0]).ravel())
            return [J.T @ J, ca.DM(ca.Sparsity(n, 1))]

    class _Grad(ca.Callback):
        def __init__(self, name):
            ca.Callback.__init__(self)
            self.construct(name, {})

        def get_n_in(self):
            return 2

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(n, 1) if i == 0 else ca.Sparsity.dense(1, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(1, n)

        def eval(self, arg):
            r, J = guard.fun_jac(np.asarray(arg[0]).ravel())
            return [(J.T @ r).reshape(1, -1)]

        def has_jacobian(self):
            return True

        def get_jacobian(self, name, inames, onames, opts_):
            self._hess = _Hess(name)
            return self._hess

    class _Cost(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.construct("gn_cost", {"enable_fd": False})

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(n, 1)

        def eval(self, arg):
            r = guard.fun(np.asarray(arg[0]).ravel())
            return [0.5 * float(r @ r)]

        def has_jacobian(self):
            return True

        def get_jacobian(self, name, inames, onames, opts_):
            self._grad = _Grad(name)
            return self._grad

    class _Iter(ca.Callback):
        # IPOPT takes an exception in a callback for a point it cannot evaluate and
        # backtracks, so the evaluation budget is enforced here, once per iteration
        def __init__(self):
            ca.Callback.__init__(self)
            self.construct("budget", {})

        def get_n_in(self):
            return ca.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return ca.nlpsol_out(i)

        def get_name_out(self, i):
            return "ret"

        def get_sparsity_in(self, i):
            name = ca.nlpsol_out(i)
            if name == "f":
                return ca.Sparsity.scalar()
            if name in ("x", "lam_x"):
                return ca.Sparsity.dense(n, 1)
            return ca.Sparsity(0, 0) if name == "lam_p" else ca.Sparsity(0, 1)

        def eval(self, arg):
            if guard.n_eval >= guard.max_eval:
                guard.tripped = "max_evaluations"
                return [1]
            return [0]

    cb = _Cost()
    it = _Iter()
    x = ca.MX.sym("x", n)
    solver = ca.nlpsol("fit", "ipopt", {"x": x, "f": cb(x)}, {
        "ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": int(max_iter),
        "ipopt.hessian_approximation": "exact", "ipopt.tol": 1e-8,
        "ipopt.sb": "yes", "iteration_callback": it,
    })
    try:
        sol = solver(x0=xi0, lbx=lo, ubx=hi)
    except RuntimeError:
        return guard.best_x, "IPOPT raised an error", guard.n_jac, "failed"
    st = solver.stats()
    xs = np.asarray(sol["x"]).ravel()
    ret = str(st["return_status"])
    if guard.tripped:
        stop = guard.tripped
    elif ret == "Maximum_Iterations_Exceeded":
        stop = "max_iterations"
    elif ret in _IPOPT_FAILED:
        stop = "failed"
    else:
        stop = "own"
    return xs, ret, int(st["iter_count"]), stop


__all__ = [
    "FAR_ABOVE_BEST",
    "METHODS",
    "STATUSES",
    "CostTrace",
    "SolverRun",
    "classify",
    "compare_time_to_cost",
    "far_above_best",
    "flag_local_minima",
    "optimality_check",
    "run_solver",
    "time_to_cost",
]
