"""Run an identification study from its config and write its committed results.

    python identification/run_study.py synthetic
    python identification/run_study.py synthetic --recovery
    python identification/run_study.py brfd
    python identification/run_study.py brfd --report-only

Each study folder gets ``results.json`` (all numbers), ``report.md`` (the
numbers with their reading), fitted parameter sets and PNG figures, written
through :mod:`mfdopt.report.study_files`. The BRFD study also writes the
shipped parameter set ``brfd-36lb``. Fits record their wall and CPU time.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from mfdopt.identification.align import simulate_aligned
from mfdopt.identification.joint import FitOptions, FitResult, fit
from mfdopt.identification.labdata import read_lab_csv
from mfdopt.identification.metrics import fit_metrics
from mfdopt.identification.synthetic import NoiseModel, write_campaign
from mfdopt.identification.testsim import simulate_lab_test
from mfdopt.models.parameters import (
    PARAMSET_DIR,
    SPECS,
    Provenance,
    load_parameter_set,
    save_parameter_set,
    write_json_atomic,
)
from mfdopt.paths import repo_dir
from mfdopt.report.device_plots import LoopData, plot_hysteresis
from mfdopt.report.study_files import rewrite_study_report, write_study_results
from mfdopt.simulate.device import DeviceSimulator

HERE = Path(__file__).resolve().parent


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def files_of(pattern: str, exclude: dict | None = None) -> list[Path]:
    paths = sorted(repo_dir().glob(pattern))
    return [p for p in paths if p.name not in (exclude or {})]


def estimates_table(res: FitResult, truth: dict | None = None) -> list[dict]:
    """Every parameter of the model: fitted ones with their flags, held ones as fixed."""
    rows = []
    for n, e in res.estimates.items():
        row = {"name": n, "unit": e.unit, "value": e.value, "free": e.free,
               "stderr": e.stderr, "ci95": list(e.ci95),
               "identifiable": e.identifiable if e.free else False,
               "at_bound": e.at_bound}
        if truth is not None:
            t = truth[n]
            row["truth"] = t
            row["rel_error"] = (e.value - t) / t if t else float("nan")
            row["covered"] = bool(e.ci95[0] <= t <= e.ci95[1]) if e.free else False
        rows.append(row)
    return rows


def complete_rows(rows: list[dict], fitted: Path, truth: dict | None = None) -> list[dict]:
    """``rows`` plus the held parameters, read from the saved set, for results written
    before the tables listed them (``--report-only`` on an older ``results.json``)."""
    if not fitted.exists():
        return rows
    ps = json.loads(fitted.read_text())
    have = {r["name"] for r in rows}
    out = list(rows)
    for n, v in ps["values"].items():
        if n in have:
            continue
        row = {"name": n, "unit": SPECS[n].unit, "value": v, "free": False,
               "stderr": float("nan"), "ci95": [float("nan")] * 2, "identifiable": False,
               "at_bound": False}
        if truth is not None:
            row.update(truth=truth[n], rel_error=(v - truth[n]) / truth[n] if truth[n]
                       else float("nan"), covered=False)
        out.append(row)
    order = list(ps["values"])
    return sorted(out, key=lambda r: order.index(r["name"]) if r["name"] in order else 99)


def flags(e: dict) -> str:
    """Flags of one table row: held fixed, not identifiable, at a bound."""
    if not e.get("free", True):
        return "fixed"
    out = []
    if not e["identifiable"]:
        out.append("not identifiable")
    if e["at_bound"]:
        out.append("at bound")
    return ", ".join(out) if out else "-"


def predict(params, paths, sim=None, align_lag_s=None):
    """Per-file metrics (and loops); with ``align_lag_s`` after removing a channel lag."""
    sim = sim or DeviceSimulator(params.model)
    rows, loops = [], []
    for p in paths:
        test, resp, extra = simulate_aligned(params, read_lab_csv(p), sim, align_lag_s)
        extra.pop("lag_at_limit", None)
        m = fit_metrics(test.force, resp.force)
        rows.append({"file": p.name, **m.to_dict(), **extra})
        loops.append(LoopData(p.name, test.time, test.displacement, resp.velocity, resp.force,
                              np.asarray(test.force)))
    return rows, loops


def small_amplitude_rmse(params, paths, fraction):
    """RMSE [N] where the stroke envelope is below ``fraction`` of its peak (ramps)."""
    from scipy.ndimage import maximum_filter1d

    sim = DeviceSimulator(params.model)
    out = {}
    for p in paths:
        test = read_lab_csv(p)
        resp = simulate_lab_test(params, test, sim)
        x = np.abs(np.asarray(test.displacement))
        win = max(3, int(round(test.rate_hz * 2.0 / max(1e-3, 1.0))))
        env = maximum_filter1d(x, size=min(win * 4, x.size))
        mask = env < fraction * x.max()
        if mask.sum() < 10:
            continue
        e = resp.force[mask] - test.force[mask]
        out[p.name] = float(np.sqrt(np.mean(e**2)))
    return out


def fmt(v, digits=4):
    return f"{v:.{digits}g}"


def timing(d: dict) -> str:
    """Wall time of a fit, with its CPU time (this process) where recorded [s]."""
    cpu = f", {d['cpu_s']:.1f} s CPU" if "cpu_s" in d else ""
    return f"{d['wall_s']:.1f} s wall{cpu}" if cpu else f"{d['wall_s']:.1f} s"


# --------------------------------------------------------------------------- synthetic
def run_synthetic(cfg: dict, out: Path) -> None:
    truth = load_parameter_set(cfg["truth"])
    opts = FitOptions(**cfg["options"])
    fit_paths = files_of(cfg["fit_files"], cfg["exclude"])
    val_paths = files_of(cfg["validate_files"])
    results: dict = {"config": cfg}
    # 1. noise-free recovery
    with tempfile.TemporaryDirectory() as tmp:
        say("noise-free campaign")
        write_campaign(tmp, noise=NoiseModel(0, 0, 0, bits=48))
        nf_paths = [p for p in sorted(Path(tmp).glob("synthetic_mfd_harmonic_*.csv"))
                    if p.name not in cfg["exclude"]]
        t0, c0 = time.perf_counter(), time.process_time()
        nf = fit([read_lab_csv(p) for p in nf_paths], cfg["model"], options=opts, progress=say)
        results["noise_free"] = {"status": nf.status, "message": nf.message,
                                 "wall_s": time.perf_counter() - t0,
                                 "cpu_s": time.process_time() - c0,
                                 "estimates": estimates_table(nf, truth.values),
                                 "tests": nf.tests}
    # 2. shipped noise
    say("campaign with the shipped noise")
    t0, c0 = time.perf_counter(), time.process_time()
    res = fit([read_lab_csv(p) for p in fit_paths], cfg["model"], options=opts, progress=say,
              name="synthetic-fit")
    results["noisy"] = {"status": res.status, "message": res.message,
                        "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                        "estimates": estimates_table(res, truth.values), "tests": res.tests,
                        "diagnostics": res.diagnostics, "warnings": res.warnings,
                        "starts": res.starts, "extra": res.extra,
                        "correlation": {"names": res.free_names,
                                        "matrix": np.round(res.correlation, 4).tolist()}}
    save_parameter_set(res.parameters, out / "fitted_mfd3.json")
    # 3. validation on the earthquake tests (never fitted)
    rows, loops = predict(res.parameters, val_paths)
    results["validation"] = rows
    plot_hysteresis(loops, out / "earthquake_validation.png",
                    title="Synthetic MFD: earthquake tests predicted by the harmonic fit")
    rows_fit, loops_fit = predict(res.parameters, fit_paths)
    for i, psi in enumerate(("500psi", "800psi", "1200psi", "1500psi")):
        sel = [lp for lp in loops_fit if lp.label.endswith(f"_{psi}.csv")]
        plot_hysteresis(sel, out / f"harmonic_{psi}.png",
                        title=f"Synthetic MFD at {psi[:-3]} psi: fit vs data (cf. thesis Fig. "
                              f"2.{21 + i})")
    write_study_results(results, out, lambda r: synthetic_report(r, out))


def synthetic_report(r: dict, out: Path) -> str:
    """``report.md`` of the synthetic study from its results (and the JSON files beside)."""
    nf, nz = r["noise_free"], r["noisy"]
    truth = {e["name"]: e["truth"] for e in nz["estimates"]}
    truth.update(load_parameter_set(r["config"]["truth"]).values)
    nf_rows = complete_rows(nf["estimates"], out / "fitted_mfd3.json", truth)
    nz_rows = complete_rows(nz["estimates"], out / "fitted_mfd3.json", truth)
    noisy_flags = {e["name"]: flags(e) for e in nz_rows}
    ident = {e["name"]: e["identifiable"] for e in nz_rows}
    lines = [
        "# Synthetic MFD campaign: joint identification study",
        "",
        "Generated by `python identification/run_study.py synthetic` from `config.json`.",
        "Truth: the representative set `mfd-prototype` (ours). Data: `data/synthetic_mfd/` "
        "(synthetic, seeded). Model: 3-stage MFD, pressure laws of thesis Table 2.2 inside the "
        "model, one joint fit of all harmonic tests.",
        "",
        "## 1. Noise-free data: recovery",
        "",
        f"Status: **{nf['status']}** ({nf['message']}), {timing(nf)}.",
        "",
        "Every parameter of the model is listed; flags: *fixed* (held at the thesis's value, "
        "not fitted), *not identifiable* (relative standard error above 50% or in the null "
        "space of the Jacobian), *at bound*. The flags of the noisy fit (section 2) decide "
        "which parameters count as identifiable.",
        "",
        "| parameter | truth | fitted | rel. error | flags (this fit) | flags (noisy fit) |",
        "|---|---|---|---|---|---|",
    ]
    for e in nf_rows:
        err = f"{100 * e['rel_error']:+.3f}%" if np.isfinite(e["rel_error"]) else (
            "exact" if e["value"] == e["truth"] else f"{e['value'] - e['truth']:+.3g}")
        lines.append(f"| {e['name']} | {fmt(e['truth'])} | {fmt(e['value'])} | {err} | "
                     f"{flags(e)} | {noisy_flags[e['name']]} |")
    worst = max(abs(e["rel_error"]) for e in nf_rows if ident[e["name"]])
    lines += ["", f"Largest error over the identifiable parameters: **{100 * worst:.3f}%** "
              "(requirement: within 1%).", "",
              "## 2. Shipped noise: estimates and 95% intervals", "",
              f"Status: **{nz['status']}** ({nz['message']}), {timing(nz)} "
              f"({len(nz['starts'])} runs incl. refinement).", "",
              "| parameter | truth | fitted | std. error | 95% interval | covers truth | "
              "flags |", "|---|---|---|---|---|---|---|"]
    for e in nz_rows:
        if not e.get("free", True):
            lines.append(f"| {e['name']} | {fmt(e['truth'])} | {fmt(e['value'])} | - | - | - | "
                         "fixed |")
            continue
        lines.append(f"| {e['name']} | {fmt(e['truth'])} | {fmt(e['value'])} | "
                     f"{fmt(e['stderr'], 3)} | [{fmt(e['ci95'][0])}, {fmt(e['ci95'][1])}] | "
                     f"{'yes' if e['covered'] else '**no**'} | {flags(e)} |")
    cov = [e["covered"] for e in nz["estimates"] if e["identifiable"]]
    lines += ["", f"Coverage: {sum(cov)} of {len(cov)} identifiable parameters (calibrated 95% "
              f"intervals miss {0.05 * len(cov):.1f} of {len(cov)} on average)"
              + "".join(f"; {e['name']} lies {(e['value'] - e['truth']) / e['stderr']:+.1f} "
                        "standard errors from the truth"
                        for e in nz["estimates"] if e["identifiable"] and not e["covered"])
              + ".", ""]
    if nz["warnings"]:
        lines += ["Warnings of the fit:", ""] + [f"- {w}" for w in nz["warnings"]] + [""]
    lines += ["Intervals come from the Gauss-Newton sandwich covariance. Its middle term has "
              "three parts: white force noise and a first-order (AR(1)) drift per test (the "
              "correlation time pooled over the tests), and the noise of the recorded stroke "
              "propagated through the fitted model by Monte Carlo (the stroke drives the "
              "model, so its noise reaches the force where the force is stiff in the stroke: "
              "release, gap and anchor rise). Per-test load-cell offsets, initial gap "
              "positions and initial held forces are estimated as nuisance parameters.", ""]
    calib = out / "interval_calibration.json"
    if calib.exists():
        c = json.loads(calib.read_text())
        labels = {
            "white_force_only": "white force noise only",
            "white_force_and_drift": "white force noise and drift",
            "white_force_and_stroke": "white force noise and stroke noise",
            "full": "full sensor model (as shipped)",
            "white_force_and_stroke_no_input_mc":
                "ablation: stroke noise, stroke treated as exact in the covariance",
            "white_force_only_first_sample_f0":
                "ablation: white noise, first force sample taken as the initial held force",
        }
        lines += ["Calibration (`identification/calibrate_intervals.py`: the harmonic "
                  "campaign regenerated with other noise seeds and refitted; z-scores "
                  "`(fitted - truth) / stderr` of the identifiable parameters, which scatter "
                  "with standard deviation 1 and 5% beyond 1.96 when the intervals are "
                  "right):", "", "| case | seeds | z-scores | std of z | beyond 1.96 |",
                  "|---|---|---|---|---|"]
        for k, label in labels.items():
            if k in c:
                b = c[k]
                lines.append(f"| {label} | {len(b['seeds'])} | {b['n']} | {b['std_of_z']:.2f} | "
                             f"{100 * b['fraction_beyond_1.96']:.1f}% |")
        n = c["full"]["n"] if "full" in c else 100
        lines += ["", f"Sampling alone, at {n} z-scores, moves the standard deviation by about "
                  f"{2 / np.sqrt(2 * n):.2f} and the share beyond 1.96 by about "
                  f"{200 * np.sqrt(0.05 * 0.95 / n):.0f} points (two standard errors, and "
                  "more since the z-scores of one seed are correlated). The two ablations show "
                  "what the method needs to get there: without the Monte Carlo term the "
                  "stroke noise, which least squares takes as exact input, makes the "
                  "intervals of the stiff-stage parameters too narrow; with the first "
                  "measured sample as the initial state its noise enters the slow start of "
                  "each test, where the low-velocity friction is seen.", ""]
    lines += coverage_section(out)
    lines += [
              "## 3. Fit quality and where the error sits", "",
              "| test | RMSE [N] | NRMSE | TRAC | RMS near reversal [N] | RMS sliding [N] | "
              "share of SSE near reversal |", "|---|---|---|---|---|---|---|"]
    for t, d in zip(nz["tests"], nz["diagnostics"], strict=True):
        lines.append(f"| {t['file']} | {t['rmse_N']:.1f} | {t['nrmse']:.4f} | "
                     f"{t['trac']:.5f} | {d['rms_near_reversal_N']:.1f} | "
                     f"{d['rms_sliding_N']:.1f} | {d['share_of_sse_near_reversal']:.2f} |")
    lines += ["", "## 4. Harmonic fit predicting the earthquake tests (not fitted)", "",
              "| test | RMSE [N] | NRMSE | MAE [N] | TRAC |", "|---|---|---|---|---|"]
    for t in r["validation"]:
        lines.append(f"| {t['file']} | {t['rmse_N']:.1f} | {t['nrmse']:.4f} | {t['mae_N']:.1f} |"
                     f" {t['trac']:.5f} |")
    floor = float(np.median([t["rmse_N"] for t in nz["tests"]]))
    eq = [t["rmse_N"] for t in r["validation"]]
    lines += ["", f"The fitted harmonic tests leave {floor:.0f} N RMS (median), the level of the "
              f"sensor noise; the earthquake errors are {min(eq):.0f}-{max(eq):.0f} N, "
              f"{min(eq) / floor:.1f} to {max(eq) / floor:.1f} times that, on motions with many "
              "partial reversals the fit never saw.", ""]
    lines += recovery_section(out)
    lines += ["Figures: `harmonic_*psi.png`, `earthquake_validation.png`.", ""]
    return "\n".join(lines)


def run_recovery(cfg: dict, out: Path) -> None:
    """Sharp reference data fitted by the smooth model: the bias that is left."""
    from mfdopt.identification.recovery import harmonic_tests, lab_tests, recovery_table

    rc = cfg["recovery"]
    truth = load_parameter_set(cfg["truth"])
    opts = FitOptions(**rc["options"])
    harmonic = tuple((float(f), float(p)) for f, p in rc["harmonic"])
    results: dict = {"config": rc, "fits": {}}
    data = {}
    for gen in ("sharp", "smooth"):
        say(f"{gen} campaign")
        t0 = time.perf_counter()
        data[gen] = harmonic_tests(truth, generator=gen, harmonic=harmonic,
                                   cycles=rc["cycles"], rtol=rc["rtol"], atol=rc["atol"],
                                   progress=say)
        results[f"{gen}_generation_s"] = time.perf_counter() - t0
    # the fit with the shipped noise on the sharp data gives the standard errors
    order = [("sharp", "noisy"), ("sharp", "noise_free"), ("smooth", "noisy"),
             ("smooth", "noise_free")]
    fits = {}
    for gen, kind in order:
        say(f"fit: {gen} data, {kind}")
        noise = NoiseModel() if kind == "noisy" else None
        tests = lab_tests(data[gen], noise, seed=rc["noise_seed"])
        t0 = time.perf_counter()
        res = fit(tests, cfg["model"], options=opts, progress=say)
        fits[(gen, kind)] = res
        se = None if kind == "noisy" else {n: e.stderr for n, e in
                                           fits[(gen, "noisy")].estimates.items()}
        results["fits"][f"{gen}_{kind}"] = {
            "status": res.status, "message": res.message, "wall_s": time.perf_counter() - t0,
            "estimates": recovery_table(res, truth.values, se),
            "rmse_N": {t["file"]: t["rmse_N"] for t in res.tests}}
    write_json_atomic(results, out / "recovery.json")
    say(f"wrote {out / 'recovery.json'}")


def coverage_section(out: Path, path: Path | None = None) -> list[str]:
    """Report text of ``interval_coverage.json``: sandwich against bootstrap intervals."""
    path = path or out / "interval_coverage.json"
    if not path.exists():
        return []
    c = json.loads(path.read_text())
    s, camp, b = c["summary"], c["campaign"], c["bootstrap"]
    methods = [m for m in ("sandwich", "basic", "percentile", "normal") if m in s]
    label = {"sandwich": "sandwich", "basic": "bootstrap basic",
             "percentile": "bootstrap percentile", "normal": "bootstrap normal"}
    nseed = len(c["seeds"])
    fails = sum(r["failures"] for r in c["runs"].values())
    unconv = sum(r["not_converged"] for r in c["runs"].values())
    nrep = b["replicas"] * nseed
    width = ""
    shipped = out / "results.json"
    if shipped.exists():
        se0 = {e["name"]: e["stderr"] for e in json.loads(shipped.read_text())["noisy"][
            "estimates"] if e.get("free", True) and e["identifiable"]}
        ratios = [np.median([r["parameters"][n]["stderr"] for r in c["runs"].values()])
                  / se0[n] for n in se0 if n in s["sandwich"]["per_parameter"]]
        if ratios:
            width = (f"their standard errors are {np.median(ratios):.2f} times those of the "
                     f"shipped 10-cycle fit (median over parameters, range "
                     f"{min(ratios):.2f}-{max(ratios):.2f}). ")
    from scipy.stats import binom

    inside = [k for k in range(nseed + 1) if 0.90 <= k / nseed <= 0.98]
    p_in = float(sum(binom.pmf(k, nseed, 0.95) for k in inside))
    lines = ["### Coverage over noise seeds: sandwich and parametric bootstrap", "",
             "`identification/calibrate_intervals.py --coverage` regenerates the harmonic "
             f"campaign with the full sensor model for {nseed} noise seeds, fits it "
             f"({camp['fit']}) and builds, per seed, the sandwich intervals and the parametric "
             f"bootstrap intervals (`mfdopt.identification.bootstrap`, {b['replicas']} replicas "
             f"warm-started with at most {b['max_iter']} evaluations, the parameters flagged "
             "not identifiable held at their fitted values; the three bootstrap "
             "constructions from the same replicas). To fit in the CPU budget the campaign is "
             f"reduced to {camp['cycles']} cycles per test instead of 10; the test matrix "
             "(both frequencies, every pressure), the rate and the sensor model are the "
             f"shipped ones, so the intervals are built from the same kind of information; "
             f"{width}"
             f"CPU: {c['cpu_s'] / 60:.0f} min in total ({c['wall_s'] / 60:.0f} min wall on "
             f"a shared machine). Replicas: {nrep}, of which {fails} failed and {unconv} "
             "were kept at their iteration limit.", "",
             "Coverage of the truth by the 95% intervals, per identifiable parameter "
             "(covered / seeds) with the Clopper-Pearson 95% interval of the coverage:", "",
             "| parameter | " + " | ".join(label[m] for m in methods) + " |",
             "|---|" + "---|" * len(methods)]
    names = list(s["sandwich"]["per_parameter"])
    for n in names:
        cells = []
        for m in methods:
            p = s[m]["per_parameter"].get(n)
            if p is None:
                cells.append("-")
                continue
            lo, hi = p["clopper_pearson_95"]
            mark = " **!**" if p["significantly_outside_90_98"] else ""
            cells.append(f"{p['covered']}/{p['n']} [{100 * lo:.0f}, {100 * hi:.0f}]%{mark}")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    cells = []
    for m in methods:
        p = s[m]["pooled"]
        lo, hi = p["clopper_pearson_95"]
        cells.append(f"**{100 * p['coverage']:.1f}%** ({p['covered']}/{p['n']}; "
                     f"[{100 * lo:.1f}, {100 * hi:.1f}]%)")
    lines.append("| pooled | " + " | ".join(cells) + " |")
    cells = ["**yes**" if s[m]["accepted"] else "no" for m in methods]
    lines.append("| accepted | " + " | ".join(cells) + " |")
    spread = [p["bootstrap_std"] / p["stderr"] for r in c["runs"].values()
              for p in r["parameters"].values()
              if p["identifiable"] and "bootstrap_std" in p and p["stderr"] > 0]
    zs = [(p["value"] - p["truth"]) / p["stderr"] for r in c["runs"].values()
          for p in r["parameters"].values() if p["identifiable"] and p["stderr"] > 0]
    if spread:
        q1, q2, q3 = np.percentile(spread, [25, 50, 75])
        lines += ["", f"Spread of the replica estimates against the sandwich standard error "
                  f"of the same fit: median {q2:.2f} (quartiles {q1:.2f}, {q3:.2f}) over "
                  f"{len(spread)} parameter-seed pairs. The z-scores `(fitted - truth) / "
                  f"stderr` of the sandwich have standard deviation {np.std(zs):.2f} "
                  f"({len(zs)} values). {unconv} of {nrep} replica refits stopped at their "
                  f"limit of {b['max_iter']} evaluations: a warm start sets the model "
                  "parameters only (the fit restarts its per-test nuisances, initial gap and "
                  "held force, from their defaults), and a refit cut short can stay nearer "
                  "the fitted values than its own optimum: the likely reason for a replica "
                  "spread below the sandwich standard error (not measured here: refitting "
                  "every replica to convergence did not fit in the CPU budget)."]
    lines += ["", f"Acceptance statement: {c['acceptance']} (**!** marks such a parameter). "
              f"With {nseed} seeds a per-parameter coverage inside [90, 98]% means "
              f"{' or '.join(str(k) for k in inside) or 'no count'} of {nseed}, which even "
              f"exact 95% intervals hit with probability {p_in:.2f}; the "
              "per-parameter rows can therefore only reveal gross miscalibration, and the "
              "pooled figure carries the test. Its Clopper-Pearson interval treats the "
              "parameters of one seed as independent, which they are not (they share one "
              "noise draw), so it is optimistic.", ""]
    return lines


def recovery_section(out: Path) -> list[str]:
    """Report section of ``recovery.json`` (empty when it has not been run)."""
    path = out / "recovery.json"
    if not path.exists():
        return []
    r = json.loads(path.read_text())
    rc, f = r["config"], r["fits"]
    tests = ", ".join(f"{fr:g} Hz at {p:g} psi" for fr, p in rc["harmonic"])
    lines = ["## 5. Recovery from data the fit's model did not make", "",
             "The campaign above is generated by the same smooth model and fixed-step "
             "integrator that the fit uses, so its recovery is circular. Here the data come "
             "from the sharp model (`Smoothing.sharp()`: exact sign, abs, max and min) "
             "integrated by the reference integrator "
             "(`mfdopt.simulate.reference.reference_device_response`, `solve_ivp` Radau at "
             f"rtol {rc['rtol']:g}, atol {rc['atol']:g}, reversals as events), and are fitted "
             "by the ordinary joint fit with the smooth default model "
             f"(`FitOptions({', '.join(f'{k}={v}' for k, v in rc['options'].items())})`). "
             f"Tests: plain sines of 1 in, {rc['cycles']} cycles at 100 Hz: {tests}. "
             "The same strokes generated by the smooth model give the circular reference. "
             f"Noise: none, or the shipped sensor model (`NoiseModel()`, seed "
             f"{rc['noise_seed']}, the same draw for both generators). Generated by "
             "`python identification/run_study.py synthetic --recovery` "
             "(`recovery.json`).", "",
             "Bias in standard errors uses the standard errors of the fit with the shipped "
             "noise on the same generator's data.", "",
             "| parameter | sharp, noise-free: rel. error | in std. errors | sharp, shipped "
             "noise: rel. error | in std. errors | smooth (circular), noise-free: rel. error "
             "| smooth, shipped noise: in std. errors | flags (sharp, noisy) |",
             "|---|---|---|---|---|---|---|---|"]
    sn = {e["name"]: e for e in f["sharp_noise_free"]["estimates"]}
    sz = {e["name"]: e for e in f["sharp_noisy"]["estimates"]}
    mn = {e["name"]: e for e in f["smooth_noise_free"]["estimates"]}
    mz = {e["name"]: e for e in f["smooth_noisy"]["estimates"]}
    worst, worst_se = 0.0, 0.0
    for n, e in sz.items():
        flag = flags({"free": True, "identifiable": e["identifiable"],
                      "at_bound": e["at_bound"]})
        lines.append(f"| {n} | {100 * sn[n]['rel_error']:+.3f}% | "
                     f"{sn[n]['error_in_stderr']:+.2f} | {100 * e['rel_error']:+.3f}% | "
                     f"{e['error_in_stderr']:+.2f} | {100 * mn[n]['rel_error']:+.3f}% | "
                     f"{mz[n]['error_in_stderr']:+.2f} | {flag} |")
        if e["identifiable"]:
            worst = max(worst, abs(sn[n]["rel_error"]))
            worst_se = max(worst_se, abs(sn[n]["error_in_stderr"]))
    st = ", ".join(f"{k.replace('_', ' ')}: {v['status']}" for k, v in f.items())
    lines += ["", f"Fits: {st}. Over the parameters identifiable in the noisy sharp fit, the "
              f"noise-free bias the smoothing leaves is at most {100 * worst:.3f}% of the value "
              f"and {worst_se:.2f} standard errors of the shipped-noise fit.", ""]
    return lines


# --------------------------------------------------------------------------- BRFD
def run_brfd(cfg: dict, out: Path) -> None:
    opts = FitOptions(**cfg["options"])
    paths = files_of(cfg["fit_files"])
    folder = paths[0].parent
    results: dict = {"config": cfg, "fits": {}, "holdout": {}}
    fitted = {}
    for model in cfg["models"]:
        say(f"fitting {model} on all {len(paths)} harmonic tests")
        t0, c0 = time.perf_counter(), time.process_time()
        res = fit([read_lab_csv(p) for p in paths], model, options=opts, progress=say,
                  name=f"brfd-{model}")
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        fitted[model] = res
        results["fits"][model] = {
            "status": res.status, "message": res.message, "wall_s": wall, "cpu_s": cpu,
            "cost": res.cost, "estimates": estimates_table(res), "tests": res.tests,
            "diagnostics": res.diagnostics, "warnings": res.warnings, "starts": res.starts,
            "extra": res.extra,
        }
        save_parameter_set(res.parameters, out / f"fitted_{model}.json")
    # shipped parameter set
    ps = fitted["mfd3"].parameters
    ps = replace(ps, name=cfg["parameter_set"], provenance=Provenance(
        source="BRFD harmonic tests 00-12, 36 lb band tension (Coble, Huggins, Cao, Ricles, "
               "Downey 2022, CC BY-SA 4.0), data/friction_tests/brfd_dataset2",
        method=ps.provenance.method + "; identification/brfd study",
        date=ps.provenance.date, representative=False,
        notes="Fitted at one band tension (36 lb = 160 N): friction levels are constants. "
              "Derived from CC BY-SA 4.0 data and shared under the same licence."))
    save_parameter_set(ps, out / f"{cfg['parameter_set']}.json")
    save_parameter_set(ps, PARAMSET_DIR / f"{cfg['parameter_set']}.json")
    # plots of the fits
    for model, res in fitted.items():
        rows, loops = predict(res.parameters, paths)
        for i in range(0, len(loops), 5):
            plot_hysteresis(loops[i:i + 5], out / f"fit_{model}_{i // 5 + 1}.png",
                            title=f"BRFD: {model} fitted to the 13 harmonic tests")
    # hold-out: train on two amplitudes, predict the third and the separate 1 Hz test
    train = [folder / n for n in cfg["holdout"]["train"]]
    test = [(folder / n).resolve() for n in cfg["holdout"]["test"]]
    lag = cfg.get("align_lag_s")
    for model in cfg["models"]:
        say(f"hold-out fit of {model}")
        res = fit([read_lab_csv(p) for p in train], model, options=opts, progress=say)
        rows, loops = predict(res.parameters, test, align_lag_s=lag)
        results["holdout"][model] = {"status": res.status, "tests": rows}
        plot_hysteresis(loops, out / f"holdout_{model}.png",
                        title=f"BRFD hold-out: {model} trained on 19 and 58 mm tests, "
                              "predicting 39 mm and the 1 Hz test (channel lag removed)")
    # hold-out in speed: train on the slow tests, predict the fast ones
    hf = cfg["holdout_speed"]
    results["holdout_speed"] = {}
    for model in cfg["models"]:
        say(f"speed hold-out fit of {model}")
        res = fit([read_lab_csv(folder / n) for n in hf["train"]], model, options=opts,
                  progress=say)
        rows, _ = predict(res.parameters, [folder / n for n in hf["test"]])
        results["holdout_speed"][model] = {"status": res.status, "tests": rows}
    # small amplitudes: the ramp-up and ramp-down of every test
    results["small_amplitude_rmse_N"] = {
        m: small_amplitude_rmse(fitted[m].parameters, paths, cfg["small_amplitude_fraction"])
        for m in cfg["models"]}
    write_study_results(results, out, lambda r: brfd_report(r, out))


def brfd_report(r: dict, out: Path) -> str:
    """``report.md`` of the BRFD study from its results."""
    f3, fl = r["fits"]["mfd3"], r["fits"]["lugre"]
    lines = [
        "# BRFD (real data): 3-stage model against pure LuGre",
        "",
        "Generated by `python identification/run_study.py brfd` from `config.json`. Data: the "
        "13 harmonic tests of `data/friction_tests/brfd_dataset2/` (banded rotary friction "
        "device, 36 lb band tension, 1024 Hz; CC BY-SA 4.0, Coble et al.). Both models are "
        "fitted jointly to all 13 tests with the same options; the files carry no actuation, so "
        "the friction levels are fitted as constants. The 3-stage fit is shipped as the "
        "parameter set `brfd-36lb` (this folder and `src/mfdopt/models/paramsets/`).",
        "",
        f"- mfd3: **{f3['status']}** ({f3['message']}), {timing(f3)}",
        f"- lugre: **{fl['status']}** ({fl['message']}), {timing(fl)}",
        "",
        "## Per-test errors of the joint fits",
        "",
        "| test | mfd3 RMSE [N] | LuGre RMSE [N] | mfd3 NRMSE | LuGre NRMSE | mfd3 RMS near "
        "reversal / sliding [N] | LuGre RMS near reversal / sliding [N] |",
        "|---|---|---|---|---|---|---|",
    ]
    for a, b, da, db in zip(f3["tests"], fl["tests"], f3["diagnostics"], fl["diagnostics"],
                            strict=True):
        lines.append(f"| {a['file']} | {a['rmse_N']:.0f} | {b['rmse_N']:.0f} | "
                     f"{a['nrmse']:.4f} | {b['nrmse']:.4f} | {da['rms_near_reversal_N']:.0f} / "
                     f"{da['rms_sliding_N']:.0f} | {db['rms_near_reversal_N']:.0f} / "
                     f"{db['rms_sliding_N']:.0f} |")
    r3 = np.array([t["rmse_N"] for t in f3["tests"]])
    rl = np.array([t["rmse_N"] for t in fl["tests"]])
    better = int(np.sum(r3 < rl))
    lines += ["", f"The 3-stage model is better on {better} of {r3.size} tests; median RMSE "
              f"{np.median(r3):.0f} N against {np.median(rl):.0f} N for LuGre "
              f"({100 * (1 - np.median(r3) / np.median(rl)):.0f}% lower).", "",
              "## Parameters", "",
              "Every parameter of each model; flags: *fixed* (held, here the actuation gains "
              "at 0 since the files carry no actuation), *not identifiable* (relative "
              "standard error above 50% or in the null space of the Jacobian), *at bound*. "
              "The standard error of a flagged parameter says little.", "",
              "| parameter | mfd3 | std. error | flags | LuGre | std. error | flags |",
              "|---|---|---|---|---|---|---|"]
    rows3 = complete_rows(f3["estimates"], out / "fitted_mfd3.json")
    el = {e["name"]: e for e in complete_rows(fl["estimates"], out / "fitted_lugre.json")}

    def se(e):
        return fmt(e["stderr"], 2) if e.get("free", True) else "-"

    for e in rows3:
        o = el.get(e["name"])
        other = f"{fmt(o['value'])} | {se(o)} | {flags(o)}" if o else "- | - | not in model"
        lines.append(f"| {e['name']} [{e['unit']}] | {fmt(e['value'])} | {se(e)} | "
                     f"{flags(e)} | {other} |")
    lines += [""]
    for m in ("mfd3", "lugre"):
        warns = r["fits"][m]["warnings"]
        if warns:
            lines += [f"Warnings of the {m} fit:", ""] + [f"- {w}" for w in warns] + [""]
    lines += ["## Generalisation", "",
              "The real data hold harmonic tests only (no earthquake-like records), so the "
              "models are judged on motions they were not fitted on in three ways: other "
              "amplitudes, other speeds, and a file from another session; and on the small "
              "amplitude parts of every test.", "",
              "### Hold-out in amplitude and session", "",
              "Both models trained on the 19 mm and 58 mm tests only, then asked to predict the "
              "39 mm tests and the separate 1 in / 1 Hz characterisation test (another file of "
              "the data set's repository, amplitude ramp), none of which they saw. Before "
              "scoring, a time lag of the displacement channel behind the force is estimated "
              "per file and model and removed (`mfdopt predict --align-lag`; parameters "
              "unchanged); the unaligned errors are given too.", "",
              "| test | lag mfd3 / LuGre [ms] | mfd3 RMSE [N] | LuGre RMSE [N] | unaligned mfd3 / "
              "LuGre [N] |", "|---|---|---|---|---|"]
    worse = []
    for a, b in zip(r["holdout"]["mfd3"]["tests"], r["holdout"]["lugre"]["tests"], strict=True):
        lines.append(f"| {a['file']} | {1e3 * a['lag_s']:.1f} / {1e3 * b['lag_s']:.1f} | "
                     f"{a['rmse_N']:.0f} | {b['rmse_N']:.0f} | {a['rmse_unaligned_N']:.0f} / "
                     f"{b['rmse_unaligned_N']:.0f} |")
        if a["rmse_N"] > b["rmse_N"]:
            worse.append(f"{a['file']} ({a['rmse_N']:.0f} N against {b['rmse_N']:.0f} N)")
    h3, hl = r["holdout"]["mfd3"]["tests"], r["holdout"]["lugre"]["tests"]
    char = [(a, b) for a, b in zip(h3, hl, strict=True) if "char" in a["file"]]
    ds2 = [abs(1e3 * a["lag_s"]) for a in h3 if "char" not in a["file"]]
    ds2l = [abs(1e3 * b["lag_s"]) for b in hl if "char" not in b["file"]]
    gain = max(100 * (1 - a["rmse_N"] / a["rmse_unaligned_N"]) for a in h3
               if "char" not in a["file"])
    if char:
        a, b = char[0]
        lines += ["", f"For the 3-stage model the tests of data set 2 need no alignment (lags "
                  f"of at most {max(ds2):.0f} ms, lowering the RMSE by {gain:.1f}% at most). "
                  "LuGre's best "
                  f"lags there reach {max(ds2l):.0f} ms: a model that cannot follow the loop "
                  "shape uses a time shift to hide part of its error, so its lags are not a "
                  "measurement of the rig. The characterisation file is different: with the "
                  f"3-stage model its displacement channel runs {1e3 * a['lag_s']:.0f} ms "
                  f"behind its force ({1e3 * b['lag_s']:.0f} ms with LuGre), which at its "
                  "speeds moves the loops by millimetres and, unaligned, makes the backlash "
                  "zone look narrower and shifted. With the lag removed the 3-stage model "
                  f"predicts it with {a['rmse_N']:.0f} N against {a['rmse_unaligned_N']:.0f} N "
                  f"unaligned (LuGre {b['rmse_N']:.0f} N against {b['rmse_unaligned_N']:.0f} N)."]
    if worse:
        lines += ["", "The 3-stage model predicts worse than LuGre on " + ", ".join(worse) + "."]
    hs3, hsl = r["holdout_speed"]["mfd3"]["tests"], r["holdout_speed"]["lugre"]["tests"]
    lines += ["", "### Hold-out in speed", "",
              "Both models trained on the six slow tests (70 s and 28 s records) and asked "
              "to predict the seven fast ones (14, 7 and 3.5 s records: 2x to 20x the "
              "training speeds).", "",
              "| test | mfd3 RMSE [N] | LuGre RMSE [N] |", "|---|---|---|"]
    for a, b in zip(hs3, hsl, strict=True):
        lines.append(f"| {a['file']} | {a['rmse_N']:.0f} | {b['rmse_N']:.0f} |")
    nb = sum(a["rmse_N"] < b["rmse_N"] for a, b in zip(hs3, hsl, strict=True))
    lost = [f"{a['file']} ({a['rmse_N']:.0f} N against {b['rmse_N']:.0f} N)"
            for a, b in zip(hs3, hsl, strict=True) if a["rmse_N"] >= b["rmse_N"]]
    lines += ["", f"The 3-stage model predicts {nb} of {len(hs3)} faster tests better than "
              "LuGre" + (f"; it loses on {', '.join(lost)}." if lost else ".")]
    frac = 100 * r["config"]["small_amplitude_fraction"]
    lines += ["", "### Small amplitudes", "",
              "Small amplitudes and partial reversals: RMSE over the parts of every test "
              f"where the stroke envelope is below {frac:.0f}% "
              "of its peak (the amplitude ramps at the start and end):", "",
              "| test | mfd3 [N] | LuGre [N] |", "|---|---|---|"]
    sa3, sal = r["small_amplitude_rmse_N"]["mfd3"], r["small_amplitude_rmse_N"]["lugre"]
    for k in sa3:
        lines.append(f"| {k} | {sa3[k]:.0f} | {sal.get(k, float('nan')):.0f} |")
    fast = ("03", "04", "12")
    both = [k for k in fast if all(
        d["rms_sliding_N"] > d["rms_near_reversal_N"]
        for f in (f3, fl) for x, d in zip(f["tests"], f["diagnostics"], strict=True)
        if x["file"] == f"harmonic_test{k}.csv")]
    where = ("there the sliding error dominates for both models" if list(both) == list(fast)
             else (f"in {' and '.join(both)} the sliding error dominates for both models" if both
                   else "the sliding error does not dominate for both models in any of them"))
    lines += ["", "## Where each model errs", "",
              "- Pure LuGre has one pre-sliding stiffness: after every reversal it must release "
              "the friction force and rebuild it in the other direction along a single smooth "
              "curve, so it cannot show the flat backlash zone followed by a steep rise. Its "
              "error is large both near reversals and, because the fit compromises the bristle "
              "stiffness and Stribeck curve to soften that, in sliding.",
              "- The 3-stage model follows release, gap and anchor-pin rise. Its remaining error "
              "near reversals comes from the shape of the transitions (one gap width and one "
              "anchor stiffness for all amplitudes and speeds) and, in the fastest tests "
              f"({', '.join(fast)}), from the test rig's oscillations (visible as 10-20 Hz "
              "ripple of several kN on the sliding plateaus), which no friction model "
              f"reproduces; {where}.",
              "- Test 05 changes friction level in the middle of the test (plateaus at 14, 12 "
              "and 8 kN), which constant levels cannot follow.",
              "", "Figures: `fit_mfd3_*.png`, `fit_lugre_*.png`, `holdout_*.png`.", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", choices=["synthetic", "brfd"])
    ap.add_argument("--report-only", action="store_true",
                    help="rewrite report.md from the stored results.json")
    ap.add_argument("--recovery", action="store_true",
                    help="synthetic: run the recovery study from sharp reference data")
    args = ap.parse_args()
    folder = HERE / args.study
    cfg = json.loads((folder / "config.json").read_text())
    if args.recovery:
        run_recovery(cfg, folder)
        rewrite_study_report(folder, lambda r: synthetic_report(r, folder), quiet=True)
    elif args.report_only:
        report = {"synthetic": synthetic_report, "brfd": brfd_report}[args.study]
        rewrite_study_report(folder, lambda r: report(r, folder), quiet=True)
    else:
        {"synthetic": run_synthetic, "brfd": run_brfd}[args.study](cfg, folder)
    say(f"wrote {folder}")


if __name__ == "__main__":
    main()
