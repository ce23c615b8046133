"""One convergence rule for every solver: post-check, statuses, budgets, far-above-best flags."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mfdopt.identification.solvers import (
    FAR_ABOVE_BEST,
    METHODS,
    CostTrace,
    classify,
    compare_time_to_cost,
    flag_local_minima,
    optimality_check,
    run_solver,
    time_to_cost,
)
from mfdopt.paths import data_dir

SYNTH = data_dir() / "synthetic_mfd"


class _Toy:
    """Least-squares toy with the interface of JointProblem."""

    def __init__(self, fun, jac):
        self.fun, self.jac = fun, jac

    def residual(self, x):
        return self.fun(np.asarray(x, float))

    def residual_and_jacobian(self, x):
        x = np.asarray(x, float)
        return self.fun(x), self.jac(x)

    def cost(self, x):
        r = self.residual(x)
        return 0.5 * float(r @ r)


def _rosenbrock(a=100.0):
    # a constant third residual keeps the minimum cost away from zero
    return _Toy(lambda x: np.array([a * (x[1] - x[0] ** 2), 1 - x[0], 0.1]),
                lambda x: np.array([[-2 * a * x[0], a], [-1.0, 0.0], [0.0, 0.0]]))


def _stairs():
    # the residual moves in steps of 0.1 while the Jacobian claims a smooth slope:
    # no step lowers the cost although the linear model promises 0.5% more
    t = np.array([1.05, 2.05])
    return _Toy(lambda x: np.concatenate([np.round(x * 10) / 10 - t, [1.0]]),
                lambda x: np.vstack([np.eye(2), np.zeros((1, 2))]))


LO, HI = np.array([-5.0, -5.0]), np.array([5.0, 30.0])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("ftol", [1e-8, 1e-1])
def test_every_solver_goes_through_the_same_post_check(method, ftol):
    prob = _rosenbrock()
    run = run_solver(prob, np.array([-1.2, 1.0]), LO, HI, method=method, ftol=ftol)
    # the status follows from the stop and the one post-check, recomputed here
    r, J = prob.residual_and_jacobian(run.x)
    ok, dec = optimality_check(r, J, run.x, LO, HI, 1e-5)
    assert run.optimal == ok and run.decrement == pytest.approx(dec, rel=1e-9, abs=1e-300)
    assert run.status == classify(run.stop, ok)
    assert run.success == (run.status == "converged")
    if ftol == 1e-8:
        assert run.status == "converged", run.message
        np.testing.assert_allclose(run.x, [1.0, 1.0], atol=1e-5)
    elif method != "ipopt":  # IPOPT has its own tolerance and is not loosened by ftol
        # a loose ftol stops these solvers early on their own: not convergence
        assert run.stop == "own" and run.status == "stalled", run.message
        assert "stalled" in run.message
    assert run.n_iterations > 0 and run.n_evaluations >= run.n_iterations
    assert run.n_jacobians >= 1


@pytest.mark.parametrize("method", ["gauss-newton", "trf"])
def test_stalled_run_is_reported_as_stalled(method):
    prob = _stairs()
    run = run_solver(prob, np.array([-1.2, 1.0]), LO, HI, method=method)
    assert run.stop == "own"
    assert run.status == "stalled" and not run.success, run.message
    assert run.decrement > 1e-3 * run.cost


def test_ipopt_on_a_stall_does_not_claim_convergence():
    # IPOPT backtracks on the staircase until its budget is spent
    run = run_solver(_stairs(), np.array([-1.2, 1.0]), LO, HI, method="ipopt",
                     max_evaluations=60)
    assert run.status in ("stalled", "max_evaluations") and not run.success


@pytest.mark.parametrize("method", METHODS)
def test_budgets_are_not_success_and_counts_are_recorded(method):
    prob = _rosenbrock()
    run = run_solver(prob, np.array([-1.2, 1.0]), LO, HI, method=method, max_iter=3)
    assert run.status == "max_iterations" and not run.success, run.message
    assert run.n_iterations <= 4
    run = run_solver(prob, np.array([-1.2, 1.0]), LO, HI, method=method, max_evaluations=5)
    assert run.status == "max_evaluations" and not run.success, run.message
    # IPOPT is checked once per iteration and may overrun by one line search
    assert run.n_evaluations <= (5 if method != "ipopt" else 30)


def _two_basins():
    # local minimum near x = -0.96 (cost ~0.18), global at x = 1 (cost 0.005)
    return _Toy(lambda x: np.array([x[0] ** 2 - 1, 0.3 * (x[0] - 1), 0.1]),
                lambda x: np.array([[2 * x[0]], [0.3], [0.0]]))


@pytest.mark.parametrize("method", METHODS)
def test_start_far_above_the_best_is_flagged(method):
    prob = _two_basins()
    lo, hi = np.array([-3.0]), np.array([3.0])
    runs = [run_solver(prob, np.array([x0]), lo, hi, method=method) for x0 in (2.0, -2.0)]
    assert [r.status for r in runs] == ["converged", "converged"]
    flag_local_minima(runs, ["start 1", "start 2"])
    assert runs[0].status == "converged" and not runs[0].flags
    assert runs[1].status == "local_minimum" and not runs[1].success
    note = runs[1].flags[0]
    assert f"{runs[1].cost:.6g}" in note and f"{runs[0].cost:.6g}" in note and "start 1" in note


def test_within_the_threshold_is_not_flagged():
    prob = _rosenbrock()
    a = run_solver(prob, np.array([-1.2, 1.0]), LO, HI)
    b = run_solver(prob, np.array([-1.2, 1.0]), LO, HI)
    b.cost = a.cost * (1 + 0.5 * FAR_ABOVE_BEST)
    flag_local_minima([a, b])
    assert a.status == b.status == "converged"
    b.cost = a.cost * (1 + 2 * FAR_ABOVE_BEST)
    flag_local_minima([a, b])
    assert b.status == "local_minimum"


def test_time_to_cost_on_traces():
    traces = {"a": [{"t_s": 0.0, "cost": 10.0}, {"t_s": 1.0, "cost": 5.0},
                    {"t_s": 2.0, "cost": 1.0}],
              "b": [{"t_s": 0.0, "cost": 20.0}, {"t_s": 3.0, "cost": 1.005},
                    {"t_s": 4.0, "cost": 2.0}]}
    out = compare_time_to_cost(traces)
    # the best *final* cost sets the target: a's 1.0, so the target is 1.01
    assert out["best_cost"] == 1.0 and out["target"] == pytest.approx(1.01)
    assert out["a"]["t_to_target_s"] == 2.0 and out["b"]["t_to_target_s"] == 3.0
    assert out["b"]["final_cost"] == 2.0
    assert time_to_cost(traces["b"], 0.5) is None


def test_cost_trace_of_a_solver_run():
    trace = CostTrace()
    prob = _rosenbrock()
    run = run_solver(prob, np.array([-1.2, 1.0]), LO, HI, trace=trace)
    pts = trace.to_list()
    costs = [p["cost"] for p in pts]
    assert all(b < a for a, b in zip(costs, costs[1:], strict=False))  # best so far
    assert costs[0] == pytest.approx(prob.cost(np.array([-1.2, 1.0])))
    assert costs[-1] == pytest.approx(run.cost, rel=1e-12)
    t = time_to_cost(pts, 1.01 * run.cost)
    assert t is not None and t <= pts[-1]["t_s"]


def test_nelder_mead_baseline_goes_through_the_post_check():
    from mfdopt.identification.baseline import fit_nelder_mead_per_test
    from mfdopt.identification.joint import FitOptions
    from mfdopt.identification.labdata import read_lab_csv

    tests = [read_lab_csv(SYNTH / "synthetic_mfd_harmonic_0.5Hz_800psi.csv")]
    same = FitOptions(n_starts=1, offsets="off", reweight=False, initial_gap="centre",
                      initial_force="measured")
    nm = fit_nelder_mead_per_test(tests, "mfd3", n_starts=1, max_fev=60, trace_points=5,
                                  options=same)
    run = nm.extra["per_test_runs"][0]
    assert run["status"] == "max_evaluations" and nm.status == "max_evaluations"
    assert not nm.success and run["evaluations"] <= 61
    assert run["gauss_newton_decrement"] > 0
    assert nm.n_evaluations == run["evaluations"]
    # the trace is scored after the run: its last point is the returned set
    assert nm.extra["trace"][-1]["cost"] == pytest.approx(nm.cost, rel=1e-12)


@pytest.mark.parametrize("flag,status", [("--max-iter", "max_iterations"),
                                         ("--max-evaluations", "max_evaluations")])
def test_fit_cli_reports_budget_statuses(tmp_path, flag, status):
    f = SYNTH / "synthetic_mfd_harmonic_0.5Hz_800psi.csv"
    out = tmp_path / "p.json"
    r = subprocess.run([sys.executable, "-m", "mfdopt", "fit", str(f), "--out", str(out),
                        "--starts", "1", flag, "2", "--json", "--quiet"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 1, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res["status"] == status and res["success"] is False
    assert {"n_iterations", "n_evaluations", "n_jacobians", "flags"} <= set(res)
    assert res["n_iterations"] >= 1 and res["n_evaluations"] >= res["n_iterations"]
    assert "DID NOT CONVERGE" in json.loads(out.read_text())["provenance"]["notes"]
