"""Benchmark: the clairvoyant bound against passive levels and the shipped controllers.

Cases (``--case``, repeatable; default all):

* ``kobe``: the shipped ``short`` building with its layout (7 mfd-200kN
  devices), Kobe 1995 JMA NS scaled to the site's ASCE 7 design spectrum,
  the first 40 s;
* ``wind``: the same building, 60 s of the building's wind preset (seed 0);
* ``blast``: the same building, the shipped blast;
* ``dyke3``: the ``dyke3`` building with the ``mr-dyke1996`` MR damper between
  the ground and floor 1 (chevron brace; the building ships no layout), El
  Centro 1940 NS played 5 times faster (``time_scale`` 0.2, as Dyke et al.
  1996), 10 s.

For each case: :func:`mfdopt.control.bound.clairvoyant_bound` on ``--objective``
(default ``J1+0.5*J2``; repeatable) with ``--max-iter`` IPOPT iterations
(default 200) and ``--max-wall-s`` of IPOPT's wall clock per bound, then
every control of ``CONTROLS`` through
:func:`mfdopt.simulate.case.run_case` (the path of ``mfdopt simulate``) on the
same building, hazard, engine step and control period, and the bound's
schedule replayed as ``schedule:`` (``replay_rel_diff``: the replay's objective
against the bound's own, which must agree). Per control: J1, J2, the objective
and ``fraction``, the part of the improvement the bound achieves over
passive-on that the control achieves, ``(obj(passive-on) - obj(control)) /
(obj(passive-on) - obj(bound))`` (1: as good as the bound; 0: as passive-on;
negative: worse than passive-on; ``viscous`` is another device, so it may
beat the bound: ``same_device`` false). ``bound_*`` keys: status, iterations,
evaluations (forward and reverse sweep of the whole run each) and wall time.
A bound that ends at its iteration budget is reported with status
``max_iterations``: its schedule achieves its objective, the true optimum is
at most that.

Run: ``PYTHONPATH=src python bench/control_bound.py [--case kobe] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings
from pathlib import Path

from mfdopt.api import layout_for
from mfdopt.control.bound import BoundOptions, clairvoyant_bound, parse_objective
from mfdopt.control.cases import control_case
from mfdopt.control.schedule import write_schedule
from mfdopt.models.building_io import load_building
from mfdopt.simulate.case import run_case
from mfdopt.simulate.scenarios import hazard
from mfdopt.simulate.structure import build_structure

CASES = {
    "kobe": ("short", "eq:kobe1995_jma_ns", {"duration": 40.0, "scale": "design"}),
    "wind": ("short", "wind", {"duration": 60.0, "seed": 0}),
    "blast": ("short", "blast", {}),
    "dyke3": ("dyke3", "eq:elcentro1940_ns", {"duration": 10.0, "time_scale": 0.2}),
}


def _layout(bname: str, b):
    if bname == "dyke3":  # no shipped layout: the MR damper at floor 1, as Dyke et al. 1996
        from mfdopt.models.layout import uniform_layout

        return uniform_layout([1], brace="chevron", params="mr-dyke1996", name="dyke3-mr")
    return layout_for(None, b)
CONTROLS = {
    "short": ("passive-off", "passive:0.25", "passive:0.5", "passive:0.75", "passive-on",
              "viscous", "smc:1", "smc:2", "smc:3", "smc:4", "smc:5", "clipped-optimal",
              "isdc"),
    "dyke3": ("passive-off", "passive:0.5", "passive-on", "clipped-optimal", "smc:1", "isdc"),
}


def run(case: str, objectives: list[str], max_iter: int, max_wall_s: float) -> dict:
    bname, hz_spec, kw = CASES[case]
    b = load_building(bname)
    st = build_structure(b, _layout(bname, b))
    sc = hazard(hz_spec, **kw).scenario(b)
    ref = run_case(st, sc, control_case("uncontrolled"), resolve=control_case).peaks
    out = {"case": f"{bname}, {hz_spec} {kw}", "n_devices": st.n_nonlinear,
           "duration_s": sc.duration, "controls": {}, "bounds": {}}
    runs: dict = {}
    for c in CONTROLS[bname]:
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = run_case(st, sc, control_case(c), resolve=control_case, reference=ref,
                             runs=runs)
            out["controls"][c] = {"J1": r.indices.J1, "J2": r.indices.J2,
                                  "status": r.status, "wall_s": time.perf_counter() - t0}
        except (ValueError, RuntimeError) as exc:
            out["controls"][c] = {"status": "error", "message": str(exc).splitlines()[0]}
    for objective in objectives:
        w1, w2 = parse_objective(objective)
        res = clairvoyant_bound(st, sc, objective, reference=ref,
                                options=BoundOptions(max_iter=max_iter, max_wall_s=max_wall_s),
                                progress=lambda s, o=objective: print(f"  {case} {o}: {s}",
                                                                      flush=True))
        with tempfile.TemporaryDirectory() as d:
            p = write_schedule(Path(d) / "b.csv", res.time, res.commands)
            rp = run_case(st, sc, control_case(f"schedule:{p}"), resolve=control_case,
                          reference=ref)
        replay = w1 * rp.indices.J1 + w2 * rp.indices.J2
        on = out["controls"]["passive-on"]
        obj_on = w1 * on["J1"] + w2 * on["J2"]
        gain = obj_on - res.objective
        table = {}
        for c, v in out["controls"].items():
            if v.get("status") != "ok":
                continue
            obj = w1 * v["J1"] + w2 * v["J2"]
            # viscous replaces the devices by dashpots: another device, not a command history
            table[c] = {"objective": obj, "fraction": (obj_on - obj) / gain if gain > 0
                        else None, "same_device": c != "viscous",
                        "beats_bound": obj < res.objective}
        out["bounds"][objective] = {
            "bound_status": res.status, "bound_message": res.message,
            "bound_objective": res.objective, "bound_J1": res.J1, "bound_J2": res.J2,
            "bound_iterations": res.iterations, "bound_evaluations": res.evaluations,
            "bound_wall_s": res.wall_s, "bound_start_level": res.start_level,
            "levels": res.levels, "replay_objective": replay,
            "replay_rel_diff": abs(replay - res.objective) / res.objective,
            "passive_on_objective": obj_on,
            "bound_improvement_over_passive_on": gain / obj_on, "controls": table}
        print(f"{case} {objective}: bound {res.status} {res.objective:.4f} (J1 {res.J1:.4f} "
              f"J2 {res.J2:.4f}), passive-on {obj_on:.4f}, {res.iterations} iterations, "
              f"{res.evaluations} evaluations, {res.wall_s:.0f} s; replay diff "
              f"{abs(replay - res.objective) / res.objective:.1e}", flush=True)
        for c, v in sorted(table.items(), key=lambda kv: kv[1]["objective"]):
            f = v["fraction"]
            print(f"    {c:16s} {v['objective']:.4f}  fraction "
                  + ("-" if f is None else f"{f:+.2f}"), flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", action="append", choices=sorted(CASES))
    ap.add_argument("--objective", action="append")
    ap.add_argument("--max-iter", type=int, default=200)
    ap.add_argument("--max-wall-s", type=float, default=3600.0,
                    help="IPOPT's wall-clock budget per bound [s]")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    cases = a.case or list(CASES)
    objectives = a.objective or ["J1+0.5*J2"]
    t0 = time.perf_counter()
    res = {}
    for c in cases:
        try:
            res[c] = run(c, objectives, a.max_iter, a.max_wall_s)
        except (ValueError, RuntimeError) as exc:  # the other cases' results are kept
            res[c] = {"error": str(exc).splitlines()[0]}
            print(f"{c}: error: {res[c]['error']}", flush=True)
    if a.json:
        print(json.dumps({"cases": res, "max_iter": a.max_iter, "max_wall_s": a.max_wall_s,
                          "wall_s": time.perf_counter() - t0}))


if __name__ == "__main__":
    main()
