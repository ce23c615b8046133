"""Many runs of one structure in one compiled call: parameter sets and hazards as a batch.

:func:`run_batch` stacks the members' inputs (loop state, loads, noise,
parameters, gains) side by side and evaluates the chunk Function's
``map`` over them (:meth:`casadi.Function.map`), so a design iteration or a
campaign over hazards pays the Python and call overhead once per chunk for
the whole batch instead of once per member. Only the loop state leaves the
loop (``kind="lean"`` chunks): each member returns its
:class:`~mfdopt.simulate.measures.ResponseMeasures` and final state, not
its histories (use :meth:`Engine.run` for those). The batched and
sequential runs are the same arithmetic, so they agree to round-off
(tests/test_batch.py).

Members share the structure's shape, the step and the controller law; the
device parameters, capacities, limits, dashpot coefficients, gains and the
excitation may differ. All members run for the same duration (the longest
excitation's, or ``duration``); shorter loads are zero past their end.
"""

from __future__ import annotations

import os
import time as _time
from dataclasses import dataclass

import numpy as np

from mfdopt.errors import InputError
from mfdopt.simulate.graph import ChunkKey, call, chunk_sizes, derived_chunk, flat, native_chunk
from mfdopt.simulate.measures import ResponseMeasures, measures_from_state

__all__ = ["BatchResult", "run_batch"]


@dataclass(frozen=True)
class BatchResult:
    """Measures of the members of a batch.

    Attributes
    ----------
    measures : list of ResponseMeasures
    final_states : ndarray (n_x, B)
        Loop state at the end of each member's run.
    status : list of str
        "ok", "diverged" (a drift ratio over ``EngineOptions.drift_ratio_limit``)
        or "nonfinite" per member (the member's measures then cover the
        chunks up to its failure and are not meaningful).
    success : bool
        Every member ok.
    message : str
    wall_s : float [s]
    """

    measures: list
    final_states: np.ndarray
    status: list
    success: bool
    message: str
    wall_s: float


def _broadcast(a, B: int, what: str) -> list:
    items = a if isinstance(a, (list, tuple)) else [a]
    if len(items) == 1:
        return list(items) * B
    if len(items) != B:
        raise InputError(f"run_batch: {len(items)} {what} for a batch of {B}; give 1 or {B}")
    return list(items)


def run_batch(engine, excitations, controller=None, *, params=None,
              duration: float | None = None, threads: int | None = None) -> BatchResult:
    """Run every member of a batch through the same compiled chunks.

    Parameters
    ----------
    engine : Engine
    excitations : Excitation or list of Excitation
    controller : symbolic controller or None
        Shared by the members (its gains may differ through ``params``).
    params : EngineParameters or list of EngineParameters, optional
    duration : float [s], optional
        Default: the longest excitation.
    threads : int, optional
        Members evaluated in parallel (CasADi ``map`` with ``"thread"``
        parallelization; each member's arithmetic is unchanged). Default:
        the number of CPUs, at most the batch size; 1 for serial.

    Returns
    -------
    BatchResult
    """
    t0 = _time.perf_counter()
    exs = excitations if isinstance(excitations, (list, tuple)) else [excitations]
    pars = params if isinstance(params, (list, tuple)) else [params]
    B = max(len(exs), len(pars))
    exs, pars = _broadcast(exs, B, "excitations"), _broadcast(pars, B, "parameter sets")
    T = max(e.duration for e in exs) if duration is None else float(duration)
    runs = [engine.prepare(e, controller, params=p, duration=T, symbolic=True)
            for e, p in zip(exs, pars, strict=True)]
    r0 = runs[0]
    cfg, n_sub = r0.cfg, r0.n_sub
    if any(r.law_key != r0.law_key for r in runs):
        raise InputError("run_batch: the members' controller laws differ; batch one law")
    X = np.column_stack([r.X0 for r in runs])
    y = np.column_stack([r.y0 for r in runs])
    c = np.column_stack([r.c0 for r in runs]) if r0.c0.size else np.zeros((0, B))
    Ps = np.column_stack([r.Ps for r in runs])
    Pm = np.column_stack([r.Pm for r in runs]) if r0.Pm.size else np.zeros((0, B))
    g = np.column_stack([r.g for r in runs]) if r0.g.size else np.zeros((0, B))
    status = ["ok"] * B
    lim = engine.options.drift_ratio_limit
    n = r0.st.n
    a0 = cfg.n_x - cfg.na  # drift-ratio maxima are the first n accumulators
    nt = int(threads) if threads is not None else min(B, os.cpu_count() or 1)
    if nt < 1:
        raise InputError(f"run_batch: threads = {threads!r} must be >= 1")
    nt = min(nt, B)
    j = 0
    sizes = chunk_sizes(r0.n_ctrl, engine.options.chunk)
    for J in sizes:
        f = native_chunk(cfg, r0.law, r0.law_key, r0.c0.size, J, kind="lean", sizes=sizes)
        key = ChunkKey(cfg.key, r0.law_key, J, "lean:native" if cfg.jit else "lean")

        def build(f=f):
            return f.map(B) if nt == 1 else f.map(B, "thread", nt)

        fm = derived_chunk(f, key, f"map{B}x{nt}", build)
        k0, k1 = j * n_sub, (j + J) * n_sub

        def stack(name, a, b, runs=runs):
            return np.asfortranarray(np.hstack([getattr(r, name)[:, a:b] for r in runs]))

        ins = [X, y, c, stack("E", k0, k1), stack("W", k0, k1),
               stack("noise", j + 1, j + J + 1), stack("drop", j + 1, j + J + 1), Ps, Pm, g]
        # Fortran order: the flat views below are the arrays themselves
        X1, y1, c1 = (np.empty(a.shape, order="F") for a in (X, y, c))
        call(fm, [flat(a) for a in ins], [flat(a) for a in (X1, y1, c1)])
        X, y, c = X1, y1, c1
        j += J
        for b in range(B):
            if status[b] != "ok":
                continue
            if not np.all(np.isfinite(X[:, b])):
                status[b] = "nonfinite"
            elif cfg.na and X[a0 : a0 + n, b].max(initial=0.0) > lim:
                status[b] = "diverged"
    meas: list[ResponseMeasures | None] = []
    for b, r in enumerate(runs):
        meas.append(measures_from_state(X[a0:, b], r.rho, n, r.st.m, r.K, r.K * r.h)
                    if cfg.na else None)
    bad = [b for b in range(B) if status[b] != "ok"]
    msg = (f"{B} members, {r0.K} steps of {r0.h:.4g} s" if not bad else
           f"members {', '.join(str(b) for b in bad)} failed ({', '.join(status[b] for b in bad)})")
    return BatchResult(meas, X, status, not bad, msg, _time.perf_counter() - t0)
