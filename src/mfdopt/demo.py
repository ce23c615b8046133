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

import time
from pathlib import Path

import numpy as np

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
    from mfdopt.plots.device import LoopData, actuation_text, plot_hysteresis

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


#: control cases of the demo's comparison
DEMO_CONTROLS = ("passive-off", "passive-on", "smc:1", "viscous")
#: the demo's design case: building, hazard, brace angles [deg] (the shipped toggle
#: layouts' 31.9 and 43.2), drift-ratio limit [-] and design stroke [m] (our choices),
#: most devices per story. Without the time-history refinement the convex sizing of
#: friction devices is optimistic: the demo reports the verdict the verification gives.
DEMO_DESIGN = {"building": "short", "hazard": "eq:elcentro1940_ns", "theta1_deg": 31.9,
               "theta2_deg": 43.2, "drift_limit": 0.005, "stroke_m": 0.03, "max_per_story": 4}
#: run length of the quick demo's design [s] (the record's strong part)
QUICK_DURATION_S = 8.0


def scale_like(fitted, source, target, name: str):
    """Scale a parameter set by the per-parameter ratio of two reference sets.

    ``mfd-200kN`` was made from ``mfd-prototype`` by scaling forces, travels and
    stiffnesses; applying the same ratio ``target / source`` to every value of
    ``fitted`` (ratio 1 where the source value is 0) gives the fitted device at
    the design size. Bounds, standard errors, intervals and the covariance
    scale with it, so the intervals stay those of the fit.

    Parameters
    ----------
    fitted, source, target : ParameterSet
        Same model.
    name : str

    Returns
    -------
    ParameterSet
    """
    from dataclasses import replace

    from mfdopt.models.parameters import Provenance

    if not fitted.model == source.model == target.model:
        raise InputError(f"scale_like: models differ ({fitted.model}, {source.model}, "
                         f"{target.model})")
    r = {n: (target.values[n] / source.values[n] if source.values[n] != 0 else 1.0)
         for n in fitted.names}
    unc = {}
    for n, u in fitted.uncertainty.items():
        if n == "covariance":
            names = list(u["names"])
            k = np.array([r[m] for m in names])
            unc[n] = {"names": names, "matrix": (np.asarray(u["matrix"]) * np.outer(k, k))
                      .tolist()}
        elif isinstance(u, dict) and n in r:
            unc[n] = {"stderr": u["stderr"] * abs(r[n]),
                      "ci95": sorted([u["ci95"][0] * r[n], u["ci95"][1] * r[n]])}
    prov = fitted.provenance
    return replace(
        fitted, name=name,
        values={n: v * r[n] for n, v in fitted.values.items()},
        bounds={n: tuple(sorted((lo * r[n], hi * r[n]))) for n, (lo, hi) in
                fitted.bounds.items()},
        actuation_max=target.actuation_max, actuation_nominal=target.actuation_nominal,
        uncertainty=unc,
        provenance=Provenance(
            source=prov.source, method=f"{prov.method}; scaled by {target.name} / {source.name} "
            "per parameter", date=prov.date, representative=True,
            notes=f"the fit of {fitted.name} scaled to the size of {target.name}"))


