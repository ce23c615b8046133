"""Benchmark: joint gradient fit against the thesis's per-test Nelder-Mead, time to equal cost.

Cases: the synthetic MFD harmonic campaign (data/synthetic_mfd, without the
0.05 Hz / 0 psi test whose force is pure noise) and the 13 real BRFD harmonic
tests (data/friction_tests/brfd_dataset2). For each case both methods fit the
3-stage model from the same data-driven guess with the same number of starts,
on the same prepared data, the same compiled simulator and exactly the
baseline's objective (noise-weighted sum of squares, no offsets, no
reweighting, no initial-state nuisances), and both record their cost against
wall time on that objective:

* the joint fit: the best cost of every residual evaluation
  (``FitResult.extra["trace"]``);
* the baseline: the joint cost of the set it would assemble from each test's
  best point at that instant, scored after its clock has stopped
  (``trace_points``), so the scoring costs it no time.

The target is a cost within 1% of the best final cost either method reached.
``speedup`` = the baseline's time to the target / the joint fit's time to the
target. Where the baseline never gets there, ``baseline_reached`` is false and
the speedup is a **lower bound**: the baseline's whole budget (wall time) over
the joint fit's time to the target. The baseline's budget is stated in the
output: ``--max-fev`` Nelder-Mead evaluations per start and a wall-time cap of
``--baseline-wall`` seconds per test (all its starts), whichever comes first.
``cost_ratio`` = joint final cost / baseline final cost (goal <= 1).

Also times one full default fit of the real data set (multi-start, offsets and
reweighting as ``mfdopt fit`` does) and compares solver formulations
(Levenberg-Marquardt, scipy trf, IPOPT with the Gauss-Newton Hessian) on the
synthetic case with the same budgets, each through the same post-check, a
result more than 1% above the best of them flagged ``local_minimum``.
``--json`` prints one JSON object on the last line; ``--quick`` is a smoke
test (three tests per case, a 5 s cap per test).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from mfdopt.identification.baseline import fit_nelder_mead_per_test
from mfdopt.identification.joint import FitOptions, fit, flag_far_above_best
from mfdopt.identification.labdata import read_lab_csv
from mfdopt.identification.solvers import FAR_ABOVE_BEST, compare_time_to_cost
from mfdopt.paths import data_dir


def cases(quick: bool):
    d = data_dir()
    synth = [f for f in sorted((d / "synthetic_mfd").glob("synthetic_mfd_harmonic_*.csv"))
             if "0.05Hz_0psi" not in f.name]
    brfd = sorted((d / "friction_tests" / "brfd_dataset2").glob("harmonic_test*.csv"))
    if quick:
        synth = [f for f in synth if "0.5Hz" in f.name][:3]
        brfd = brfd[2:5]
    return {"synthetic": synth, "brfd": brfd}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=2, help="starts per method (same for both)")
    ap.add_argument("--max-fev", type=int, default=20000,
                    help="baseline: Nelder-Mead evaluations per start")
    ap.add_argument("--baseline-wall", type=float, default=None,
                    help="baseline: wall-time cap per test [s] (default 120, quick 5)")
    ap.add_argument("--trace-points", type=int, default=60,
                    help="baseline: instants at which its assembled set is scored")
    ap.add_argument("--quick", action="store_true", help="three tests per case, short caps")
    ap.add_argument("--full-repeats", type=int, default=1,
                    help="runs of the full BRFD fit (the median is reported)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    cap = args.baseline_wall if args.baseline_wall is not None else (5.0 if args.quick else 120.0)
    # exactly the baseline's objective: no offsets, no reweighting, shoes centred with the
    # part before the first reversal washed out, first sample as the initial force
    same = FitOptions(n_starts=args.starts, offsets="off", reweight=False,
                      initial_gap="centre", initial_force="measured")
    out: dict = {"starts": args.starts, "quick": args.quick, "target_rel": FAR_ABOVE_BEST,
                 "baseline_budget": {"max_fev_per_start": args.max_fev,
                                     "wall_cap_per_test_s": cap},
                 "joint_budget": {"max_iter": same.max_iter,
                                  "max_evaluations": same.max_evaluations,
                                  "screen_iter": same.screen_iter}}
    for case, files in cases(args.quick).items():
        tests = [read_lab_csv(f) for f in files]
        ours = fit(tests, "mfd3", options=same)
        nm = fit_nelder_mead_per_test(tests, "mfd3", n_starts=args.starts, max_fev=args.max_fev,
                                      max_wall_s_per_test=cap, trace_points=args.trace_points,
                                      options=same)
        tr_j, tr_b = ours.extra["trace"], nm.extra["trace"]
        cmp = compare_time_to_cost({"joint": tr_j, "baseline": tr_b})
        t_j, t_b = cmp["joint"]["t_to_target_s"], cmp["baseline"]["t_to_target_s"]
        reached = t_b is not None
        if t_j is None:
            speedup, kind = None, "joint never reached the target"
        elif reached:
            speedup, kind = t_b / t_j, "time to equal cost"
        else:
            speedup, kind = nm.wall_s / t_j, "lower bound: baseline budget / joint time to cost"
        out[case] = {
            "tests": len(files),
            "speedup": speedup,
            "speedup_kind": kind,
            "speedup_is_lower_bound": bool(t_j is not None and not reached),
            "baseline_reached": reached,
            "target_cost": cmp["target"],
            "joint_time_to_target_s": t_j,
            "baseline_time_to_target_s": t_b,
            "joint_wall_s": ours.wall_s,
            "baseline_wall_s": nm.wall_s,
            "joint_cost": ours.cost,
            "baseline_cost": nm.cost,
            "cost_ratio": ours.cost / nm.cost,
            "joint_status": ours.status,
            "baseline_status": nm.status,
            "joint_iterations": ours.n_iterations,
            "joint_evaluations": ours.n_evaluations,
            "joint_jacobians": ours.n_jacobians,
            "baseline_evaluations": nm.n_evaluations,
            "baseline_per_test": [{k: r[k] for k in ("file", "status", "cost", "evaluations")}
                                  for r in nm.extra["per_test_runs"]],
            "joint_rmse_N": [t["rmse_N"] for t in ours.tests],
            "baseline_rmse_N": [t["rmse_N"] for t in nm.tests],
            "joint_trace": [[p["t_s"], p["cost"]] for p in tr_j],
            "baseline_trace": [[p["t_s"], p["cost"]] for p in tr_b],
        }
        sp = "n/a" if speedup is None else f"{speedup:.1f}"
        print(f"{case}: joint cost {ours.cost:.6g} ({ours.status}) reached the target "
              f"{cmp['target']:.6g} at {t_j if t_j is None else round(t_j, 2)} s of "
              f"{ours.wall_s:.1f} s | Nelder-Mead cost {nm.cost:.6g} ({nm.status}) "
              + (f"at {t_b:.1f} s" if reached else "never")
              + f" of {nm.wall_s:.1f} s ({nm.n_evaluations} evaluations) | speedup {sp} "
              f"({kind}) cost ratio {ours.cost / nm.cost:.3f}", flush=True)
    # one full default fit of the real data set
    tests = [read_lab_csv(f) for f in cases(args.quick)["brfd"]]
    walls = []
    for _ in range(args.full_repeats):
        t0 = time.perf_counter()
        full = fit(tests, "mfd3", options=FitOptions())
        walls.append(time.perf_counter() - t0)
    out["brfd_full_fit_wall_s"] = float(np.median(walls))
    out["brfd_full_fit_wall_s_runs"] = walls
    out["brfd_full_fit_status"] = full.status
    print(f"full default fit of the BRFD set: median {out['brfd_full_fit_wall_s']:.1f} s of "
          f"{len(walls)} runs ({full.status})", flush=True)
    # formulations on the synthetic case, one start each, same budgets and post-check
    tests = [read_lab_csv(f) for f in cases(args.quick)["synthetic"]]
    results, walls = [], []
    for method in ("gauss-newton", "trf", "ipopt"):
        t0 = time.perf_counter()
        results.append(fit(tests, "mfd3", options=replace(same, method=method, n_starts=1)))
        walls.append(time.perf_counter() - t0)
    flag_far_above_best(results)
    forms = {}
    for r, w in zip(results, walls, strict=True):
        forms[r.method] = {"wall_s": w, "cost": r.cost, "status": r.status,
                           "iterations": r.n_iterations, "evaluations": r.n_evaluations,
                           "jacobians": r.n_jacobians, "flags": r.flags}
        print(f"formulation {r.method:13s}: {w:.1f} s cost {r.cost:.6g} ({r.status}; "
              f"{r.n_iterations} iterations, {r.n_evaluations} evaluations)", flush=True)
    out["formulations"] = forms
    sps = [out[c]["speedup"] for c in ("synthetic", "brfd")]
    out["speedup"] = None if any(s is None for s in sps) else min(sps)
    out["speedup_is_lower_bound"] = any(out[c]["speedup_is_lower_bound"]
                                        for c in ("synthetic", "brfd"))
    out["baseline_reached"] = all(out[c]["baseline_reached"] for c in ("synthetic", "brfd"))
    out["cost_ratio"] = max(out[c]["cost_ratio"] for c in ("synthetic", "brfd"))
    sp = "n/a" if out["speedup"] is None else f"{out['speedup']:.1f}"
    print(f"overall: speedup {sp}{' (lower bound)' if out['speedup_is_lower_bound'] else ''} "
          f"(goal >= 50), cost ratio {out['cost_ratio']:.3f} (goal <= 1), baseline reached "
          f"the target: {out['baseline_reached']}")
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
