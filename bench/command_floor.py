"""Where the wall time of a cached ``mfdopt simulate`` goes: imports, engine, the rest.

Case: the shipped ``short`` building with its layout, El Centro 1940 NS, passive-on, histories to
Parquet, compiled code cached (a warm-up command runs first with ``--compile``). Per repeat, in
fresh processes:

* ``process_s`` / ``wall_s``: the command (``python -m mfdopt simulate ... --json``), the whole
  process and the command's own figure;
* ``imports_s``: a process that imports exactly the modules the command had loaded when it
  finished (recorded by running the command in a process that then lists ``sys.modules``), in
  the order they were loaded, timed inside the process: what the command's ``wall_s`` spends
  importing (its imports happen inside ``wall_s``);
* ``bare_imports_s``: the same for casadi, numpy and pyarrow.parquet alone (a floor any run
  with Parquet output has);
* ``engine_s``: the two engine runs of the command (uncontrolled reference and the case),
  warm, in-process (medians of 5).

``rest_s = wall_s - imports_s - engine_s``: set-up (building, layout, record, graphs, control
case) and writing. Medians of ``--repeat`` (default 5).

Run: ``python bench/command_floor.py [--repeat N] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ARGS = ["simulate", "--building", "short", "--hazard", "eq:elcentro1940_ns",
        "--control", "passive-on", "--quiet"]

_LIST = """
import sys, json
from mfdopt.cli.main import main
code = main({args!r})
print("MODULES " + json.dumps(list(sys.modules)))
"""

_IMPORT = """
import time, importlib, json, sys
names = json.loads(sys.argv[1])
t = time.perf_counter()
for n in names:
    try:
        importlib.import_module(n)
    except Exception:
        pass
print(time.perf_counter() - t)
"""

_ENGINE = """
import time, statistics, numpy as np
from mfdopt.api import layout_for
from mfdopt.control.cases import control_case
from mfdopt.models.building_io import load_building
from mfdopt.simulate.engine import Engine, EngineOptions
from mfdopt.simulate.scenarios import hazard
from mfdopt.simulate.structure import build_structure
b = load_building("short")
st = build_structure(b, layout_for(None, b))
bare = build_structure(b, None)
sc = hazard("eq:elcentro1940_ns").scenario(b)
s1, ctl = control_case("passive-on").make(st, {}, None)
e0, e1 = Engine(bare, EngineOptions()), Engine(s1, EngineOptions())
ts = []
for _ in range(6):
    t = time.perf_counter()
    e0.run(sc.excitation, None, duration=sc.duration)
    e1.run(sc.excitation, ctl, duration=sc.duration)
    ts.append(time.perf_counter() - t)
print(statistics.median(ts[1:]))
"""


def _py(code: str, *args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          env=env, check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "MFDOPT_CACHE": str(Path(d) / "cache")}
        out = str(Path(d) / "run.parquet")
        args = ARGS + ["--out", out]
        subprocess.run([sys.executable, "-m", "mfdopt", *args, "--compile"], env=env,
                       capture_output=True, check=True)
        listed = _py(_LIST.format(args=args), env=env).stdout
        mods = json.loads(listed.split("MODULES ", 1)[1])
        mods = [m for m in mods if not m.startswith("__")]
        rows = []
        for _ in range(a.repeat):
            t = time.perf_counter()
            p = subprocess.run([sys.executable, "-m", "mfdopt", *args, "--json"], env=env,
                               capture_output=True, text=True, check=True)
            proc = time.perf_counter() - t
            wall = json.loads(p.stdout.strip().splitlines()[-1])["wall_s"]
            imp = float(_py(_IMPORT, json.dumps(mods), env=env).stdout)
            bare = float(_py(_IMPORT, json.dumps(["numpy", "casadi", "pyarrow",
                                                  "pyarrow.parquet"]), env=env).stdout)
            rows.append((proc, wall, imp, bare))
        eng = float(_py(_ENGINE, env=env).stdout)
    med = [statistics.median(c) for c in zip(*rows, strict=True)]
    res = {"process_s": med[0], "wall_s": med[1], "imports_s": med[2], "bare_imports_s": med[3],
           "engine_s": eng, "rest_s": med[1] - med[2] - eng, "modules": len(mods),
           "goal_wall_s": 0.15, "goal_process_s": 1.0, "repeat": a.repeat}
    print(f"cached short command: process {res['process_s']:.3f} s, wall {res['wall_s']:.3f} s "
          f"(goal 0.15) = imports {res['imports_s']:.3f} s ({len(mods)} modules; casadi, numpy, "
          f"pyarrow alone {res['bare_imports_s']:.3f} s) + engine {eng:.3f} s + rest "
          f"{res['rest_s']:.3f} s")
    if a.json:
        print(json.dumps(res))


if __name__ == "__main__":
    main()