def _design_chain(fitted, out: Path, quick: bool) -> dict:
    """Steps 5-7: the design device, the design and the control comparison."""
    from mfdopt.design.limits import Limits
    from mfdopt.design.pipeline import run_design, write_result
    from mfdopt.design.refine import RefineOptions
    from mfdopt.design.spec import design_spec
    from mfdopt.fileio import write_json_atomic
    from mfdopt.models.parameters import load_parameter_set, save_parameter_set
    from mfdopt.report.design_data import compare_controls, read_design_result

    proto, big = load_parameter_set("mfd-prototype"), load_parameter_set("mfd-200kN")
    dev = scale_like(fitted, proto, big, "fitted-200kN")
    dev_path = (out / "fitted_200kN.json").resolve()
    save_parameter_set(dev, dev_path)
    from mfdopt.simulate.devices import device_capacity

    _say(f"5/8 the fitted device at design size: {dev.name}, capacity "
         f"{device_capacity(dev) / 1e3:.4g} kN ({big.name}: {device_capacity(big) / 1e3:.4g} kN)")
    dd = DEMO_DESIGN
    dur = QUICK_DURATION_S if quick else None
    spec = design_spec(
        name="demo", building=dd["building"], hazards=dd["hazard"], duration=dur,
        device=str(dev_path), stroke=dd["stroke_m"], brace="toggle",
        theta1_deg=dd["theta1_deg"], theta2_deg=dd["theta2_deg"],
        max_per_story=dd["max_per_story"],
        limits=Limits(drift_ratio=dd["drift_limit"], source="mfdopt demo"),
        # one KS aggregate of the story drifts: one adjoint sweep per gradient instead of
        # one forward direction per size. No bias updates: they move the continuous total by
        # about 0.1 device (0.8 %), below the rounding to whole devices that follows, and
        # cost a third of the refinement; tol is the one the bias updates would stop at.
        refine=RefineOptions(aggregate=True, bias_updates=0, tol=1e-3), source="mfdopt demo")
    _say(f"6/8 designing {dev.name} dampers for building {dd['building']} under "
         f"{dd['hazard']}" + (f" ({dur:g} s)" if dur else "")
         + f", drift ratio <= {dd['drift_limit']:g}")
    res = run_design(spec, progress=lambda text: _say(f"  {text}"))
    _say(f"  {res.status}: {res.message}")
    if res.layout is None or res.layout.n_devices == 0:
        raise InputError(f"demo design: {res.status}: {res.message}")
    write_result(res, out / "design.toml")
    d = read_design_result(out / "design.toml")
    _say(f"7/8 comparing {', '.join(DEMO_CONTROLS)} on the design under {dd['hazard']}")
    unc, runs = compare_controls(d, dd["hazard"], DEMO_CONTROLS)
    rows = [r.row() for r in runs]
    for r in rows:
        if r["status"] == "ok":
            _say(f"  {r['control']:12s} J1 {r['J1']:.4f}  J2 {r['J2']:.4f}  J3 {r['J3']:.4f}  "
                 f"J4 {r['J4']:.4g}  peak drift ratio {r['peak_drift_ratio']:.4g}")
        else:
            _say(f"  {r['control']:12s} {r['status']}: {r['message']}")
    write_json_atomic({"hazard": dd["hazard"], "duration_s": float(unc.time[-1]),
                       "controls": rows}, out / "comparison.json")
    return {"design": {"file": "design.toml", "device": dev.name, "building": dd["building"],
                       "hazard": dd["hazard"], "drift_limit": dd["drift_limit"],
                       "duration_s": float(unc.time[-1]), "status": res.status,
                       "total_devices": int(res.layout.total_devices),
                       "message": res.message},
            "comparison": rows}


