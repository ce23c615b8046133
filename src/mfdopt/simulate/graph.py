"""CasADi graphs of the closed-loop engine: sub-step, sensors, control period, chunks.

Everything numeric inside one control period is one CasADi Function, built
once per configuration and kept in a bounded cache (:class:`ConfigKey`: the
structure's numbers, the step, the sub-steps per period, the coupling options,
the rate limit, the sensors and the compilation choice), then reused by every
run. The scheme itself is described in :mod:`mfdopt.simulate.engine`.

Functions built here:

* ``mfdopt_substep(X, e, cmd) -> (X_next, rec)``: one sub-step of building and
  devices (:func:`substep_function`);
* ``mfdopt_measure(X, p, ag, y_last, noise, drop) -> y``: the sensors
  (:func:`measure_function`);
* ``mfdopt_period``: ``N`` sub-steps with the command held, then the sensors
  (:func:`configuration`);
* ``mfdopt_ctrl_chunk``: many control periods with a symbolic controller law
  in the loop (:func:`law_chunk`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np
import scipy.linalg

from mfdopt.errors import InputError, SolverError
from mfdopt.models.friction import DeviceModel
from mfdopt.simulate.compile import LRUCache, compile_function, find_compiler
from mfdopt.simulate.devices import engine_device_functions
from mfdopt.simulate.sensors import Sensors, measurement_matrices
from mfdopt.simulate.structure import Structure

__all__ = [
    "JIT_THRESHOLD",
    "ChunkKey",
    "Config",
    "ConfigKey",
    "StepKey",
    "call",
    "chunk_sizes",
    "configuration",
    "device_functions",
    "discretize",
    "flat",
    "law_chunk",
    "measure_function",
    "substep_function",
]

#: jit="auto" compiles a configuration when its sub-step's instruction count
#: times the number of steps exceeds this (long runs only: compiling costs seconds)
JIT_THRESHOLD = 3e8


class StepKey(NamedTuple):
    """Cache key of a device model's step and initial-state Functions."""

    model: str


class ConfigKey(NamedTuple):
    """Cache key of one engine configuration (:class:`Config`)."""

    structure: str
    h: float
    n_sub: int
    rate_limit: float
    channels: tuple
    jit: bool | str


class ChunkKey(NamedTuple):
    """Cache key of a chunk Function: configuration, controller law, periods per call."""

    config: ConfigKey
    law: str
    n_periods: int


#: device step Functions per model
STEPS = LRUCache(16)
#: compiled configurations (each holds its sub-step and period Functions)
CONFIGS = LRUCache(32)
#: chunk Functions with a symbolic law in the loop
CHUNKS = LRUCache(64)
#: reusable FunctionBuffers, keyed by id of the Function they hold (the entry
#: keeps the Function alive, so its id cannot be reused while cached)
BUFFERS = LRUCache(128)

