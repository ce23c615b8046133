"""3DOF study: ISDC with one MR damper at the first floor of ``dyke3``; Dyke et al.'s cases.

    nice -n 10 python design/controllers/threedof/run.py [--tiny] [--out DIR]

Settings in ``config.toml`` and ``isdc.toml``. The structure is the shipped ``dyke3``
laboratory model (Dyke, Spencer, Sain, Carlson 1996: published M, K, C) with the
``mr-dyke1996`` MR damper (modified Bouc-Wen, Spencer et al. 1997) between the ground and floor
1 (chevron, magnification 1), run in the closed-loop engine.

Part 1, ISDC with local measurements (thesis 3.6 shape): sensor-1-only (the floor-1
displacement) and sensor-3-only (the floor-3 displacement) feed the one device; the desired
force becomes a voltage through the default clipping realiser of :mod:`mfdopt.control.mdc`
(linear in |F| up to the damper's yield force at 2.25 V, 0 V when the force would push along
the stroke velocity, measured by a ``stroke_rate:1`` channel). J1 (peak drift ratio) and J2
(peak absolute acceleration) over the uncontrolled building, for harmonic ground
accelerations over a frequency sweep and under El Centro NS played 5x faster (``time_scaled``
0.2); the evolution of tau and d under El Centro (figures).

Part 2, Dyke et al. (1996)'s three cases under the same record: passive-off (0 V), passive-on
(2.25 V) and clipped-optimal (:mod:`mfdopt.control.clipped_optimal`, default weights, Kalman
filter on the three absolute floor accelerations and the device stroke; the device force is
measured). Peak story drifts, absolute accelerations and the peak device force in a table.

``results.json`` holds every number; ``report.md`` and the figures are generated from it.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def structure():
    from mfdopt.models.building_io import load_building
    from mfdopt.models.layout import uniform_layout
    from mfdopt.simulate.structure import build_structure

    b = load_building("dyke3")
    lay = uniform_layout([1], brace="chevron", params="mr-dyke1996", name="dyke3-mr-floor1")
    return b, build_structure(b, lay)


def elcentro(cfg):
    from mfdopt.hazards.ground_motion import load_shipped, time_scaled
    from mfdopt.simulate.loads import Excitation

    rec = time_scaled(load_shipped("elcentro1940_ns"), cfg["time_scale"])
    rec = rec.scaled(cfg["record_amplitude_scale"]) if cfg["record_amplitude_scale"] != 1 \
        else rec
    T = min(cfg["elcentro_duration_s"], rec.duration)
    return Excitation(rec.time - rec.time[0], ground_accel=rec.accel, name=rec.name), T, rec


def harmonic(freq_hz: float, amp: float, duration: float, dt: float):
    from mfdopt.simulate.loads import Excitation

    t = np.arange(0.0, duration + dt, dt)
    return Excitation(t, ground_accel=amp * np.sin(2 * math.pi * freq_hz * t),
                      name=f"harmonic {freq_hz:.4g} Hz")


def engine(st, cfg, sensors):
    from mfdopt.simulate.engine import Engine, EngineOptions

    return Engine(st, EngineOptions(dt=cfg["step_s"], dt_control=cfg["control_period_s"]),
                  sensors)


def isdc_controller(st, cfg, sensor_floor: int):
    from mfdopt.control.context import controller_context
    from mfdopt.control.isdc import ISDC, load_settings
    from mfdopt.simulate.devices import device_force_scale
    from mfdopt.simulate.sensors import Sensors

    sensors = Sensors((f"displacement:{sensor_floor}", "stroke_rate:1"))
    ctx = controller_context(st, sensors, cfg["control_period_s"])
    s = load_settings("isdc", HERE / "isdc.toml")
    s = replace(s, channels=(f"displacement_{sensor_floor}",),
                stroke_rate_channels=("stroke_rate_1",),
                force_capacity=device_force_scale(ctx.params[0]))
    return ISDC(s, ctx), sensors


def run_cases(st, cfg, exc, T, which):
    """``name -> SimulationResult`` for the cases in ``which`` (uncontrolled first)."""
    from mfdopt.control.clipped_optimal import ClippedOptimalController, design_clipped_optimal
    from mfdopt.control.context import controller_context
    from mfdopt.control.passive import PassiveController
    from mfdopt.simulate.sensors import Sensors
    from mfdopt.simulate.structure import build_structure

    out, updates = {}, {}
    for name in which:
        if name == "uncontrolled":
            bare = build_structure(st.building, None)
            out[name] = engine(bare, cfg, None).run(exc, None, duration=T)
        elif name in ("passive-off", "passive-on"):
            v = 0.0 if name == "passive-off" else float(st.actuation_max[0])
            out[name] = engine(st, cfg, None).run(exc, PassiveController(v, name=name),
                                                  duration=T)
        elif name == "clipped-optimal":
            sens = Sensors(("accel:all", "stroke:1", "force:1"))
            ctx = controller_context(st, sens, cfg["control_period_s"])
            ctrl = ClippedOptimalController(design_clipped_optimal(ctx))
            out[name] = engine(st, cfg, sens).run(exc, ctrl, duration=T)
        elif name.startswith("isdc-s"):
            ctrl, sens = isdc_controller(st, cfg, int(name[-1]))
            out[name] = engine(st, cfg, sens).run(exc, ctrl, duration=T)
            updates[name] = list(ctrl.updates)
            # the stability check of the initial (tau, gains), which the run starts from
            s0 = ctrl.settings
            updates[name + ":initial_abscissa"] = ctrl.check(
                max(1, round(s0.tau / cfg["control_period_s"])), np.asarray(s0.gains, float))
        else:
            raise ValueError(name)
        if not out[name].success:
            print(f"threedof: {name} on {exc.name}: {out[name].status} "
                  f"{out[name].message}", file=sys.stderr)
    return out, updates


def peaks_row(res, unc, heights):
    from mfdopt.simulate.indices import performance_indices, response_peaks

    p = response_peaks(res)
    ind = performance_indices(p, response_peaks(unc)) if unc is not None else None
    return {
        "status": res.status,
        "peak_drift_mm": (1e3 * np.asarray(p.peak_drift_ratio_per_story) * heights).tolist(),
        "peak_accel_m_s2": np.asarray(p.peak_accel_per_floor).tolist(),
        "peak_displacement_mm": (1e3 * np.asarray(p.peak_displacement_per_floor)).tolist(),
        "peak_force_N": float(np.max(p.peak_device_force)) if np.size(p.peak_device_force)
        else 0.0,
        "J1": None if ind is None else ind.J1, "J2": None if ind is None else ind.J2,
        "J3": None if ind is None else ind.J3, "J4": None if ind is None else ind.J4,
    }


def history(res) -> dict:
    h = res.controller_history or {}
    if "t" not in h:
        return {}
    return {"t": np.asarray(h["t"], float).tolist(), "tau": np.asarray(h["tau"], float).tolist(),
            "d": np.asarray(h["d"], float).tolist(),
            "force": np.asarray(h["force"], float).ravel().tolist()}


ISDC_CASES = ("isdc-s1", "isdc-s3")
DYKE_CASES = ("passive-off", "passive-on", "clipped-optimal")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(HERE / "config.toml"))
    ap.add_argument("--out", default=None, help="output folder (default: here; --tiny: temp)")
    ap.add_argument("--tiny", action="store_true", help="reduced sizes (tests)")
    ap.add_argument("--report-only", action="store_true",
                    help="regenerate report.md and the figures from results.json")
    args = ap.parse_args(argv)

    from mfdopt.models.building import modal_analysis
    from mfdopt.report.study_files import study_output_folder, write_study_results
    from mfdopt.textio import read_toml

    cfg = dict(read_toml(Path(args.config), "3DOF study config"))
    tiny = cfg.pop("tiny", {})
    if args.tiny:
        cfg.update(tiny)
    out = study_output_folder(args.out, args.tiny, HERE, "threedof_")
    if args.report_only:
        return write_report(out)
    t0 = time.perf_counter()
    b, st = structure()
    heights = np.asarray(b.heights, float)
    f1 = float(1.0 / modal_analysis(b).periods[0])
    res = {"study": "threedof", "tiny": bool(args.tiny), "config": cfg,
           "f1_Hz": f1, "isdc_settings": read_toml(HERE / "isdc.toml", "isdc settings")}
    # part 1a: harmonic sweep
    sweep = []
    for r in cfg["ratios"]:
        exc = harmonic(r * f1, cfg["harmonic_amplitude_m_s2"], cfg["harmonic_duration_s"],
                       cfg["harmonic_dt_s"])
        runs, _ = run_cases(st, cfg, exc, cfg["harmonic_duration_s"],
                         ("uncontrolled", "passive-off", "passive-on", *ISDC_CASES))
        row = {"ratio": r, "freq_Hz": r * f1}
        for k, v in runs.items():
            if k != "uncontrolled":
                pr = peaks_row(v, runs["uncontrolled"], heights)
                row[k] = {"J1": pr["J1"], "J2": pr["J2"], "status": pr["status"]}
                if k in ISDC_CASES:
                    h = history(v)
                    row[k]["tau_final_s"] = h["tau"][-1] if h else None
                    row[k]["d_final"] = h["d"][-1] if h else None
        sweep.append(row)
        print(f"threedof sweep {r:g}: " + ", ".join(
            f"{k} J1 {row[k]['J1']:.3f}" for k in row if isinstance(row[k], dict)),
            file=sys.stderr, flush=True)
    res["sweep"] = sweep
    # part 1b and 2: El Centro x0.2
    exc, T, rec = elcentro(cfg)
    runs, upd = run_cases(st, cfg, exc, T, ("uncontrolled", *DYKE_CASES, *ISDC_CASES))
    unc = runs["uncontrolled"]
    res["elcentro"] = {
        "record": rec.name, "source": rec.source.split(";", 1)[-1].strip(), "dt_s": rec.dt,
        "duration_s": T,
        "pga_m_s2": rec.pga,
        "cases": {k: peaks_row(v, None if k == "uncontrolled" else unc, heights)
                  for k, v in runs.items()},
        "histories": {k: history(runs[k]) for k in ISDC_CASES},
        "isdc_updates": {k: {"n": len(upd[k]),
                             "accepted": sum(u.accepted for u in upd[k]),
                             "by_quantity": {q: [sum(1 for u in upd[k]
                                                     if u.quantity == q),
                                                 sum(1 for u in upd[k]
                                                     if u.quantity == q and u.accepted)]
                                             for q in ("tau", "d", "gains")},
                             "initial_abscissa_1_s": float(upd[k + ":initial_abscissa"]),
                             "abscissa_min_1_s": min((u.abscissa for u in upd[k]),
                                                     default=None),
                             "abscissa_max_1_s": max((u.abscissa for u in upd[k]),
                                                     default=None)}
                         for k in ISDC_CASES},
        "commands_distinct": {k: sorted({float(c) for c in np.unique(runs[k].commands)})[:4]
                              for k in ("clipped-optimal",)},
    }
    res["wall_s"] = time.perf_counter() - t0
    write_study_results(res, out, report_markdown, figures)
    print(f"wrote {out / 'results.json'}, report.md, figures ({res['wall_s']:.0f} s)",
          file=sys.stderr)
    return 0


def _f(v, nd=3):
    return "-" if v is None else f"{v:.{nd}f}"


def stability_paragraphs(path: Path) -> list[str]:
    """Why every sensor-1 candidate is rejected, from ``stability_check.py``'s figures."""
    import json

    if not path.exists():
        return ["Why the sensor-1 candidates are rejected: run `stability_check.py` (its "
                "`stability_check.json` is missing).", ""]
    e = json.loads(path.read_text())
    hz = e["modes_Hz"]
    m1, m2, m3 = e["modal_prediction_s1"]
    cq = e["candidate_ceq_over_initial"]
    return [
        "### Why every sensor-1 candidate is rejected (`stability_check.py`)", "",
        "The rejection is right for the loop that is checked, and it follows from the design "
        "rule:", "",
        f"* The check is right. Its plant is the one built from M, K, C (relative difference "
        f"{e['plant_difference_s1']:.0e}; `u = -F` pushes floor 1 by 1/m1). For the initial "
        f"setting, its rightmost root is {e['abscissa_s1']:+.3f} 1/s at "
        f"{e['rightmost_Hz_s1']:.2f} Hz (the same at Chebyshev degree 12, 24, 40 and 80). "
        f"Independent methods agree: the sampled-data (zero-order hold) loop gives "
        f"{e['zoh_0.1ms_s1']:+.3f} 1/s at 0.1 ms and {e['zoh_1ms_s1']:+.3f} 1/s at the 1 ms "
        f"control period; a 3 s time simulation of that loop grows at "
        f"{e['time_sim_growth_s1']:+.3f} 1/s; the argument principle counts "
        f"{e['rhp_roots_s1']} roots with Re > 0 (a conjugate pair). For sensor 3 the same "
        f"methods give {e['abscissa_s3']:+.3f}, {e['zoh_0.1ms_s3']:+.3f} and "
        f"{e['time_sim_growth_s3']:+.3f} 1/s, and {e['rhp_roots_s3']} such roots.",
        f"* The cause is spillover into mode 2 ({hz[1]:.2f} Hz) through the collocated "
        f"sensor. ISDC's gain shape puts damping at omega = pi / (2 tau), i.e. it treats "
        f"tau as T/4. The delay T1/4 = 0.046 s is 0.73 T2, and a delayed displacement "
        f"feedback `g y(t - tau)` adds the decay rate `-phi_1 phi_s g sin(omega tau) / "
        f"(2 omega)` to each mode. With sensor 1, phi_1 phi_s = phi_1^2 > 0 for every mode, "
        f"and sin(omega_2 tau) < 0, so mode 2 is driven unstable. The first-order modal "
        f"prediction for sensor 1 is {m1:+.2f} / {m2:+.2f} / {m3:+.2f} 1/s for modes 1 / 2 "
        f"/ 3. With sensor 3, phi_1 phi_3 < 0 for mode 2, so the same delay damps it "
        f"(prediction {e['modal_prediction_s3'][1]:+.2f} 1/s).",
        f"* The stable settings are far from the initial one. At tau = 46 ms, sensor 1 is "
        f"stable only for c_eq < {e['crit_ceq_46ms_s1_d2']:.0f} N s/m, which is "
        f"{e['crit_ceq_46ms_s1_d2'] / e['initial_ceq']:.3f} x the initial c_eq of "
        f"{e['initial_ceq']:.0f} N s/m. At the "
        f"initial c_eq the loop is stable only for tau = "
        f"{e['stable_tau_ms_at_initial_ceq_s1_d2']} ms (d = 2) or "
        f"{e['stable_tau_ms_at_initial_ceq_s1_d4']} ms (d = 4).",
        f"* The candidates the rule makes cannot reach those settings. Rejected candidates "
        f"leave the state unchanged, so every candidate is built from the initial setting: "
        f"tau and d candidates keep its c_eq ({cq['tau'][0]:.2f} x); every gains candidate is "
        f"the largest allowed step up ({cq['gains'][0]:.2f} x), because the target RMS force "
        f"asks for more. The mutual-information delays are "
        f"{e['candidate_tau_ms'][0]}-{e['candidate_tau_ms'][1]} ms, where the critical c_eq "
        f"(d = 2) is at most {e['crit_ceq_max_over_candidate_taus_s1_d2']:.0f} N s/m. d "
        f"stays at 2: its only candidate is d = 3, and the d = 3 shape gives the d = 2 loop "
        f"(its third gain is zero), so {e['candidates_initial_loop']} of the "
        f"{e['candidates']} rejected candidates are the initial loop itself. Each "
        f"candidate's c_eq is "
        f"{e['candidate_over_critical'][0]:.2f} to {e['candidate_over_critical'][1]:.1f} x "
        f"the critical c_eq along its own gain shape.",
        f"* The run that is made is not the loop that is checked. In the run the initial "
        f"setting stays in force for the whole record, and the MR damper can only dissipate. "
        f"In the engine, free vibration from a mode-2 displacement under that setting decays "
        f"at {e['semiactive_free_decay_rate']:+.2f} 1/s (passive-off "
        f"{e['passive_off_free_decay_rate']:+.2f} 1/s); the ideal-actuator loop grows at "
        f"{e['abscissa_s1']:+.2f} 1/s. The check therefore speaks for an active actuator. "
        f"For a semi-active device it only limits how the controller may adapt.", ""]


