"""The main job a new user runs: ``mfdopt demo`` from an empty cache, and where its time goes.

1. ``python -m mfdopt demo --out DIR`` in a fresh process with an empty
   ``MFDOPT_CACHE`` (``process_s``), its output lines time-stamped as they
   arrive: ``steps`` holds the seconds from each ``k/8`` line to the next
   (1 lab files, 2 synthetic tests, 3 fit, 4 BRFD tests, 5 device, 6 design,
   7 control comparison, 8 reports); ``design_iterations`` the IPOPT
   iterations of its stage 3, ``design_runs`` and ``design_gradients`` from
   its last progress line.
2. Warm costs of the demo's design problem, in this process after the demo
   (its compiled code on disk): the verified design (``design.toml`` of the
   demo, the fitted 200 kN device) under the full El Centro record, devices
   at full pressure: one engine run (``run_s``) and one reverse gradient of
   the 10 story KS drift ratios, seeded as one aggregate, with respect to
   every block's capacity (``gradient_s``, the call stage 3 makes); medians
   of ``--repeat`` (default 5). ``gradient_runs``: their ratio.
   ``stage3_floor_s``: the design's iterations times ``run_s + gradient_s``
   (one constraint evaluation and one Jacobian per iteration), what the
   refinement costs at these iteration counts.

Goal (issue "Speed where users wait", part 3): the demo within 60 s on 2
cores, a gradient at most 3 runs.

Run: ``python bench/demo.py [--repeat N] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def demo_process(out: Path, cache: Path) -> dict:
    env = {**os.environ, "MFDOPT_CACHE": str(cache)}
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "mfdopt", "demo", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    lines = []
    for line in proc.stdout:
        lines.append((time.perf_counter() - t0, line.rstrip()))
    rc = proc.wait()
    total = time.perf_counter() - t0
    marks = [(t, int(m.group(1))) for t, ln in lines if (m := re.match(r"^(\d)/8 ", ln))]
    steps = {}
    for i, (t, k) in enumerate(marks):
        t_next = marks[i + 1][0] if i + 1 < len(marks) else total
        steps[str(k)] = round(t_next - t, 2)
    iters = sum(int(m.group(1)) for _, ln in lines
                if (m := re.search(r"stage 3, sharpness.*?: \w+, (\d+) iterations", ln)))
    prog = [m for _, ln in lines
            if (m := re.search(r"stage 3: \d+ s, (\d+) runs, (\d+) gradients", ln))]
    return {"returncode": rc, "process_s": total, "steps": steps, "design_iterations": iters,
            "design_runs": int(prog[-1].group(1)) if prog else None,
            "design_gradients": int(prog[-1].group(2)) if prog else None,
            "before_steps_s": round(marks[0][0], 2) if marks else None}


def warm_costs(out: Path, repeat: int) -> dict:
    import numpy as np

    from mfdopt.api import layout_for
    from mfdopt.control.passive import PassiveController
    from mfdopt.models.building_io import load_building
    from mfdopt.simulate.engine import Engine, EngineOptions
    from mfdopt.simulate.gradients import gradient
    from mfdopt.simulate.scenarios import hazard
    from mfdopt.simulate.structure import build_structure

    b = load_building("short")
    st = build_structure(b, layout_for(str(out / "design.toml"), b))
    sc = hazard("eq:elcentro1940_ns").scenario(b)
    eng = Engine(st, EngineOptions())
    ctl = PassiveController(np.asarray(st.actuation_max, float)[: st.n_nonlinear], "passive-on")
    wrt = [f"capacity[{j}]" for j in range(st.m)]
    seeds = np.ones((st.n, 1))

    def run():
        eng.run(sc.excitation, ctl, duration=sc.duration)

    def grad():
        gradient(eng, sc.excitation, ctl, measures="ks_drift_ratio", wrt=wrt, mode="reverse",
                 seeds=seeds, duration=sc.duration)

    run(), grad()  # warm: compiled code loaded, graphs built
    rs, gs = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        run()
        rs.append(time.perf_counter() - t)
        t = time.perf_counter()
        grad()
        gs.append(time.perf_counter() - t)
    r, g = statistics.median(rs), statistics.median(gs)
    return {"run_s": r, "gradient_s": g, "gradient_runs": g / r, "blocks": st.m}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        out, cache = Path(d) / "demo", Path(d) / "cache"
        res = demo_process(out, cache)
        print(f"mfdopt demo: {res['process_s']:.1f} s from an empty cache (goal 60 s); steps "
              + ", ".join(f"{k}: {v:.1f} s" for k, v in res["steps"].items()), flush=True)
        if res["returncode"] == 0:
            os.environ["MFDOPT_CACHE"] = str(cache)
            res.update(warm_costs(out, a.repeat))
            res["stage3_floor_s"] = res["design_iterations"] * (res["run_s"]
                                                                + res["gradient_s"])
            print(f"design problem: run {res['run_s']:.3f} s, gradient {res['gradient_s']:.3f} s "
                  f"({res['gradient_runs']:.2f} runs; goal 3), {res['design_iterations']} "
                  f"iterations: {res['stage3_floor_s']:.1f} s of stage 3", flush=True)
    if a.json:
        print(json.dumps(res))


if __name__ == "__main__":
    main()
