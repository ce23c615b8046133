"""Benchmark: joint gradient fit against the thesis's per-test Nelder-Mead, same model and data.

Cases: the synthetic MFD harmonic campaign (data/synthetic_mfd, without the
0.05 Hz / 0 psi test whose force is pure noise) and the 13 real BRFD harmonic
tests (data/friction_tests/brfd_dataset2). For each case both methods fit the
3-stage model from the same data-driven guess with the same number of starts,
on the same prepared data, the same compiled simulator and the same
objective (noise-weighted sum of squares, no offsets, no reweighting, no
initial-state nuisances), then:

* ``speedup`` = baseline wall time / joint wall time (goal >= 30);
* ``cost_ratio`` = joint final cost / baseline final cost (goal <= 1).

Also times one full default fit of the real data set (multi-start, offsets and
reweighting as ``mfdopt fit`` does; target under 60 s) and compares solver
formulations (Levenberg-Marquardt, scipy trf, IPOPT) on the synthetic case.
``--json`` prints one JSON object on the last line.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from mfdopt.identification.baseline import fit_nelder_mead_per_test
from mfdopt.identification.joint import FitOptions, fit
from mfdopt.identification.labdata import read_lab_csv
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
    ap.add_argument("--max-fev", type=int, default=3000, help="Nelder-Mead evaluations/start")
    ap.add_argument("--quick", action="store_true", help="three tests per case")
    ap.add_argument("--full-repeats", type=int, default=3,
                    help="runs of the full BRFD fit (the median is reported)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    # exactly the baseline's objective: no offsets, no reweighting, shoes centred with the
    # part before the first reversal washed out, first sample as the initial force
    same = FitOptions(n_starts=args.starts, offsets="off", reweight=False,
                      initial_gap="centre", initial_force="measured")
    out: dict = {"starts": args.starts}
    for case, files in cases(args.quick).items():
        tests = [read_lab_csv(f) for f in files]
        t0 = time.perf_counter()
        ours = fit(tests, "mfd3", options=same)
        t_ours = time.perf_counter() - t0
        t0 = time.perf_counter()
        nm = fit_nelder_mead_per_test(tests, "mfd3", n_starts=args.starts, max_fev=args.max_fev,
                                      options=same)
        t_nm = time.perf_counter() - t0
        out[case] = {
            "tests": len(files),
            "joint_wall_s": t_ours,
            "baseline_wall_s": t_nm,
            "speedup": t_nm / t_ours,
            "joint_cost": ours.cost,
            "baseline_cost": nm.cost,
            "cost_ratio": ours.cost / nm.cost,
            "joint_converged": ours.success,
            "baseline_converged": nm.success,
            "joint_rmse_N": [t["rmse_N"] for t in ours.tests],
            "baseline_rmse_N": [t["rmse_N"] for t in nm.tests],
        }
        print(f"{case}: joint {t_ours:.1f} s cost {ours.cost:.6g} | Nelder-Mead {t_nm:.1f} s "
              f"cost {nm.cost:.6g} | speedup {t_nm / t_ours:.1f} cost ratio "
              f"{ours.cost / nm.cost:.3f}", flush=True)
    # one full default fit of the real data set
    tests = [read_lab_csv(f) for f in cases(args.quick)["brfd"]]
    walls = []
    for _ in range(args.full_repeats):
        t0 = time.perf_counter()
        full = fit(tests, "mfd3", options=FitOptions())
        walls.append(time.perf_counter() - t0)
    out["brfd_full_fit_wall_s"] = float(np.median(walls))
    out["brfd_full_fit_wall_s_runs"] = walls
    out["brfd_full_fit_converged"] = full.success
    print(f"full default fit of the BRFD set: median {out['brfd_full_fit_wall_s']:.1f} s of "
          f"{len(walls)} runs ({full.status})", flush=True)
    # formulations on the synthetic case, one start each
    tests = [read_lab_csv(f) for f in cases(args.quick)["synthetic"]]
    forms = {}
    for method in ("gauss-newton", "trf", "ipopt"):
        t0 = time.perf_counter()
        r = fit(tests, "mfd3", options=replace(same, method=method, n_starts=1))
        forms[method] = {"wall_s": time.perf_counter() - t0, "cost": r.cost,
                         "converged": r.success}
        print(f"formulation {method:13s}: {forms[method]['wall_s']:.1f} s cost {r.cost:.6g} "
              f"({r.status})", flush=True)
    out["formulations"] = forms
    out["speedup"] = min(out[c]["speedup"] for c in ("synthetic", "brfd"))
    out["cost_ratio"] = max(out[c]["cost_ratio"] for c in ("synthetic", "brfd"))
    print(f"overall: speedup {out['speedup']:.1f} (goal >= 30), cost ratio "
          f"{out['cost_ratio']:.3f} (goal <= 1)")
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
