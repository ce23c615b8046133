"""The reverse sweep of the closed loop generated as C: one loop over a chunk's periods.

The reverse (adjoint) mode of :mod:`mfdopt.simulate.gradients` sweeps the
chunks of a run backwards. Through CasADi's virtual machine each chunk's
``reverse`` is an MX graph of the whole chunk, evaluated node by node around a
compiled sub-step. Here the reverse of *one control period* is built once,

``rstep(lamX1, lamy1, lamc1, sPs, sPm, sg; X, y, c, E, W, noise, drop, Ps, Pm, g)
-> (lamX, lamy, lamc, sPs + lamPs, sPm + lamPm, sg + lamg, lamE)``,

the adjoints of a period's inputs from those of its outputs (the ``reverse``
of the one-period chunk of :func:`mfdopt.simulate.graph.law_chunk`: one SX
graph for a period of one sub-step, else an MX graph around the sub-step's
reverse, :func:`_reverse_step`), and ``mapaccum`` runs it over the ``J``
periods of a chunk with the state adjoints and the parameter-adjoint sums as
accumulators, the periods' forward states fed in reversed order. CasADi
generates the ``mapaccum`` as a C loop: the period's reverse code is
generated once per library whatever ``J``.

The reverse needs the loop state at the start of every period of a chunk.
The *states* chunk (the forward periods of a chunk that also return every
period's starting state) gives them, either

* during the value pass, for the whole run, when ``n_ctrl * (n_x + n_y +
  n_c) * 8`` bytes fit in :data:`STORE_BYTES` (64 MiB; the ``store_bytes``
  argument of :func:`mfdopt.simulate.gradients.gradient`): no forward run is
  repeated, or
* chunk by chunk from the checkpoints (the state at each chunk boundary),
  re-run just before the chunk is swept: memory stays one chunk's states
  plus the checkpoints whatever the run length.

The compiled reverse takes one seed (``q = 1``); several seeds are swept one
after the other over the same chunk states (each re-evaluates the period's
forward values inside its reverse). A reverse with ``q`` seeds at once shares
those values but its code grows with ``q`` and every ``q`` would be one more
compilation of seconds to minutes; one seed keeps a single library per
configuration and law (the shared forward values are a small part of a
period's reverse, whose adjoints of ``Phi`` and of the sensor matrix are outer
products per seed). A configuration that is not compiled has no such cost per
seed count: :func:`vm_chunks` gives the same Functions left to the virtual
machine, all seeds (at most :data:`VM_SEEDS`) in one period reverse. The
states and reverse Functions of a few fixed numbers of periods
(:func:`adjoint_chunks`) are generated together, whatever the run's chunks
(one compilation, cached on disk by
:func:`mfdopt.simulate.compile.compile_functions` and in memory in
:data:`mfdopt.simulate.graph.CHUNKS`).

Without a compiled configuration (``cfg.jit``) only :func:`vm_chunks` is used;
when C cannot be generated or compiled for the law (a warning says so once)
the caller runs the virtual machine's chunk reverse, with the same results.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import casadi as ca
import numpy as np

from mfdopt.simulate.compile import compile_functions
from mfdopt.simulate.graph import CHUNKS, ChunkKey, Config, call, law_chunk

__all__ = ["STORE_BYTES", "VM_SEEDS", "AdjointChunks", "adjoint_chunks", "pieces", "run_states",
           "stores_states", "sweep", "vm_chunks"]

#: largest memory [bytes] of every period's stored forward state before the sweep
#: falls back to re-running each chunk from its checkpoint
STORE_BYTES = 64 * 2**20


#: most seeds for which a configuration that is not compiled sweeps through the period
#: reverse in the virtual machine (:func:`vm_chunks`, all seeds in one pass); beyond, the
#: chunks' reverse: the period reverse's advantage per period shrinks with the seeds
#: while its build time (seconds, once per seed count) grows with them
VM_SEEDS = 2


def stores_states(n_ctrl: int, n_state: int, budget: int | None = None) -> bool:
    """True when ``n_ctrl`` period states of ``n_state`` numbers fit in ``budget`` bytes."""
    return n_ctrl * n_state * 8 <= (STORE_BYTES if budget is None else budget)


def _syms(f: ca.Function) -> list:
    return [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]


def _flip(M: ca.MX, w: int, J: int) -> ca.MX:
    """The ``J`` column blocks of width ``w`` of ``M`` in reversed order."""
    if J == 1 or M.size1() == 0:
        return M
    return ca.horzcat(*[M[:, k * w : (k + 1) * w] for k in reversed(range(J))])


def _reverse_step(step: ca.Function, q: int) -> ca.Function:
    """``rstep`` of the module docstring for the one-period chunk ``step``, ``q`` seeds.

    A period of one sub-step is expanded to one SX graph and its reverse
    common-subexpression eliminated with the forward values it reads (about 2.3
    times the period's instructions for the short building). A period of several
    sub-steps would repeat the sub-step's code as many times (compilation grows
    faster than the code): it gets the MX reverse instead, a loop over the
    sub-step's SX reverse after a forward pass through the period (slower per
    period: that forward pass is repeated inside the sub-step's reverse).
    """
    if step.size2_in(3) == 1:
        return _reverse_step_sx(step.expand(), q)
    return _reverse_step_mx(step, q)


def _reverse_step_sx(fe: ca.Function, q: int) -> ca.Function:
    xs = [ca.SX.sym(fe.name_in(i), fe.sparsity_in(i)) for i in range(fe.n_in())]
    lam = [ca.SX.sym(f"lam_{fe.name_out(i)}", fe.size1_out(i), q) for i in range(3)]
    acc = [ca.SX.sym(f"sum_{fe.name_in(i)}", fe.size1_in(i), q) for i in (7, 8, 9)]
    res = fe.call(xs)
    adj = ca.reverse(res[:3], xs, [[a[:, s] for a in lam] for s in range(q)], {})
    outs = [ca.horzcat(*[adj[s][i] for s in range(q)]) for i in (0, 1, 2, 7, 8, 9, 3)]
    for k in range(3):
        outs[3 + k] = outs[3 + k] + acc[k]
    sizes = [o.numel() for o in outs]
    # one elimination over every output: the seeds share the period's forward values
    ex = ca.cse(ca.vertcat(*[ca.vec(o) for o in outs]))
    parts = ca.vertsplit(ex, [0, *np.cumsum(sizes).tolist()])
    outs = [ca.reshape(p, o.size1(), o.size2()) for p, o in zip(parts, outs, strict=True)]
    return ca.Function("mfdopt_period_reverse", [*lam, *acc, *xs], outs)


def _reverse_step_mx(step: ca.Function, q: int) -> ca.Function:
    ins = _syms(step)
    lam = [ca.MX.sym(f"lam_{step.name_out(i)}", step.size1_out(i), q) for i in range(3)]
    acc = [ca.MX.sym(f"sum_{step.name_in(i)}", step.size1_in(i), q) for i in (7, 8, 9)]
    rev = step.reverse(q)
    # the reverse re-evaluates the period itself; its nominal outputs are inputs it
    # does not read (checked below): zeros spare a second forward evaluation
    nom = [ca.MX.zeros(step.sparsity_out(i)) for i in range(step.n_out())]
    probe = [ca.MX.sym("o", step.sparsity_out(i)) for i in range(step.n_out())]
    a = rev.call([*ins, *probe, *lam])
    if any(p.numel() and ca.depends_on(ca.vertcat(*[ca.vec(x) for x in a]), p)
           for p in probe):
        nom = step.call(ins)
    a = rev.call([*ins, *nom, *lam])
    return ca.Function(
        "mfdopt_period_reverse", [*lam, *acc, *ins],
        [a[0], a[1], a[2], acc[0] + a[7], acc[1] + a[8], acc[2] + a[9], a[3]])


def _states_chunk(step: ca.Function, J: int, name: str) -> ca.Function:
    """``J`` periods: ``[X, y, c, E, W, N, D, Ps, Pm, g] -> [X_end, y_end, c_end, Xs, ys, cs]``
    with ``Xs`` (n_x, J) the state at the start of each period (``ys``, ``cs`` likewise)."""
    X, y, c, E, W, N, D, Ps, Pm, g = ins = [
        ca.MX.sym(step.name_in(i), step.size1_in(i), step.size2_in(i) * (J if i in (3, 4, 5, 6)
                                                                           else 1))
        for i in range(step.n_in())]
    acc = step.mapaccum(f"{name}_acc", J, 3)
    Xs, ys, cs = acc(X, y, c, E, W, N, D, *[ca.repmat(a, 1, J) for a in (Ps, Pm, g)])
    return ca.Function(name, ins, [
        Xs[:, -1], ys[:, -1], cs[:, -1],
        ca.horzcat(X, Xs[:, :-1]), ca.horzcat(y, ys[:, :-1]), ca.horzcat(c, cs[:, :-1])])


def _reverse_chunk(rstep: ca.Function, step: ca.Function, J: int, q: int, name: str
                   ) -> ca.Function:
    """The reverse of ``J`` periods from their starting states.

    ``[Xs, ys, cs, E, W, N, D, Ps, Pm, g, lamX, lamy, lamc] -> [lamX0, lamy0, lamc0,
    lamPs, lamPm, lamg, lamE]``: ``Xs`` etc. as returned by the states chunk, the
    ``lam`` inputs the adjoints (``q`` columns) of the chunk's final state, the
    outputs those of its initial state and of the parameters (summed over the
    periods) and ``lamE`` (2n, n_sub * q * J): period ``j``'s block is its
    ``(2n, n_sub)`` adjoint per seed, side by side, the periods in order.
    """
    n_sub = step.size2_in(3)
    wide = [ca.MX.sym(step.name_in(i), step.size1_in(i), step.size2_in(i) * J)
            for i in range(7)]
    par = [ca.MX.sym(step.name_in(i), step.sparsity_in(i)) for i in (7, 8, 9)]
    lam = [ca.MX.sym(f"lam{i}", step.size1_out(i), q) for i in range(3)]
    widths = [1, 1, 1, n_sub, n_sub, 1, 1]
    acc = rstep.mapaccum(f"{name}_acc", J, 6)
    zero = [ca.MX.zeros(p.size1(), q) for p in par]
    outs = acc(*lam, *zero, *[_flip(a, w, J) for a, w in zip(wide, widths, strict=True)],
               *[ca.repmat(p, 1, J) for p in par])
    last = [o[:, -q:] for o in outs[:6]]
    lamE = _flip(outs[6], n_sub * q, J)
    return ca.Function(name, [*wide, *par, *lam], [*last, lamE])


class AdjointChunks(NamedTuple):
    """The compiled states and reverse Functions (one seed) of one configuration and
    law, by periods per call (:func:`pieces`)."""

    states: dict
    reverse: dict


def pieces(J: int, blocks) -> list[tuple[int, int]]:
    """``(offset, periods)`` of the calls that cover a chunk of ``J`` periods, the
    largest ``blocks`` first."""
    out, o = [], 0
    for b in sorted(blocks, reverse=True):
        while J - o >= b:
            out.append((o, b))
            o += b
    return out


def adjoint_chunks(cfg: Config, law: ca.Function, law_key: str, nc: int
                   ) -> AdjointChunks | None:
    """Compiled states and reverse Functions of a configuration and law.

    A period of one sub-step gets Functions of 100, 10 and 1 periods, a longer
    one of 10 and 1: CasADi builds a ``mapaccum`` in a time that grows with its
    periods times the period's graph (for the tall building's period of six
    sub-steps, 100 periods of the reverse took most of a first gradient call whose
    library was already compiled), and a chunk of 100 is then swept in 10 calls.

    Parameters
    ----------
    cfg : Config
        A compiled configuration (``cfg.jit``).
    law, law_key, nc
        As for :func:`mfdopt.simulate.graph.law_chunk`.

    Returns
    -------
    AdjointChunks or None
        None when C could not be generated or compiled (warned once per
        configuration and law; the virtual machine's reverse applies).
    """
    key = ChunkKey(cfg.key, law_key, 0, "adjoint")
    if key not in CHUNKS:
        CHUNKS.put(key, _build(cfg, law, law_key, nc))
    return CHUNKS.peek(key) or None


def _build(cfg, law, law_key, nc) -> AdjointChunks | bool:
    src = cfg.source()
    try:
        step = law_chunk(src, law, f"{law_key}|source", nc, 1, "lean")
        rstep = _reverse_step(step, 1)
        blocks = (100, 10, 1) if step.size2_in(3) == 1 else (10, 1)
        fs = []
        for J in blocks:
            fs.append(_states_chunk(step, J, f"mfdopt_states_chunk_{J}"))
            fs.append(_reverse_chunk(rstep, step, J, 1, f"mfdopt_reverse_chunk_{J}"))
        # -O1 as the other chunks: -O2 and -O3 cost 3 and 5 times the compilation and
        # made no difference beyond the run-to-run spread (bench/adjoint_flags.py)
        compiled, ok = compile_functions(fs, flags=("-O1",))
    except RuntimeError as exc:  # a law CasADi generates no C for (e.g. a callback)
        warnings.warn(f"controller law {law.name()!r}: no C code for the compiled reverse "
                      f"sweep ({str(exc).splitlines()[0][:120]}); it runs through the "
                      "virtual machine", RuntimeWarning, stacklevel=4)
        ok = False
    if not ok:  # False (not None) remembers a failure: one attempt per law and configuration
        return False
    return AdjointChunks({J: compiled[2 * i] for i, J in enumerate(blocks)},
                         {J: compiled[2 * i + 1] for i, J in enumerate(blocks)})


def vm_chunks(cfg: Config, law: ca.Function, law_key: str, nc: int, q: int
              ) -> AdjointChunks | None:
    """States and reverse Functions of a configuration that is not compiled, ``q`` seeds.

    The Functions of :func:`adjoint_chunks` (10 and 1 periods) left to CasADi's
    virtual machine, with a period reverse that takes the ``q`` seeds at once (no
    compilation per seed count here; one SX graph, the forward values shared):
    the virtual machine runs an SX graph instruction by instruction without the
    node overhead of the chunks' MX reverse, and the period's forward values come
    from the stored states instead of a forward pass inside the reverse. Built
    once per configuration, law and ``q`` (cached in :data:`CHUNKS`).

    Returns
    -------
    AdjointChunks or None
        None when the period cannot be expanded to SX (e.g. a law with a Python
        callback): the chunks' reverse applies.
    """
    key = ChunkKey(cfg.key, law_key, int(q), "period-vm")
    if key not in CHUNKS:
        try:
            step = law_chunk(cfg, law, law_key, nc, 1, "lean")
            rstep = _reverse_step(step, int(q))
            built = AdjointChunks(
                {J: _states_chunk(step, J, f"mfdopt_states_chunk_{J}") for J in (10, 1)},
                {J: _reverse_chunk(rstep, step, J, int(q), f"mfdopt_reverse_chunk_{J}")
                 for J in (10, 1)})
        except RuntimeError:
            built = False
        CHUNKS.put(key, built)
    return CHUNKS.peek(key) or None


def run_states(ad: AdjointChunks, chunk_inputs, j: int, J: int, X, y, c, out) -> tuple:
    """The forward periods ``j .. j+J-1`` from ``(X, y, c)``, every period's starting state
    written into ``out`` = ``(Xs, ys, cs)`` (column-major arrays (size, J)).

    ``chunk_inputs(j, J)`` gives the inputs ``[E, W, noise, drop, Ps, Pm, g]`` (flat) of
    periods ``j .. j+J-1``. Returns the state after them.
    """
    for o, P in pieces(J, ad.states):
        X1, y1, c1 = np.empty(X.size), np.empty(y.size), np.empty(c.size)
        call(ad.states[P], [X, y, c, *chunk_inputs(j + o, P)],
             [X1, y1, c1, *[a[:, o : o + P].reshape(-1, order="F") for a in out]])
        X, y, c = X1, y1, c1
    return X, y, c


def sweep(ad: AdjointChunks, sizes, chunk_inputs, states, lam_end, dims, want_E: bool
          ) -> tuple:
    """The reverse sweep of a run, chunk by chunk from the last: seed by seed through
    compiled Functions of one seed, or all seeds per call (:func:`vm_chunks`).

    Parameters
    ----------
    ad : AdjointChunks
    sizes : list of int
        Periods per chunk, in run order.
    chunk_inputs : callable
        As for :func:`run_states`.
    states : callable
        ``states(j, J)``: ``(Xs, ys, cs)``, the states at the start of periods ``j ..
        j+J-1`` (column-major arrays (size, J)), stored or re-run from a checkpoint;
        called once per chunk.
    lam_end : ndarray (n_x, q)
        Adjoint of the final loop state (one column per seed).
    dims : tuple of int
        ``(n_x, n_y, n_c, n_Ps, n_Pm, n_g, n_e, n_sub)``, ``n_e = 2n``.
    want_E : bool
        Also return the adjoints of the load increments.

    Returns
    -------
    lamX0, lamy0, lamc0, lamPs, lamPm, lamg : ndarray (size, q)
        Adjoints of the initial state and of the parameters (summed over the run).
    lamE : ndarray (n_e, K, q) or None
    """
    nx, ny, nc, nps, npm, ng, ne, n_sub = dims
    q = lam_end.shape[1]
    # the state adjoints (updated call by call) and the parameter sums, one column per seed
    lam = [np.array(lam_end, dtype=float, order="F"), np.zeros((ny, q), order="F"),
           np.zeros((nc, q), order="F")]
    acc = [np.zeros((sz, q), order="F") for sz in (nps, npm, ng)]
    K = sum(sizes) * n_sub
    lamE = np.zeros((ne, K, q)) if want_E else None
    starts = np.cumsum([0, *sizes[:-1]])
    for J, j in zip(reversed(sizes), reversed(starts), strict=True):
        J, j = int(J), int(j)
        st = states(j, J)
        for o, P in reversed(pieces(J, ad.reverse)):
            f = ad.reverse[P]
            qf = f.size2_in(10)  # seeds per call: 1 compiled, all of them in the VM
            fwd = [*[a[:, o : o + P].reshape(-1, order="F") for a in st],
                   *chunk_inputs(j + o, P)]
            for s0 in range(0, q, qf):
                cols = slice(s0, s0 + qf)
                out = [np.empty(sz * qf) for sz in (nx, ny, nc, nps, npm, ng, ne * n_sub * P)]
                call(f, [*fwd, *[a[:, cols].reshape(-1, order="F") for a in lam]], out)
                for k in range(3):
                    lam[k][:, cols] = out[k].reshape(-1, qf, order="F")
                    acc[k][:, cols] += out[3 + k].reshape(-1, qf, order="F")
                if want_E:
                    # columns: per period, per seed, its n_sub sub-steps
                    k0 = (j + o) * n_sub
                    blk = out[6].reshape(ne, n_sub, qf, P, order="F").transpose(0, 3, 1, 2)
                    lamE[:, k0 : k0 + P * n_sub, cols] = blk.reshape(ne, P * n_sub, qf)
    return (*lam, *acc, lamE)