def run_demo(out: str | Path = "out/demo", quick: bool = False) -> dict:
    """Run the demo (module docstring): the main job on the shipped data.

    Parameters
    ----------
    out : str or path
        Output folder (created): figures, the fit, the design, the reports,
        ``summary.json`` and ``summary.txt``.
    quick : bool
        Fewer tests and shorter runs, for a fast check.

    Returns
    -------
    dict
        The content of ``summary.json`` (with ``out``).
    """
    from mfdopt.fileio import write_json_atomic, write_text_atomic
    from mfdopt.identification.labdata import check_files
    from mfdopt.models.parameters import (
        available_parameter_sets,
        load_parameter_set,
        save_parameter_set,
    )
    from mfdopt.paths import data_dir
    from mfdopt.simulate.friction_step import DeviceSimulator

    t_start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    data = data_dir()
    from mfdopt.plots.device import natural_key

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
    if quick:
        synth = [f for f in synth if "0.5Hz" in f.name or "kobe" in f.name]
        brfd = brfd[2:5]

    _say(f"1/8 checking {len(synth) + len(brfd)} lab-test files in {data}")
    summaries = check_files([str(f) for f in synth + brfd])
    for s in summaries:
        _say(f"  {Path(s['file']).name}: {s['samples']} samples, {s['duration_s']:.1f} s at "
             f"{s['rate_hz']:.0f} Hz, {s['reversals']} reversals")

    sim = DeviceSimulator("mfd3")
    proto = load_parameter_set("mfd-prototype")
    harmonic = [f for f in synth if "harmonic" in f.name]
    quake = [f for f in synth if "_eq_" in f.name]
    _say(f"2/8 simulating {len(synth)} synthetic MFD tests with {proto.name}")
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
    _say(f"3/8 fitting the 3-stage model jointly to {len(train)} synthetic harmonic tests")
    res = fit([read_lab_csv(f) for f in train], "mfd3",
              options=FitOptions(n_starts=1 if quick else 2), progress=_fit_progress)
    save_parameter_set(res.parameters, out / "fitted_synthetic.json")
    from mfdopt.report.fit_data import fit_results_json

    write_json_atomic(fit_results_json(res, [str(f) for f in train]), out / "fit_results.json")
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
        _say(f"4/8 simulating {len(brfd)} real BRFD tests with {brfd_ps.name}")
        result["brfd"] = {"params": brfd_ps.name, "tests": _run_set(
            brfd, brfd_ps, DeviceSimulator(brfd_ps.model),
            "BRFD (real data, Coble et al.): model vs measured", out / "brfd_harmonic.png")}
    else:
        _say("4/8 no brfd-36lb parameter set shipped: skipping the BRFD comparison")

    chain = _design_chain(res.parameters, out, quick)
    result.update(chain)

    _say("8/8 writing the reports and the summary")
    # the two notebooks run in their own kernels: side by side on two cores
    from concurrent.futures import ThreadPoolExecutor

    from mfdopt.report.notebooks import render_report

    with ThreadPoolExecutor(2) as pool:
        job = pool.submit(render_report, "design", {
            "design": str((out / "design.toml").resolve()), "controls": list(DEMO_CONTROLS),
            "duration_s": None}, out / "report.html")
        job_id = pool.submit(render_report, "identification", {
            "params": str((out / "fitted_synthetic.json").resolve()),
            "tests": [str(f) for f in train],
            "fit_results": str((out / "fit_results.json").resolve())},
            out / "identification_report.html")
        rep, rep_id = job.result(), job_id.result()
    _say(f"  report.html: {rep.cells} cells, {rep.figures} figures, {rep.bytes / 1e6:.2f} MB, "
         f"{rep.wall_s:.1f} s")
    _say(f"  identification_report.html: {rep_id.figures} figures, {rep_id.wall_s:.1f} s")
    result["reports"] = {
        "design": {"file": "report.html", "figures": rep.figures, "bytes": rep.bytes,
                   "wall_s": rep.wall_s},
        "identification": {"file": "identification_report.html", "figures": rep_id.figures,
                           "bytes": rep_id.bytes, "wall_s": rep_id.wall_s}}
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
    d = result["design"]
    lines.append(f"design {d['file']} ({d['device']}, {d['building']}, {d['hazard']}, limit drift "
                 f"ratio {d['drift_limit']:g}): {d['status']}, {d['total_devices']} devices")
    lines.append(f"control comparison under {d['hazard']} ({d['duration_s']:.4g} s):")
    lines += [f"  {r['control']:12s} " + ("  ".join(f"{k} {r[k]:.4f}" for k in
                                                    ("J1", "J2", "J3", "J4"))
                                          if r["status"] == "ok" else r["status"])
              for r in result["comparison"]]
    lines.append("reports: report.html, identification_report.html")
    lines.append(f"wall time {result['wall_s']:.1f} s")
    write_text_atomic("\n".join(lines) + "\n", out / "summary.txt")
    _say(f"done in {result['wall_s']:.1f} s: figures and summary in {out}")
    return {**result, "out": str(out)}
