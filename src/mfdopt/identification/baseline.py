"""The thesis's identification method, as a baseline.

Cao (2016, section 2.5.1) fits each test separately by minimising
``J = ||F_model - F_measured||_2`` with Nelder-Mead (MATLAB ``fminsearch``)
from several initial guesses, then fits the pressure-dependent parameters
linearly over pressure. We reproduce that on the same model, the same
prepared data and the same compiled simulator as the joint fit:

1. per test, the actuation-dependent parameters are constants (levels
   ``Fc0_*``, ``Fs0_*``, ``sigma0_0``), the others free too; Nelder-Mead
   (scipy, bounded) on ``J^2`` from the data-driven guess plus ``n_starts - 1``
   perturbations, in variables scaled by the guess;
2. levels regressed through the origin on the actuation (``Fc = Cc p``),
   ``sigma0`` on ``alpha p + sigma0(0)``; the other parameters take the median
   over tests. Without actuation every parameter takes the median over tests.

The assembled set is then scored on the joint cost of
:mod:`mfdopt.identification.joint`, so both methods are compared on one
number.

Every per-test run goes through the post-check of the gradient solvers
(:func:`mfdopt.identification.solvers.optimality_check` on the per-test
problem's exact Jacobian) and gets one of their statuses: ``"converged"``
(Nelder-Mead met its tolerances and the check passes), ``"stalled"`` (it met
them, the check fails), ``"max_evaluations"`` (its budget ran out: evaluations
per start, or the wall-time cap per test). The result's status is the worst of
the tests' (converged only if all converged).

``trace_points > 0`` records the cost-versus-time trace on the joint
objective: during the run each test keeps its best point against wall time
(free), and afterwards the assembled set is scored at ``trace_points``
instants, every test at its best point of that instant (tests not yet started
at their guess). Scoring happens after the clock has stopped, so it costs the
method no time.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from datetime import date

import numpy as np
from scipy.optimize import minimize

from mfdopt.identification.diagnostics import evaluate_tests
from mfdopt.identification.initial import initial_guess
from mfdopt.identification.joint import FitOptions, FitResult, ParameterEstimate, report_tests
from mfdopt.identification.labdata import LabTest
from mfdopt.identification.prepare import prepare_tests
from mfdopt.identification.problem import JointProblem, default_free
from mfdopt.identification.solvers import classify, optimality_check
from mfdopt.models.friction import DeviceModel
from mfdopt.models.parameters import MODEL_PARAMS, SPECS, ParameterSet, Provenance
from mfdopt.simulate.sensitivity import SensitivitySimulator

_LEVELS = {"Fc0_fwd": "Cc_fwd", "Fc0_bwd": "Cc_bwd", "Fs0_fwd": "Cs_fwd", "Fs0_bwd": "Cs_bwd"}


def fit_nelder_mead_per_test(
    tests: list[LabTest],
    model: str = "mfd3",
    *,
    init: ParameterSet | None = None,
    fixed: dict[str, float] | None = None,
    n_starts: int = 3,
    seed: int = 0,
    max_fev: int = 3000,
    max_wall_s_per_test: float | None = None,
    trace_points: int = 0,
    options: FitOptions | None = None,
    progress: Callable[[str], None] | None = None,
    name: str | None = None,
    simulator: SensitivitySimulator | None = None,
) -> FitResult:
    """Per-test Nelder-Mead fits, then a linear fit over actuation (see module docstring).

    Parameters
    ----------
    tests : list of LabTest
    model : str
    init : ParameterSet, optional
        Replaces the data-driven guess of each test.
    fixed : dict, optional
        Parameters held fixed [SI].
    n_starts : int
        Starts per test.
    seed : int
    max_fev : int
        Function evaluations per start.
    max_wall_s_per_test : float [s], optional
        Wall-time cap of one test (all its starts); a start still running
        then stops with status ``"max_evaluations"``.
    trace_points : int
        Instants of the cost-versus-time trace on the joint objective
        (``extra["trace"]``; 0: none).
    options : FitOptions, optional
        Data preparation options (shared with the joint fit).
    progress : callable, optional
    name : str, optional
    simulator : SensitivitySimulator, optional
        Reuse compiled Functions.
    """
    opts = options or FitOptions()
    fixed = dict(fixed or {})
    t0 = time.perf_counter()
    with_act = tests[0].actuation is not None
    acts = [np.asarray(t.actuation, float) if t.actuation is not None else np.zeros(t.n)
            for t in tests]
    data = prepare_tests(tests, acts, max_step_travel=opts.max_step_travel,
                         min_rate_hz=opts.min_rate_hz)
    sim = simulator or SensitivitySimulator(DeviceModel(model), jit=opts.jit)
    names = MODEL_PARAMS[model]
    rng = np.random.default_rng(seed)
    per_test, statuses, reports, guesses, histories = [], [], [], [], []
    totals = [0, 0]
    for td in data:
        # per-test model: actuation-dependent parameters as constants, u = 0
        local = td.__class__(**{**td.__dict__, "drive": td.drive.__class__(
            **{**td.drive.__dict__, "actuation": np.zeros(td.drive.n)})})
        v0 = initial_guess([local], model, with_actuation=False)
        if init is not None:
            for n in names:
                if n in _LEVELS and with_act:
                    v0[n] = init.values[_LEVELS[n]] * float(np.mean(td.drive.actuation)) \
                        + init.values[n]
                elif n == "sigma0_0" and with_act:
                    v0[n] = init.values["alpha_sigma0"] * float(np.mean(td.drive.actuation)) \
                        + init.values["sigma0_0"]
                elif n not in _LEVELS.values() and n != "alpha_sigma0":
                    v0[n] = init.values[n]
        v0.update(fixed)
        free = [n for n in default_free(model, with_actuation=False) if n not in fixed]
        scale = np.array([abs(v0[n]) if v0[n] != 0 else SPECS[n].scale for n in free])
        prob = JointProblem(model, [local], v0, free, scale, simulator=sim)
        lo = np.array([SPECS[n].lower for n in free]) / scale
        hi = np.array([min(SPECS[n].upper, 1e3 * s) for n, s in zip(free, scale,
                                                                   strict=True)]) / scale
        best = None
        starts = [np.ones(len(free))] + [np.exp(rng.normal(0, 0.4, len(free)))
                                         for _ in range(n_starts - 1)]
        t_test = time.perf_counter()
        hist: list[tuple[float, np.ndarray]] = []
        n_ev = n_it = 0
        for k, x0 in enumerate(starts):
            x0 = np.clip(x0, lo, hi)
            track = _Tracker(prob, t0, t_test, max_wall_s_per_test, hist, trace_points > 0)
            try:
                res = minimize(track, x0, method="Nelder-Mead",
                               bounds=list(zip(lo, hi, strict=True)),
                               options={"maxfev": max_fev, "xatol": 1e-6, "fatol": 1e-9,
                                        "adaptive": True})
                x, fun, nfev, nit = res.x, float(res.fun), int(res.nfev), int(res.nit)
                stop = "own" if res.success else "max_evaluations"
                msg = str(res.message)
            except _WallCap:
                x, fun, nfev, nit = track.best_x, track.best, track.n, track.n
                stop, msg = "max_evaluations", f"wall-time cap of {max_wall_s_per_test:g} s"
            n_ev += nfev
            n_it += nit
            if best is None or fun < best[1]:
                best = (x, fun, stop, msg)
            if progress:
                progress(f"  {td.name} start {k + 1}/{n_starts}: J^2/2 = {fun:.6g} "
                         f"({nfev} evaluations, {msg})")
        # the post-check of every solver, on this test's problem
        r, J = prob.residual_and_jacobian(best[0])
        optimal, dec = optimality_check(r, J, best[0], lo, hi, opts.optimality_tol)
        st = classify(best[2], optimal)
        statuses.append(st)
        reports.append({"file": td.name, "status": st, "cost": best[1], "message": best[3],
                        "gauss_newton_decrement": dec, "evaluations": n_ev,
                        "iterations": n_it})
        totals[0] += n_it
        totals[1] += n_ev
        th = prob.theta(best[0])
        per_test.append({n: float(v) for n, v in zip(names, th, strict=True)})
        guesses.append({n: float(v) for n, v in zip(names, prob.theta(np.ones(len(free))),
                                                    strict=True)})
        histories.append([(t, dict(zip(names, map(float, prob.theta(xx)), strict=True)))
                          for t, xx, _ in hist])
    wall = time.perf_counter() - t0
    values = _assemble(per_test, data, names, with_act)
    u = np.array([float(np.mean(td.drive.actuation)) for td in data])
    values.update(fixed)
    ps = ParameterSet(
        name=name or f"nm-{model}", model=model, values=values,
        actuation_kind=(tests[0].actuation_kind or "none") if with_act else "none",
        actuation_max=float(max(np.max(a) for a in acts)) if with_act else 0.0,
        actuation_nominal=float(np.median(u)) if with_act else 0.0,
        provenance=Provenance(source=", ".join(td.name for td in data),
                              method="per-test Nelder-Mead then linear fit over actuation "
                                     "(thesis method, baseline)",
                              date=date.today().isoformat()),
    )
    # score on the joint problem (all tests, noise weights, no offsets)
    free = default_free(model, with_act)
    theta = np.array([values[n] for n in names])
    joint = JointProblem(model, data, values, free,
                         np.array([abs(values[n]) or SPECS[n].scale for n in free]),
                         simulator=sim)
    xi = np.array([values[n] for n in free]) / joint.scale
    cost = joint.cost(xi)
    _, diags = evaluate_tests(joint, theta, values)
    rows = report_tests(tests, ps)
    order = ["converged", "stalled", "max_evaluations", "max_iterations", "failed"]
    status = max(statuses, key=order.index)
    ok = status == "converged"
    n_bad = sum(s_ != "converged" for s_ in statuses)
    message = ("all per-test Nelder-Mead runs converged and passed the optimality check"
               if ok else f"{n_bad} of {len(statuses)} per-test Nelder-Mead runs did not "
               f"converge (worst: {status})")
    extra = {"per_test": per_test, "per_test_runs": reports}
    if trace_points > 0:
        extra["trace"] = _assembled_trace(joint, free, names, fixed, data, with_act, guesses,
                                          histories, wall, trace_points)
    return FitResult(
        success=ok, status=status, message=message,
        model=model, parameters=ps, cost=cost,
        estimates={n: ParameterEstimate(n, SPECS[n].unit, values[n], n in free) for n in names},
        free_names=free, correlation=np.zeros((0, 0)), tests=rows, diagnostics=diags,
        warnings=[] if ok else [message],
        starts=[], wall_s=wall, n_residuals=joint.n_res,
        extra=extra, n_iterations=totals[0], n_evaluations=totals[1], n_jacobians=0,
        method="nelder-mead-per-test",
    )


class _WallCap(Exception):
    """The wall-time cap of a test is spent."""


class _Tracker:
    """Objective of one per-test run: counts, keeps the best point and its time."""

    def __init__(self, prob, t0: float, t_test: float, cap: float | None,
                 hist: list, keep: bool) -> None:
        self.prob, self.t0, self.t_test, self.cap = prob, t0, t_test, cap
        self.hist, self.keep = hist, keep
        self.best, self.best_x, self.n = np.inf, None, 0

    def __call__(self, x):
        now = time.perf_counter()
        if self.cap is not None and now - self.t_test > self.cap and self.best_x is not None:
            raise _WallCap
        c = self.prob.cost(x)
        self.n += 1
        if c < self.best:
            self.best, self.best_x = c, np.array(x, float)
            if self.keep and (not self.hist or c < self.hist[-1][2]):
                self.hist.append((now - self.t0, self.best_x, c))
        return c


def _assemble(per_test: list[dict], data, names, with_act: bool) -> dict[str, float]:
    """Step 2 of the method: linear fits over actuation, medians elsewhere."""
    u = np.array([float(np.mean(td.drive.actuation)) for td in data])
    values = {n: float(np.median([p[n] for p in per_test])) for n in names}
    if with_act and np.ptp(u) > 0:
        for lvl, gain in _LEVELS.items():
            if lvl in names:
                y = np.array([p[lvl] for p in per_test])
                values[gain] = float(np.dot(u, y) / np.dot(u, u))
                values[lvl] = 0.0
        if "sigma0_0" in names:
            y = np.array([p["sigma0_0"] for p in per_test])
            a, b = np.polyfit(u, y, 1)
            values["alpha_sigma0"], values["sigma0_0"] = max(float(a), 0.0), max(float(b), 1e2)
    return values


def _assembled_trace(joint: JointProblem, free, names, fixed, data, with_act, guesses,
                     histories, wall: float, points: int) -> list[dict]:
    """Joint cost of the assembled set at ``points`` instants (see module docstring)."""
    first = max(min((h[0][0] for h in histories if h), default=wall), 1e-3)
    times = np.unique(np.concatenate([np.geomspace(first, wall, points),
                                      np.linspace(first, wall, points), [wall]]))
    out = []
    for t in times:
        current = []
        for g, h in zip(guesses, histories, strict=True):
            th = g
            for t_k, p_k in h:
                if t_k <= t:
                    th = p_k
            current.append(th)
        vals = _assemble(current, data, names, with_act)
        vals.update(fixed)
        c = joint.cost(np.array([vals[n] for n in free]) / joint.scale)
        # the cost of the set the method would return if stopped at t (not a
        # running minimum: the method never evaluates the joint cost itself)
        out.append({"t_s": float(t), "cost": float(c), "objective": 0})
    return out
