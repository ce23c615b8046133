"""``mfdopt demo``: the main job on the shipped data.

Steps, each printed as it runs:

1. load and validate the shipped lab data (real BRFD tests, synthetic MFD campaign);
2. simulate the 3-stage model along every synthetic test with its truth set
   ``mfd-prototype`` and report the errors (they are the sensor noise);
3. fit the 3-stage model jointly to the synthetic 0.5 Hz harmonic tests (one
   gradient-based fit, pressure laws inside the model), compare the fitted
   parameters with the truth and predict the earthquake tests it never saw;
4. simulate the real BRFD tests with the fitted set ``brfd-36lb``;
5. draw hysteresis figures like the thesis's Figs. 2.21-2.30 and write
   ``summary.json`` and ``summary.txt`` under ``--out``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from mfdopt import jsonout
from mfdopt.errors import InputError


def _say(msg: str) -> None:
    print(msg, flush=True)


def _fit_progress(msg: str) -> None:
    from mfdopt.progress import stage

    stage("demo", f"fit: {msg}")


def _run_set(files, params, sim, label, out_png, max_rows=6):
    """Simulate each file with ``params``; return per-test metrics and write a figure."""
    from mfdopt.identification.labdata import read_lab_csv
    from mfdopt.identification.metrics import fit_metrics
    from mfdopt.identification.testsim import simulate_lab_test
    from mfdopt.report.device_plots import LoopData, actuation_text, plot_hysteresis

    rows, loops = [], []
    for i, f in enumerate(files, 1):
        t0 = time.perf_counter()
        test = read_lab_csv(f)
        resp = simulate_lab_test(params, test, sim)
        m = fit_metrics(test.force, resp.force)
        rows.append({"file": Path(f).name, **m.to_dict(), "wall_s": time.perf_counter() - t0})
        _say(f"  [{i}/{len(files)}] {Path(f).name}: RMSE {m.rmse_N:8.1f} N  "
             f"NRMSE {m.nrmse:.4f}  TRAC {m.trac:.4f}")
        if len(loops) < max_rows:
            loops.append(LoopData(f"{Path(f).stem}: RMSE {m.rmse_N:.4g} N", test.time,
                                  test.displacement, resp.velocity, resp.force,
                                  np.asarray(test.force), actuation_text(test)))
    plot_hysteresis(loops, out_png, title=label)
    return rows


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the demo; see the module docstring."""
    from mfdopt.fileio import write_json_atomic, write_text_atomic
    from mfdopt.identification.labdata import check_files
    from mfdopt.models.parameters import (
        available_parameter_sets,
        load_parameter_set,
        save_parameter_set,
    )
    from mfdopt.paths import data_dir
    from mfdopt.simulate.device import DeviceSimulator

    t_start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = data_dir()
    from mfdopt.report.device_plots import natural_key

    # numbers compared as numbers: 500psi before 1200psi
    synth = sorted((data / "synthetic_mfd").glob("synthetic_*.csv"),
                   key=lambda p: natural_key(p.name))
    brfd = sorted((data / "friction_tests" / "brfd_dataset2").glob("harmonic_test*.csv"),
                  key=lambda p: natural_key(p.name))
    if not synth:
        raise InputError(
            f"{data / 'synthetic_mfd'}: no synthetic files; run "
            "`mfdopt data synth --out data/synthetic_mfd`"
        )
    if args.quick:
        synth = [f for f in synth if "0.5Hz" in f.name or "kobe" in f.name]
        brfd = brfd[2:5]

    _say(f"1/5 checking {len(synth) + len(brfd)} lab-test files in {data}")
    summaries = check_files([str(f) for f in synth + brfd])
    for s in summaries:
        _say(f"  {Path(s['file']).name}: {s['samples']} samples, {s['duration_s']:.1f} s at "
             f"{s['rate_hz']:.0f} Hz, {s['reversals']} reversals")

    sim = DeviceSimulator("mfd3")
    proto = load_parameter_set("mfd-prototype")
    harmonic = [f for f in synth if "harmonic" in f.name]
    quake = [f for f in synth if "_eq_" in f.name]
    _say(f"2/5 simulating {len(synth)} synthetic MFD tests with {proto.name}")
    result = {"synthetic": {"params": proto.name}, "brfd": None}
    result["synthetic"]["harmonic"] = _run_set(
        harmonic, proto, sim, "Synthetic MFD, harmonic tests: model vs data",
        out / "synthetic_harmonic.png", max_rows=10)
    result["synthetic"]["earthquake"] = _run_set(
        quake, proto, sim, "Synthetic MFD, earthquake tests: model vs data",
        out / "synthetic_earthquake.png")

    from mfdopt.identification.joint import FitOptions, fit
    from mfdopt.identification.labdata import read_lab_csv

    train = [f for f in harmonic if "0.5Hz" in f.name]
    _say(f"3/5 fitting the 3-stage model jointly to {len(train)} synthetic harmonic tests")
    res = fit([read_lab_csv(f) for f in train], "mfd3",
              options=FitOptions(n_starts=1 if args.quick else 2), progress=_fit_progress)
    save_parameter_set(res.parameters, out / "fitted_synthetic.json")
    result["fit"] = {
        "status": res.status, "wall_s": res.wall_s, "warnings": res.warnings,
        "parameters": {n: {"fitted": e.value, "truth": proto.values[n], "stderr": e.stderr,
                           "identifiable": e.identifiable}
                       for n, e in res.estimates.items() if e.free},
    }
    _say(f"  {res.status} in {res.wall_s:.1f} s; largest error of an identifiable parameter "
         + "{:.2f}%".format(100 * max(abs(v["fitted"] / v["truth"] - 1)
                                      for v in result["fit"]["parameters"].values()
                                      if v["identifiable"] and v["truth"])))
    result["fit"]["earthquake_prediction"] = _run_set(
        quake, res.parameters, sim, "Harmonic fit predicting the earthquake tests",
        out / "fit_predicts_earthquakes.png")

    if "brfd-36lb" in available_parameter_sets():
        brfd_ps = load_parameter_set("brfd-36lb")
        _say(f"4/5 simulating {len(brfd)} real BRFD tests with {brfd_ps.name}")
        result["brfd"] = {"params": brfd_ps.name, "tests": _run_set(
            brfd, brfd_ps, DeviceSimulator(brfd_ps.model),
            "BRFD (real data, Coble et al.): model vs measured", out / "brfd_harmonic.png")}
    else:
        _say("4/5 no brfd-36lb parameter set shipped: skipping the BRFD comparison")

    _say("5/5 writing summary")
    result["wall_s"] = time.perf_counter() - t_start
    result["files"] = summaries
    write_json_atomic(result, out / "summary.json")
    lines = [f"mfdopt demo, {time.strftime('%Y-%m-%d %H:%M')}", ""]
    for key in ("harmonic", "earthquake"):
        rows = result["synthetic"][key]
        lines.append(f"synthetic {key} tests with {proto.name} (errors = sensor noise):")
        lines += [f"  {r['file']:45s} RMSE {r['rmse_N']:8.1f} N  NRMSE {r['nrmse']:.4f}"
                  for r in rows]
    lines.append(f"joint fit of the 0.5 Hz harmonic tests: {result['fit']['status']} in "
                 f"{result['fit']['wall_s']:.1f} s; earthquake tests predicted:")
    lines += [f"  {r['file']:45s} RMSE {r['rmse_N']:8.1f} N  NRMSE {r['nrmse']:.4f}"
              for r in result["fit"]["earthquake_prediction"]]
    if result["brfd"]:
        lines.append(f"BRFD tests with {result['brfd']['params']}:")
        lines += [f"  {r['file']:45s} RMSE {r['rmse_N']:8.1f} N  NRMSE {r['nrmse']:.4f}"
                  for r in result["brfd"]["tests"]]
    lines.append(f"wall time {result['wall_s']:.1f} s")
    write_text_atomic("\n".join(lines) + "\n", out / "summary.txt")
    _say(f"done in {result['wall_s']:.1f} s: figures and summary in {out}")
    print(jsonout.dumps({"out": str(out), "wall_s": result["wall_s"]}), file=sys.stderr)
    return 0
