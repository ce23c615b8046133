"""Campaign throughput (runs per second) with 1 and 2 workers on the same grid.

Grid: the shipped ``short`` building, the first ``--duration`` seconds (default 10 s) of
El Centro 1940 NS and Kobe 1995 JMA NS scaled to the design spectrum, the passive-off and
passive-on cases, seeds 0-3 (the seeds do not change an earthquake run, they make distinct
runs), so 16 grid runs plus the 8 uncontrolled runs they need (for J1-J4) = 24 runs. Each
repetition runs the whole campaign into a fresh store, so process start-up, imports and
CasADi graph building are counted as a user would see them.

``scaling_2_workers`` is the median runs/s with 2 workers over the median with 1 (goal
>= 1.8 on a machine with 2 free cores). Backends: ``local`` (the default process pool,
``--processes N``) or ``dask`` (a ``LocalCluster`` of N single-threaded workers, whose
start-up is counted). The last line of stdout is one JSON object.

    nice -n 10 python bench/campaign.py --repeats 3 --json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from mfdopt import jsonout
from mfdopt.campaign import load_spec, run_campaign

SPEC = """
[campaign]
name = "bench"
duration_s = {duration}

[[grid]]
buildings = ["short"]
hazards = [{{spec = "eq:elcentro1940_ns", scale = "design"}},
           {{spec = "eq:kobe1995_jma_ns", scale = "design"}}]
controls = ["passive-off", "passive-on"]
seeds = [0, 1, 2, 3]
"""


def one(spec: Path, workers: int, backend: str) -> tuple[float, int]:
    """Wall time [s] and run count of the campaign into a fresh store."""
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        if backend == "dask":
            res = run_campaign(spec, Path(d) / "store", workers=workers, progress=False)
        else:
            res = run_campaign(spec, Path(d) / "store", processes=workers, progress=False)
        wall = time.perf_counter() - t0
    if res.failed or res.done != res.runs:
        raise SystemExit(f"bench campaign failed: {res}")
    return wall, res.runs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="run length [s]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--backend", choices=("local", "dask"), default="local")
    ap.add_argument("--json", action="store_true", help="also print the JSON line")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        spec = Path(d) / "bench.toml"
        spec.write_text(SPEC.format(duration=args.duration), encoding="utf-8")
        n_runs = len(load_spec(spec).runs)
        walls: dict[int, list[float]] = {1: [], 2: []}
        for _ in range(args.repeats):
            for w in (1, 2):  # interleaved, so a change of machine load hits both
                wall, n = one(spec, w, args.backend)
                walls[w].append(wall)
    rate = {w: n_runs / statistics.median(v) for w, v in walls.items()}
    out = {
        "backend": args.backend,
        "runs": n_runs,
        "duration_s": args.duration,
        "repeats": args.repeats,
        "cpu_count": os.cpu_count(),
        "load_avg_1min": os.getloadavg()[0],
        "wall_s_1_worker": walls[1],
        "wall_s_2_workers": walls[2],
        "runs_per_s_1_worker": rate[1],
        "runs_per_s_2_workers": rate[2],
        "scaling_2_workers": rate[2] / rate[1],
    }
    print(f"{args.backend}: {n_runs} runs of {args.duration:g} s; median "
          f"{rate[1]:.3f} runs/s with 1 worker, {rate[2]:.3f} with 2; scaling "
          f"{out['scaling_2_workers']:.2f} (goal >= 1.8; {os.cpu_count()} cores, load "
          f"{out['load_avg_1min']:.1f})")
    if args.json:
        print(jsonout.dumps(out))
    else:
        print(json.dumps({"scaling_2_workers": out["scaling_2_workers"]}))


if __name__ == "__main__":
    main()
