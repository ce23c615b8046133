"""Compiler flags of the compiled reverse sweep: compilation time against speed.

Case: the short building of ``bench/sensitivity.py`` (10 mfd-200kN devices,
one sub-step per 20 ms control period, passive law). The reverse chunk of 100
periods (:mod:`mfdopt.simulate.adjoint`, one seed, the SX period reverse) is
compiled alone at each of ``-O1``, ``-O2``, ``-O3`` into a fresh temporary
cache and evaluated on the states of the first 100 periods of El Centro.

Keys of the ``--json`` line: per flag, ``compile_s`` (one compiler run) and
``reverse_100_ms`` (median of ``--repeat`` evaluations, interleaved across the
flags); ``forward_100_ms`` the lean compiled chunk of the same 100 periods
(:func:`mfdopt.simulate.graph.native_chunk`), for scale; ``max_rel_diff`` the
largest difference of the adjoints between the flags.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

import numpy as np

from mfdopt.control.passive import PassiveController
from mfdopt.simulate import adjoint, graph
from mfdopt.simulate.compile import compile_functions
from mfdopt.simulate.engine import Engine, EngineOptions

FLAGS = (("-O1",), ("-O2",), ("-O3",))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    ap.add_argument("--repeat", type=int, default=21)
    args = ap.parse_args(argv)
    log = print if not args.json else (lambda *a, **k: print(*a, file=sys.stderr, **k))
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from sensitivity import make_case

    st, exc, T = make_case(False)
    eng = Engine(st, EngineOptions(dt=0.02, jit=True))
    ctrl = PassiveController(st.actuation_max, "passive-on")
    r = eng.prepare(exc, ctrl, duration=T, symbolic=True)
    cfg = r.cfg
    step = graph.law_chunk(cfg.source(), r.law, f"{r.law_key}|source", r.c0.size, 1, "lean")
    rstep = adjoint._reverse_step(step, 1)
    rev = adjoint._reverse_chunk(rstep, step, 100, 1, "mfdopt_bench_reverse_100")
    states = adjoint._states_chunk(step, 100, "mfdopt_bench_states_100")
    out: dict = {"case": "short building, reverse chunk of 100 periods, one seed",
                 "reverse_instructions": rstep.n_instructions()}
    old = os.environ.get("MFDOPT_CACHE")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["MFDOPT_CACHE"] = tmp
        try:
            (sf,), _ = compile_functions([states], flags=("-O1",))
            libs = {}
            for fl in FLAGS:
                t0 = time.perf_counter()
                (f,), ok = compile_functions([rev], flags=fl)
                out[f"{fl[0]}_compile_s"] = time.perf_counter() - t0
                if not ok:
                    log("no compiler: nothing to measure")
                    return 1
                libs[fl[0]] = f
        finally:
            if old is None:
                os.environ.pop("MFDOPT_CACHE")
            else:
                os.environ["MFDOPT_CACHE"] = old
        ins = [r.X0, r.y0, r.c0, graph.flat(r.E[:, :100 * r.n_sub]),
               graph.flat(r.W[:, :100 * r.n_sub]), graph.flat(r.noise[:, 1:101]),
               graph.flat(r.drop[:, 1:101]), r.Ps, r.Pm, r.g]
        o = [np.empty(sf.nnz_out(i)) for i in range(sf.n_out())]
        graph.call(sf, ins, o)
        lam = [np.ones(cfg.n_x), np.zeros(cfg.ny), np.zeros(r.c0.size)]
        fwd = [*o[3:], *ins[3:], *lam]
        walls = {k: [] for k in libs}
        res = {}
        for _ in range(args.repeat):
            for k, f in libs.items():
                outs = [np.empty(f.nnz_out(i)) for i in range(f.n_out())]
                t0 = time.perf_counter()
                graph.call(f, fwd, outs)
                walls[k].append(time.perf_counter() - t0)
                res[k] = np.concatenate(outs)
        lean = graph.native_chunk(cfg, r.law, r.law_key, r.c0.size, 100, kind="lean")
        lw = []
        for _ in range(args.repeat):
            o2 = [np.empty(lean.nnz_out(i)) for i in range(lean.n_out())]
            t0 = time.perf_counter()
            graph.call(lean, ins, o2)
            lw.append(time.perf_counter() - t0)
    for k in libs:
        out[f"{k}_reverse_100_ms"] = 1e3 * statistics.median(walls[k])
        log(f"{k}: compile {out[f'{k}_compile_s']:.1f} s, reverse of 100 periods "
            f"{out[f'{k}_reverse_100_ms']:.2f} ms")
    out["forward_100_ms"] = 1e3 * statistics.median(lw)
    ref = res["-O1"]
    out["max_rel_diff"] = max(float(np.abs(v - ref).max() / np.abs(ref).max())
                              for v in res.values())
    log(f"lean forward chunk of 100 periods {out['forward_100_ms']:.2f} ms; flags agree to "
        f"{out['max_rel_diff']:.1e}")
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
