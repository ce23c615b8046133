"""Benchmark of the closed-loop engine (issue 4, item 8).

Case: the shipped ``tall`` building (39 stories, 25 device blocks of 2 x
MFD 200 kN in toggle braces), 600 s of Boston wind (seed 0), passive-on.

Timed, in this one process:

* **engine**: :class:`mfdopt.simulate.engine.Engine` at its default step
  (median of ``--repeat`` runs after one warm-up run that builds and compiles
  the configuration); wall time of ``Engine.run`` (load preparation, the
  compiled loop and the output post-processing all included);
* **solve_ivp**: scipy ``LSODA`` and ``Radau`` on the same model
  (:func:`mfdopt.simulate.engine.reference_response`: the same CasADi
  right-hand side with a CasADi Jacobian, reversals as terminal events),
  rtol 1e-6, atol 1e-9, max_step 0.1 s (the wind's sample interval). A 600 s
  run would take tens of minutes, so each method is timed on the first
  ``--window`` seconds and the time is **scaled linearly** to 600 s;
* **floor**: the bare linear discrete update of the building,
  ``x[k+1] = Phi x[k] + Gamma u[k]`` (zero-order hold, ``u`` the 39 floor
  forces), over the same steps: a CasADi ``mapaccum`` of that update,
  compiled to C exactly like the engine's step (same compiler and flags; the
  CasADi VM when no compiler is found), called in the engine's blocks of 100
  control periods through the same buffers, every state stored.

Keys: ``speedup_vs_solve_ivp`` = faster of LSODA/Radau (scaled to 600 s) over
the engine (goal >= 50); ``ratio_to_floor`` = engine over floor (goal <= 5).
Then scaling tables: wall time against stories (generated shear buildings of
5, 10, 20, 39, 80 stories with 2 devices in every story, 60 s of wind) and
against duration (the tall building, 60 s to 600 s).

Usage: ``python bench/simulation.py [--json] [--repeat N] [--window S] [--quick]``.
``--json`` prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time

import casadi as ca
import numpy as np

from mfdopt.control.passive import PassiveController
from mfdopt.hazards import boston_tall, tributary_areas, wind_floor_forces
from mfdopt.models.building import RayleighDamping, scale_to_period, shear_building
from mfdopt.models.building_io import load_building
from mfdopt.models.layout import uniform_layout
from mfdopt.simulate import engine as engine_mod
from mfdopt.simulate.engine import Engine, EngineOptions, Excitation, reference_response
from mfdopt.simulate.structure import build_structure

FULL = 600.0
TOGGLE = (math.radians(31.9), math.radians(43.2))


def wind_excitation(building, duration: float, width: float = 40.0) -> Excitation:
    """Boston wind on a building, seed 0 [N]."""
    z = building.floor_elevations
    load = wind_floor_forces(z, tributary_areas(z, width), boston_tall(duration=duration), seed=0)
    return Excitation(load.time, floor_forces=load.force, name="boston wind")


def time_engine(structure, exc, duration, repeat):
    """Median wall time [s] of the engine after a warm-up, and the last result."""
    eng = Engine(structure, EngineOptions(jit=True))
    ctrl = PassiveController(structure.actuation_max, "passive-on")
    t0 = time.perf_counter()
    res = eng.run(exc, ctrl, duration=duration)
    warm = time.perf_counter() - t0
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = eng.run(exc, ctrl, duration=duration)
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), walls, warm, res


def floor_function(structure, h: float, block: int):
    """Compiled ``x[k+1] = Phi x[k] + Gamma u[k]`` over ``block`` steps, and its compiler."""
    Phi, G0, G1 = engine_mod.discretize(structure.A, structure.B, h)
    gamma = G0 + G1  # zero-order hold: u constant over the step
    n2, n = gamma.shape
    x = ca.SX.sym("x", n2)
    u = ca.SX.sym("u", n)
    f = ca.Function("mfdopt_floor", [x, u], [ca.mtimes(ca.DM(Phi), x) + ca.mtimes(ca.DM(gamma), u)])
    fc = engine_mod.compile_function(f)
    how = "compiled C" if fc is not f else "CasADi VM (no C compiler)"
    acc = fc.mapaccum("mfdopt_floor_acc", block)
    X = ca.MX.sym("X", n2)
    U = ca.MX.sym("U", n, block)
    Xs = acc(X, U)
    return ca.Function("mfdopt_floor_block", [X, U], [Xs[:, -1], Xs]), how


def time_floor(structure, exc, h, steps, block, repeat):
    """Median wall time [s] of the bare linear update over the same steps.

    Called like the engine: blocks of ``block`` steps (the engine's chunk of
    100 control periods) through a CasADi FunctionBuffer, every state stored.
    """
    f, how = floor_function(structure, h, block)
    t = np.arange(steps) * h
    ff, ag = exc.sample(t, structure.n)
    u = np.asfortranarray(structure.floor_load(ff, ag, steps).T)
    n2 = 2 * structure.n
    out = np.empty((n2, steps), order="F")
    flat = engine_mod._flat

    def run():
        x = np.zeros(n2)
        k = 0
        while k + block <= steps:
            x1 = np.empty(n2)
            engine_mod._call(f, [x, flat(u[:, k : k + block])], [x1, flat(out[:, k : k + block])])
            x = x1
            k += block
        return out

    run()  # warm-up
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), walls, how


def time_solve_ivp(structure, exc, window, method):
    """Wall time [s] of solve_ivp over ``[0, window]`` and its peaks."""

    def load(t):
        ff, ag = exc.sample(np.array([t]), structure.n)
        return structure.floor_load(ff, ag, 1)[0]

    times = np.arange(0.0, window + 1e-9, 0.01)
    t0 = time.perf_counter()
    ref = reference_response(structure, load, times, structure.actuation_max, method=method,
                             rtol=1e-6, atol=1e-9, max_step=0.1)
    wall = time.perf_counter() - t0
    return wall, ref


def generated_building(n: int):
    """n-story shear building, 1400 t floors, 4 m stories, 2:1 stiffness, T1 = 0.1 n s."""
    masses = np.full(n, 1.4e6)
    profile = np.linspace(2.0, 1.0, n)
    k = scale_to_period(masses, profile, 0.1 * n)
    b = shear_building(f"gen{n}", masses, k, np.full(n, 4.0), RayleighDamping(0.02, (1, 2)))
    lay = uniform_layout(range(1, n + 1), count=2, brace="toggle", angles=TOGGLE)
    return b, lay


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per case (median)")
    ap.add_argument("--window", type=float, default=5.0,
                    help="solve_ivp window [s], scaled linearly to 600 s")
    ap.add_argument("--quick", action="store_true", help="shorter window, fewer scaling cases")
    args = ap.parse_args(argv)
    if args.quick:
        args.window = min(args.window, 2.0)
        args.repeat = 1
    log = print if not args.json else (lambda *a, **k: print(*a, file=sys.stderr, **k))

    b, lay = load_building("tall")
    st = build_structure(b, lay)
    exc = wind_excitation(b, FULL)
    log(f"case: tall building ({b.n_stories} stories, {st.m} device blocks), {FULL:g} s of "
        "Boston wind, passive-on")

    eng_med, eng_walls, eng_warm, res = time_engine(st, exc, FULL, args.repeat)
    steps = res.time.size - 1
    h = res.dt
    log(f"engine: {steps} steps of {h * 1e3:.3g} ms, median {eng_med:.2f} s "
        f"({', '.join(f'{w:.2f}' for w in eng_walls)}); first run incl. build/compile "
        f"{eng_warm:.2f} s; step in compiled C: {res.compiled_c}")

    block = 100 * int(round(res.dt_control / h))
    fl_med, fl_walls, fl_how = time_floor(st, exc, h, steps, block, args.repeat)
    log(f"floor: x[k+1] = Phi x[k] + Gamma u[k], CasADi mapaccum, {fl_how}: median "
        f"{fl_med:.3f} s")

    ivp = {}
    for method in ("LSODA", "Radau"):
        wall, ref = time_solve_ivp(st, exc, args.window, method)
        k = int(round(args.window / h))
        pd_e = float(np.abs(res.drift[: k + 1]).max())
        pd_r = float(np.abs(ref["x"] @ st.drift_matrix.T).max())
        ivp[method] = {
            "window_s": args.window,
            "wall_window_s": wall,
            "wall_600s_estimate_s": wall * FULL / args.window,
            "reversal_events": int(ref["n_events"]),
            "rhs_evaluations": int(ref["nfev"]),
            "window_peak_drift_rel_diff": pd_e / pd_r - 1.0,
        }
        log(f"solve_ivp {method}: {wall:.2f} s for the first {args.window:g} s "
            f"({ref['n_events']} reversal events) -> {wall * FULL / args.window:.0f} s for "
            f"{FULL:g} s (scaled linearly); peak drift in the window differs from the engine "
            f"by {100 * (pd_e / pd_r - 1):+.3f}%")
    best = min(ivp, key=lambda m: ivp[m]["wall_600s_estimate_s"])
    speedup = ivp[best]["wall_600s_estimate_s"] / eng_med
    ratio = eng_med / fl_med

    log("")
    log(f"{'method':<34} {'wall [s]':>10}  note")
    log(f"{'engine (P-E-C, exact building)':<34} {eng_med:>10.2f}  median of {args.repeat}")
    for m in ("LSODA", "Radau"):
        log(f"{'solve_ivp ' + m:<34} {ivp[m]['wall_600s_estimate_s']:>10.1f}  scaled from "
            f"{args.window:g} s ({ivp[m]['wall_window_s']:.1f} s)")
    log(f"{'floor (bare linear update)':<34} {fl_med:>10.3f}  {fl_how}")
    log(f"speedup_vs_solve_ivp = {speedup:.1f} (vs {best}; goal >= 50)")
    log(f"ratio_to_floor = {ratio:.2f} (goal <= 5)")

    # scaling against stories
    stories = [5, 10, 39] if args.quick else [5, 10, 20, 39, 80]
    scal_n = []
    log("")
    log(f"{'stories':>7} {'devices':>7} {'dt [ms]':>8} {'steps':>7} {'engine [s]':>10} "
        f"{'floor [s]':>9} {'us/step':>8}")
    for n in stories:
        if n == 39:
            bn, layn = b, lay
        else:
            bn, layn = generated_building(n)
        stn = build_structure(bn, layn)
        excn = wind_excitation(bn, 60.0)
        med, _, _, rn = time_engine(stn, excn, 60.0, 1)
        kn = rn.time.size - 1
        fmed, _, _ = time_floor(stn, excn, rn.dt, kn, 100 * int(round(rn.dt_control / rn.dt)),
                                1)
        row = {"stories": n, "devices": stn.m, "dt_s": rn.dt, "steps": kn, "wall_s": med,
               "floor_s": fmed, "building": bn.name}
        scal_n.append(row)
        log(f"{n:>7} {stn.m:>7} {rn.dt * 1e3:>8.3g} {kn:>7} {med:>10.2f} {fmed:>9.3f} "
            f"{1e6 * med / kn:>8.1f}")
    log("(60 s of wind each; 39 = the shipped tall building with its 25 blocks, the others "
        "generated with 2 devices in every story)")

    # scaling against duration
    durations = [60.0, 300.0] if args.quick else [60.0, 150.0, 300.0]
    scal_t = []
    log("")
    log(f"{'duration [s]':>12} {'steps':>7} {'engine [s]':>10}")
    for T in durations:
        med, _, _, rt = time_engine(st, exc, T, 1)
        scal_t.append({"duration_s": T, "steps": rt.time.size - 1, "wall_s": med})
        log(f"{T:>12.0f} {rt.time.size - 1:>7} {med:>10.2f}")
    scal_t.append({"duration_s": FULL, "steps": steps, "wall_s": eng_med})
    log(f"{FULL:>12.0f} {steps:>7} {eng_med:>10.2f}")

    out = {
        "case": "tall building, 600 s Boston wind (seed 0), passive-on, shipped layout",
        "steps": steps,
        "dt_s": h,
        "engine_wall_s": eng_med,
        "engine_walls_s": eng_walls,
        "engine_first_run_s": eng_warm,
        "floor_wall_s": fl_med,
        "floor_method": f"CasADi mapaccum of x[k+1] = Phi x[k] + Gamma u[k], {fl_how}",
        "solve_ivp": ivp,
        "solve_ivp_note": (
            f"rtol 1e-6, atol 1e-9; timed on the first {args.window:g} s and scaled linearly "
            "to 600 s"
        ),
        "speedup_vs_solve_ivp": speedup,
        "speedup_reference_method": best,
        "ratio_to_floor": ratio,
        "scaling_stories": scal_n,
        "scaling_duration": scal_t,
    }
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