def report_markdown(res: dict) -> str:
    cfg, ec = res["config"], res["elcentro"]
    s = res["isdc_settings"]
    L = ["# 3DOF study: ISDC with one MR damper at floor 1 of dyke3; Dyke et al.'s cases", "",
         "Generated by `design/controllers/threedof/run.py` from `results.json`; do not edit.",
         "Reduced --tiny run." if res["tiny"] else "", "",
         "## Set-up", "",
         f"* `dyke3` (Dyke et al. 1996 published M, K, C; f1 = {res['f1_Hz']:.3f} Hz) with the "
         "`mr-dyke1996` MR damper between the ground and floor 1 (chevron, f = 1), in the "
         f"closed-loop engine: step {1e3 * cfg['step_s']:g} ms, control period "
         f"{1e3 * cfg['control_period_s']:g} ms.",
         f"* Record: shipped `{ec['record']}` ({ec['source']}), dt {ec['dt_s']:g} s, "
         f"PGA {ec['pga_m_s2']:.3f} m/s^2, run {ec['duration_s']:g} s. The amplitude is "
         f"x{cfg['record_amplitude_scale']:g}.",
         f"* Harmonic sweep: ground acceleration {cfg['harmonic_amplitude_m_s2']:g} m/s^2 "
         f"amplitude at Omega/omega_1 = ratios, {cfg['harmonic_duration_s']:g} s each.",
         f"* ISDC (`isdc.toml`): initial tau {s['tau']:g} s, gains {s['gains']}, window "
         f"{s['window']} samples, update every {s['recompute_every']} periods, tau in "
         f"[{s['tau_min']:g}, {s['tau_max']:g}] s, d in [{s.get('d_min', 2)}, "
         f"{s.get('d_max', 5)}], target RMS force {s['target_force']:g} N; stability check on "
         "the structure of the controller context. Sensor-1-only: floor-1 displacement; "
         "sensor-3-only: floor-3 displacement (plus the device's stroke rate for the clipping "
         "of the realiser in both).", "",
         "## ISDC: J1 and J2 over the frequency sweep", "",
         "| Omega/omega_1 | f [Hz] | passive-off J1 | passive-on J1 | ISDC s1 J1 | ISDC s3 J1 | "
         "passive-off J2 | passive-on J2 | ISDC s1 J2 | ISDC s3 J2 |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["sweep"]:
        L.append(f"| {r['ratio']:g} | {r['freq_Hz']:.2f} | " + " | ".join(
            _f(r[k]["J1"]) for k in ("passive-off", "passive-on", *ISDC_CASES)) + " | "
            + " | ".join(_f(r[k]["J2"]) for k in ("passive-off", "passive-on", *ISDC_CASES))
            + " |")
    L += ["", "Final tau and d of ISDC at the end of each harmonic run:", "",
          "| Omega/omega_1 | T/4 [s] | s1 tau [s] | s1 d | s3 tau [s] | s3 d |",
          "|---|---|---|---|---|---|"]
    for r in res["sweep"]:
        L.append(f"| {r['ratio']:g} | {0.25 / r['freq_Hz']:.4f} | "
                 f"{_f(r['isdc-s1']['tau_final_s'], 4)} | {r['isdc-s1']['d_final']:.0f} | "
                 f"{_f(r['isdc-s3']['tau_final_s'], 4)} | {r['isdc-s3']['d_final']:.0f} |")
    c = ec["cases"]
    L += ["", "## El Centro NS played 5x faster: J1 and J2", "",
          "| case | J1 | J2 | J3 | J4 | peak force [N] |", "|---|---|---|---|---|---|"]
    for k in (*DYKE_CASES, *ISDC_CASES):
        L.append(f"| {k} | {_f(c[k]['J1'])} | {_f(c[k]['J2'])} | {_f(c[k]['J3'])} | "
                 f"{c[k]['J4']:.4g} | {c[k]['peak_force_N']:.1f} |")
    L += ["", "ISDC updates under El Centro (candidates / accepted by the stability check):", ""]
    for k, u in ec["isdc_updates"].items():
        q = u["by_quantity"]
        L.append(f"* {k}: {u['n']} candidates, {u['accepted']} accepted (tau {q['tau'][0]}/"
                 f"{q['tau'][1]}, d {q['d'][0]}/{q['d'][1]}, gains {q['gains'][0]}/"
                 f"{q['gains'][1]}); spectral abscissa of the checked loop: initial setting "
                 f"{u['initial_abscissa_1_s']:.3g} 1/s, candidates "
                 f"{_f(u['abscissa_min_1_s'], 3)} to {_f(u['abscissa_max_1_s'], 3)} 1/s.")
    L += ["", "The check is made on the linear structure driven by the desired force itself "
          "(an ideal actuator, the controller context's plant); a positive abscissa means that "
          "loop is unstable, and the candidate is rejected. The initial setting is not checked "
          "by the controller (it is the user's).", ""]
    L += stability_paragraphs(HERE / "stability_check.json")
    L += ["Harmonic runs start from rest and last "
          f"{cfg['harmonic_duration_s']:g} s; with the model's 0.3-0.6% modal damping the "
          "uncontrolled response near resonance is still growing at the end, so J1 and J2 "
          "there compare peaks of a build-up, not of steady states."]
    L += ["", "## Dyke et al. (1996) cases: peak responses under El Centro NS x0.2", "",
          "| case | drift 1 [mm] | drift 2 [mm] | drift 3 [mm] | accel 1 [m/s^2] | "
          "accel 2 [m/s^2] | accel 3 [m/s^2] | device force [N] |",
          "|---|---|---|---|---|---|---|---|"]
    for k in ("uncontrolled", *DYKE_CASES):
        v = c[k]
        L.append(f"| {k} | " + " | ".join(f"{d:.3f}" for d in v["peak_drift_mm"]) + " | "
                 + " | ".join(f"{a:.3f}" for a in v["peak_accel_m_s2"])
                 + f" | {v['peak_force_N']:.1f} |")
    L += ["", "Clipped-optimal commands take the values "
          f"{ec['commands_distinct']['clipped-optimal']} V (bang-bang).", "",
          "The published table of Dyke et al. (1996) is not reproduced here: its numbers are "
          "not in the project's reference notes, so no comparison is made. The record version "
          "matters for such a comparison (the project's reference notes measure 10-20% "
          "differences between digitisations on a time-compressed model with a damper): this "
          "study uses the shipped 0.02 s digitisation.", "",
          "## Figures", "", "* `sweep_j1_j2.png`: J1 and J2 against Omega/omega_1.",
          "* `isdc_tau_d.png`: tau and d of ISDC (sensor 1 and sensor 3) under El Centro x0.2.",
          "* `dyke_cases.png`: peak drifts and accelerations of the three Dyke cases.", "",
          f"Run time {res['wall_s']:.0f} s.", ""]
    return "\n".join(L)


def figures(res: dict, out: Path) -> list[str]:
    from mfdopt.report.study_files import save_study_figure, study_pyplot

    plt = study_pyplot()

    def save(fig, name):
        return save_study_figure(fig, out / name, tight_layout=True)

    names = []
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    r = [x["ratio"] for x in res["sweep"]]
    for k in ("passive-off", "passive-on", *ISDC_CASES):
        a1.plot(r, [x[k]["J1"] for x in res["sweep"]], "o-", label=k, ms=4)
        a2.plot(r, [x[k]["J2"] for x in res["sweep"]], "o-", label=k, ms=4)
    for a, yl in ((a1, "J1"), (a2, "J2")):
        a.set_xlabel("Omega / omega_1")
        a.set_ylabel(yl)
        a.grid(alpha=0.3)
    a1.legend(fontsize=8)
    names.append(save(fig, "sweep_j1_j2.png"))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for k, h in res["elcentro"]["histories"].items():
        if h:
            a1.plot(h["t"], h["tau"], label=k)
            a2.step(h["t"], h["d"], where="post", label=k)
    a1.axhline(0.25 / res["f1_Hz"], color="k", ls="--", lw=0.8, label="T1/4")
    a1.set_ylabel("tau [s]")
    a2.set_ylabel("d")
    a2.set_xlabel("t [s]")
    a1.legend(fontsize=8)
    names.append(save(fig, "isdc_tau_d.png"))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    c = res["elcentro"]["cases"]
    for k in ("uncontrolled", *DYKE_CASES):
        a1.plot(c[k]["peak_drift_mm"], [1, 2, 3], "o-", label=k)
        a2.plot(c[k]["peak_accel_m_s2"], [1, 2, 3], "o-", label=k)
    a1.set_xlabel("peak story drift [mm]")
    a2.set_xlabel("peak absolute acceleration [m/s^2]")
    for a in (a1, a2):
        a.set_ylabel("story / floor")
        a.set_yticks([1, 2, 3])
        a.grid(alpha=0.3)
    a1.legend(fontsize=8)
    names.append(save(fig, "dyke_cases.png"))
    return names


def write_report(out: Path) -> int:
    """report.md and the figures from an existing results.json in ``out``."""
    from mfdopt.report.study_files import rewrite_study_report

    rewrite_study_report(out, report_markdown, figures)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