def discretize(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """Exact first-order-hold discretisation of ``sdot = A s + B g``.

    Parameters
    ----------
    A : ndarray (N, N)
    B : ndarray (N, q)
    h : float [s]

    Returns
    -------
    Phi, G0, G1 : ndarray
        ``s[k+1] = Phi s[k] + G0 g[k] + G1 g[k+1]`` for ``g`` linear over the step.
    """
    N, q = B.shape
    Z = np.zeros((N + 2 * q, N + 2 * q))
    Z[:N, :N] = A * h
    Z[:N, N : N + q] = B * h
    Z[N : N + q, N + q :] = np.eye(q)
    E = scipy.linalg.expm(Z)
    Phi = E[:N, :N]
    E12 = E[:N, N : N + q]
    E13 = E[:N, N + q :]
    return Phi, E12 - E13, E13



def device_functions(structure: Structure) -> list[tuple[ca.Function, ca.Function, DeviceModel]]:
    """``(step, init, model)`` per device group: velocity-mode step, initial state."""
    out = []
    for g in structure.groups:
        def build(name=g.model):
            return engine_device_functions(name)

        out.append(STEPS.get(StepKey(g.model), build))
    return out


@dataclass(frozen=True, eq=False)
class Config:
    """Functions of one configuration, with the discretised building at its step ``h`` [s]."""

    h: float
    n_sub: int
    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    substep: ca.Function
    period: ca.Function
    measure0: ca.Function
    n_x: int
    n_rec: int
    ny: int
    n_nl: int
    jit: bool
    key: ConfigKey



def substep_function(st: Structure, h: float, rate_limit: float):
    """One sub-step of building and devices, ``sub(X, e, cmd) -> (X_next, rec)`` (SX, CSE).

    Parameters
    ----------
    st : Structure
    h : float [s]
        Sub-step.
    rate_limit : float [Pa/s]
        Largest rate of change of the applied actuation (``inf``: none).

    Returns
    -------
    sub : casadi.Function
        ``X = [s; D; F; u]`` (building state, device states, model device
        forces [N], applied actuation), ``e`` (2n,) the load's contribution
        (:func:`mfdopt.simulate.loads.load_increments`), ``cmd`` the held
        commands; ``rec = [s; F; u]`` at the end of the sub-step.
    Phi, G0, G1 : ndarray
        :func:`discretize` at ``h``.
    nd : int
        Size of ``D``.
    """
    n, mm = st.n, st.n_nonlinear
    N = 2 * n
    A, B = st.A, st.B
    Phi, G0, G1 = discretize(A, B, h)
    steps = device_functions(st)
    ns = [s[2].nz + s[2].nlatch for s in steps]
    nd = sum(ns[gi] * g.index.size for gi, g in enumerate(st.groups))
    s = ca.SX.sym("s", N)
    D = ca.SX.sym("D", nd)
    F = ca.SX.sym("F", mm)
    u = ca.SX.sym("u", mm)
    e = ca.SX.sym("e", N)
    cmd = ca.SX.sym("cmd", mm)
    X = ca.vertcat(s, D, F, u)

    def mat(a):
        return ca.DM(ca.sparsify(ca.DM(a)))

    if mm == 0:
        s1 = ca.mtimes(mat(Phi), s) + e
        Xn = s1
        rec = s1
    else:
        Lam = st.lam_nl
        Snl = st.S[st.nonlinear]
        umax = ca.DM(st.actuation_max)
        cmd_c = ca.fmin(ca.fmax(cmd, 0), umax)
        if math.isinf(rate_limit):
            u1 = cmd_c
        else:
            du = rate_limit * h
            u1 = u + ca.fmin(ca.fmax(cmd_c - u, -du), du)
        base = ca.mtimes(mat(Phi), s) + e + ca.mtimes(mat(G0 @ Lam), F)
        G1L = G1 @ Lam
        Sx = mat(Snl)
        x0 = ca.mtimes(Sx, s[:n])
        v0 = ca.mtimes(Sx, s[n:])
        xb = ca.mtimes(Sx, base[:n])
        vb = ca.mtimes(Sx, base[n:])
        Kx = mat(Snl @ G1L[:n])
        Kv = mat(Snl @ G1L[n:])

        def evaluate(x1, v1):
            d_next = []
            f_next = [None] * mm
            off = 0
            for gi, g in enumerate(st.groups):
                step = steps[gi][0]
                k = ns[gi]
                for c, j in enumerate(g.index):
                    dj = D[off : off + k]
                    off += k
                    inp = ca.vertcat(x0[j], x1[j], v0[j], v1[j], u1[j], 0, 0, 0, h)
                    dn, out = step(dj, inp, ca.DM(g.theta[:, c]))
                    d_next.append(dn)
                    f_next[j] = out[0]
            return ca.vertcat(*d_next), ca.vertcat(*f_next)

        # P-E-C: predict the strokes with the forces held at F[k], evaluate the
        # devices there, correct the building with the new forces. (Extra corrector
        # passes and a final evaluation bought much less accuracy than halving the
        # step at the same cost, so the scheme has one pass.)
        Dn, fk = evaluate(xb + ca.mtimes(Kx, F), vb + ca.mtimes(Kv, F))
        s1 = base + ca.mtimes(mat(G1L), fk)
        Xn = ca.vertcat(s1, Dn, fk, u1)
        rec = ca.vertcat(s1, fk, u1)
    outs = ca.cse(ca.vertcat(Xn, rec))
    nx = X.size1()
    sub = ca.Function("mfdopt_substep", [X, e, cmd], [outs[:nx], outs[nx:]],
                      ["X", "e", "cmd"], ["X_next", "rec"])
    return sub, Phi, G0, G1, nd


def measure_function(st: Structure, sensors: Sensors, nd: int) -> tuple[ca.Function, int]:
    """``meas(X, p, ag, y_last, noise, drop) -> y`` (SX) and the number of channels.

    ``drop`` (0/1 per channel) holds the last delivered value ``y_last``;
    ``noise`` is added to the fresh samples.
    """
    Cy, DyF, Dyp, Dyg = measurement_matrices(st, sensors)
    ny = Cy.shape[0]
    n, mm = st.n, st.n_nonlinear
    X = ca.SX.sym("X", 2 * n + nd + 2 * mm)
    p = ca.SX.sym("p", n)
    ag = ca.SX.sym("ag")
    y_last = ca.SX.sym("y_last", ny)
    noise = ca.SX.sym("noise", ny)
    drop = ca.SX.sym("drop", ny)
    s = X[: 2 * n]
    F = X[2 * n + nd : 2 * n + nd + mm]
    y = ca.mtimes(ca.DM(Cy), s) + ca.mtimes(ca.DM(Dyp), p) + ca.DM(Dyg) * ag
    if mm:
        y = y + ca.mtimes(ca.DM(DyF), F)
    y = drop * y_last + (1 - drop) * (y + noise)
    f = ca.Function("mfdopt_measure", [X, p, ag, y_last, noise, drop], [y])
    return f, ny


def configuration(st: Structure, h: float, n_sub: int, *, rate_limit: float,
                  sensors: Sensors, jit: bool | str, n_steps: int) -> Config:
    """The Functions of one configuration, from the cache or built (and maybe compiled).

    Parameters
    ----------
    st : Structure
    h : float [s]
        Sub-step.
    n_sub : int
        Sub-steps per control period.
    rate_limit : float [Pa/s]
        See :class:`mfdopt.simulate.engine.EngineOptions`.
    sensors : Sensors
    jit : bool or "auto"
        Compile the sub-step to C; "auto" when its instruction count times
        ``n_steps`` exceeds :data:`JIT_THRESHOLD` and a compiler is found.
    n_steps : int
        Sub-steps of the coming run (for "auto").
    """
    key = ConfigKey(st.key, round(h, 15), n_sub, rate_limit,
                    sensors.channels, bool(jit) if jit != "auto" else "auto")
    cached = CONFIGS.peek(key)
    if cached is not None:
        # "auto": a configuration first run briefly in the VM is compiled when a long run comes
        if cached.jit or jit != "auto" or find_compiler() is None:
            return cached
        if cached.substep.n_instructions() * n_steps <= JIT_THRESHOLD:
            return cached
    sub, Phi, G0, G1, nd = substep_function(st, h, rate_limit)
    use_jit = jit is True or (
        jit == "auto" and sub.n_instructions() * n_steps > JIT_THRESHOLD
        and find_compiler() is not None
    )
    if use_jit:
        compiled = compile_function(sub)
        use_jit = compiled is not sub
        sub = compiled
    meas, ny = measure_function(st, sensors, nd)
    nx = sub.size1_in(0)
    n_rec = sub.size1_out(1)
    # one control period: N sub-steps with the command held, then the sensors
    acc = sub.mapaccum("mfdopt_period_acc", n_sub)
    X = ca.MX.sym("X", nx)
    E = ca.MX.sym("E", 2 * st.n, n_sub)
    cmd = ca.MX.sym("cmd", st.n_nonlinear)
    p_end = ca.MX.sym("p_end", st.n)
    ag_end = ca.MX.sym("ag_end")
    y_last = ca.MX.sym("y_last", ny)
    noise = ca.MX.sym("noise", ny)
    drop = ca.MX.sym("drop", ny)
    Xs, R = acc(X, E, ca.repmat(cmd, 1, n_sub))
    X_end = Xs[:, -1]
    y = meas(X_end, p_end, ag_end, y_last, noise, drop)
    period = ca.Function(
        "mfdopt_period",
        [X, E, cmd, p_end, ag_end, y_last, noise, drop],
        [X_end, y, R],
        ["X", "E", "cmd", "p_end", "ag_end", "y_last", "noise", "drop"],
        ["X_end", "y", "rec"],
    )
    cfg = Config(h, n_sub, Phi, G0, G1, sub, period, meas, nx, n_rec, ny, st.n_nonlinear,
                 use_jit, key)
    return CONFIGS.put(key, cfg)


def law_chunk(cfg: Config, law: ca.Function, law_key: str, nc: int,
              n_periods: int) -> ca.Function:
    """``n_periods`` control periods with the symbolic law in the loop, one Function.

    ``law(y, c) -> (commands, c_next)``; ``law_key`` identifies the law (a hash
    of its serialisation), ``nc`` is the size of its state ``c``.
    """
    key = ChunkKey(cfg.key, law_key, n_periods)
    cached = CHUNKS.peek(key)
    if cached is not None:
        return cached
    nx, ny, mm = cfg.n_x, cfg.ny, cfg.n_nl
    n2 = cfg.Phi.shape[0]
    X = ca.MX.sym("X", nx)
    y = ca.MX.sym("y", ny)
    c = ca.MX.sym("c", nc)
    E = ca.MX.sym("E", n2, cfg.n_sub)
    p_end = ca.MX.sym("p_end", n2 // 2)
    ag_end = ca.MX.sym("ag_end")
    noise = ca.MX.sym("noise", ny)
    drop = ca.MX.sym("drop", ny)
    cmd, c1 = law(y, c)
    if cmd.size1() != mm:
        raise InputError(f"controller law returns {cmd.size1()} commands for {mm} devices")
    X1, y1, rec = cfg.period(X, E, cmd, p_end, ag_end, y, noise, drop)
    step = ca.Function(
        "mfdopt_ctrl_step",
        [X, y, c, E, p_end, ag_end, noise, drop],
        [X1, y1, c1, rec, cmd],
    )
    acc = step.mapaccum("mfdopt_ctrl_acc", n_periods, 3)
    Ej = ca.MX.sym("E", n2, cfg.n_sub * n_periods)
    Pj = ca.MX.sym("P", n2 // 2, n_periods)
    Aj = ca.MX.sym("AG", 1, n_periods)
    Nj = ca.MX.sym("N", ny, n_periods)
    Dj = ca.MX.sym("D", ny, n_periods)
    Xs, ys, cs, R, U = acc(X, y, c, Ej, Pj, Aj, Nj, Dj)
    # only the final state leaves the Function: converting every period's state to
    # numpy would cost more than computing it
    f = ca.Function(
        "mfdopt_ctrl_chunk",
        [X, y, c, Ej, Pj, Aj, Nj, Dj],
        [Xs[:, -1], ys, cs[:, -1], R, U],
    )
    return CHUNKS.put(key, f)


def flat(a: np.ndarray) -> np.ndarray:
    """1-D column-major view (or copy) of an array, as CasADi buffers read it."""
    return np.asarray(a, dtype=float).reshape(-1, order="F")


def call(f: ca.Function, ins: list, outs: list) -> None:
    """Evaluate ``f`` on caller-owned arrays through a reusable FunctionBuffer.

    Converting numpy arrays to DM and back element by element can cost more
    than the compiled step itself for long chunks; the buffer reads and writes
    the arrays in place. ``outs`` must be 1-D views into the destination arrays.
    """
    def build():
        dense = all(f.nnz_in(i) == f.numel_in(i) for i in range(f.n_in())) and all(
            f.nnz_out(i) == f.numel_out(i) for i in range(f.n_out())
        )
        return (f, *f.buffer()) if dense else (f, None, None)

    _, fb, ev = BUFFERS.get(id(f), build)
    if fb is None:
        res = f(*[np.reshape(a, f.size_in(i), order="F") for i, a in enumerate(ins)])
        res = res if isinstance(res, (list, tuple)) else [res]
        for o, r in zip(outs, res, strict=True):
            o[:] = flat(np.asarray(ca.densify(r)))
        return
    # CasADi buffers need contiguous memory: copy strided inputs, and write
    # strided outputs through a contiguous scratch array copied back after
    keep = []
    for i, a in enumerate(ins):
        if a.size:
            c = np.ascontiguousarray(a, dtype=float)
            keep.append(c)
            fb.set_arg(i, memoryview(c))
    back = []
    for i, a in enumerate(outs):
        if a.size:
            c = a if a.flags.c_contiguous else np.empty(a.shape)
            if c is not a:
                back.append((a, c))
            fb.set_res(i, memoryview(c))
    ev()
    for a, c in back:
        a[...] = c
    if fb.ret() != 0:
        raise SolverError(f"evaluation of {f.name()} failed (return code {fb.ret()})")


def chunk_sizes(n_ctrl: int, chunk: int | None) -> list[int]:
    """Control periods per compiled call: blocks of 100, the rest by 10 and by 1.

    Fixed sizes mean the chunk Functions are reused across run lengths
    (three sizes at most per configuration and law); ``chunk`` overrides the
    block size.
    """
    if chunk is not None:
        sizes = [chunk] * (n_ctrl // chunk)
        if n_ctrl % chunk:
            sizes.append(n_ctrl % chunk)
        return sizes
    sizes = [100] * (n_ctrl // 100)
    rest = n_ctrl % 100
    return sizes + [10] * (rest // 10) + [1] * (rest % 10)

