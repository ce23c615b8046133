"""CasADi graphs of the closed-loop engine: sub-step, sensors, control period, chunks.

Everything numeric inside one control period is one CasADi Function, built
once per configuration and kept in a bounded cache (:class:`ConfigKey`: the
*shape* of the structure, the step, the sub-steps per period, the rate limit,
the sensors, the compilation choice and whether measures are accumulated),
then reused by every run. The scheme itself is described in
:mod:`mfdopt.simulate.engine`.

The numbers a run may change are inputs, not constants
(:mod:`mfdopt.simulate.inputs`): the device parameters, capacity scales,
command limits and dashpot coefficients enter as the vector ``Ps``
(:class:`ParamLayout`), the controller gains as ``g``. How the dashpots enter
[decision]: their coefficients change the state matrix ``A``, so for a
structure with dashpot blocks the discretisation ``Phi`` (and the sensor
matrix ``Cy``, whose acceleration and force rows depend on them) are inputs
too, computed per run in numpy (:func:`discretize`, exact, as before); the
dashpots stay exact linear terms rather than becoming devices of the
explicit predictor-corrector (which would limit the step for stiff
dashpots). For structures with model devices only, ``Phi``, ``G0`` and ``G1``
depend on the building alone and stay compiled in (a product with constant
entries is cheaper than one whose entries are read from an input).
Structures of many stories get the same Functions from
:mod:`mfdopt.simulate.graph_dense` instead (one dense product per matrix, the
devices of a model mapped): their code does not grow with the building, where
the unrolled SX code here grows with its square.

Functions built here:

* ``mfdopt_substep(X, e, w, cmd, Ps) -> (X_next, rec)``: one sub-step of
  building and devices, with the measure accumulators (:func:`substep_function`);
* ``mfdopt_init(s0, dir0, Ps) -> X0``: the initial loop state (:func:`initial_function`);
* ``mfdopt_measure(X, p, ag, y_last, noise, drop, Pm) -> y``: the sensors
  (:func:`measure_function`);
* ``mfdopt_period``: ``N`` sub-steps with the command held, then the sensors
  (:func:`configuration`);
* ``mfdopt_ctrl_chunk``: many control periods with a symbolic controller law
  in the loop (:func:`law_chunk`); with compilation the same chunks are
  generated as C as a whole, the sub-step inlined (:func:`native_chunk`).
"""

from __future__ import annotations

import hashlib
import math
import warnings
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import casadi as ca
import numpy as np

from mfdopt.errors import InputError, SolverError
from mfdopt.models.friction import DeviceModel
from mfdopt.simulate.compile import (
    LRUCache,
    cache_dir,
    compile_functions,
    find_compiler,
    indexed_functions,
    mark_compiled,
    was_compiled,
)
from mfdopt.simulate.devices import engine_device_functions
from mfdopt.simulate.friction_step import select_clip
from mfdopt.simulate.inputs import EngineParameters, capacity_mask
from mfdopt.simulate.measures import accumulate, n_accumulators
from mfdopt.simulate.sensors import Sensors, measurement_matrices
from mfdopt.simulate.structure import Structure

__all__ = [
    "JIT_THRESHOLD",
    "ChunkKey",
    "Config",
    "ConfigKey",
    "StepKey",
    "call",
    "FLAT_MAX",
    "chunk_sizes",
    "configuration",
    "control_step",
    "device_functions",
    "discretize",
    "flat",
    "ParamLayout",
    "derived_chunk",
    "initial_function",
    "is_viscous",
    "law_chunk",
    "native_chunk",
    "measure_function",
    "sequence_period",
    "shape_key",
    "substep_function",
]

#: C compiler flags of the engine's generated code: -O1 as before, and two flags
#: that only let GCC inline CasADi's one-line helpers (``casadi_sq``,
#: ``casadi_fabs``, ``casadi_expm1``, ...). These are global functions of a
#: ``-fPIC`` library, so without the flags every use is a call through the PLT
#: (hundreds per sub-step: ``bench/step_cost.py``). No arithmetic changes: the
#: bench cases' histories were bit-identical with and without them.
NATIVE_FLAGS = ("-O1", "-fno-semantic-interposition", "-finline-small-functions")

#: jit="auto" compiles a configuration when its sub-step's instruction count
#: times the number of steps exceeds this (long runs only: compiling costs seconds)
JIT_THRESHOLD = 3e8


class StepKey(NamedTuple):
    """Cache key of a device model's step and initial-state Functions."""

    model: str


class ConfigKey(NamedTuple):
    """Cache key of one engine configuration (:class:`Config`): its shape only.

    ``shape`` hashes what is compiled in (:func:`shape_key`: the building,
    the layout, the device models and their count; ``":dense"`` appended on
    the dense path of :mod:`mfdopt.simulate.graph_dense`); the device parameters,
    capacities, limits, dashpot coefficients and gains are inputs and are
    not part of it.
    """

    shape: str
    h: float
    n_sub: int
    rate_limit: float
    channels: tuple
    jit: bool | str
    measures: bool


class ChunkKey(NamedTuple):
    """Cache key of a chunk Function: configuration, controller law, periods per call, kind."""

    config: ConfigKey
    law: str
    n_periods: int
    kind: str


#: device step Functions per model
STEPS = LRUCache(16)
#: compiled configurations (each holds its sub-step and period Functions)
CONFIGS = LRUCache(32)
#: chunk Functions with a symbolic law in the loop (and their batched and reverse forms)
CHUNKS = LRUCache(64)
#: reusable FunctionBuffers, keyed by id of the Function they hold (the entry
#: keeps the Function alive, so its id cannot be reused while cached)
BUFFERS = LRUCache(128)


def discretize(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """Exact first-order-hold discretisation of ``sdot = A s + B g``.

    Parameters
    ----------
    A : ndarray (N, N)
        Real, or complex for a complex-step derivative.
    B : ndarray (N, q)
    h : float [s]

    Returns
    -------
    Phi, G0, G1 : ndarray
        ``s[k+1] = Phi s[k] + G0 g[k] + G1 g[k+1]`` for ``g`` linear over the step.
    """
    N, q = B.shape
    dtype = np.result_type(A, B, float)
    Z = np.zeros((N + 2 * q, N + 2 * q), dtype=dtype)
    Z[:N, :N] = A * h
    Z[:N, N : N + q] = B * h
    Z[N : N + q, N + q :] = np.eye(q)
    E = _expm_remembered(Z)
    Phi = E[:N, :N]
    E12 = E[:N, N : N + q]
    E13 = E[:N, N + q :]
    return Phi, E12 - E13, E13


def _expm_remembered(Z: np.ndarray) -> np.ndarray:
    """``expm(Z)``, kept in the compile cache for real ``Z``: a later process of the same
    building and step reads it instead of importing scipy (most of a short run's set-up)."""
    import os
    import tempfile

    path = None
    if np.isrealobj(Z):
        key = hashlib.sha256(np.ascontiguousarray(Z).tobytes()
                             + repr(Z.shape).encode()).hexdigest()[:24]
        path = cache_dir() / "expm" / f"{key}.npy"
        try:
            E = np.load(path)
            if E.shape == Z.shape:
                return E
        except (OSError, ValueError):
            pass
    import scipy.linalg

    E = scipy.linalg.expm(Z)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npy")
            with os.fdopen(fd, "wb") as fh:
                np.save(fh, E)
            os.replace(tmp, path)  # atomic: a reader never sees half a file
        except OSError:
            pass  # an unwritable cache only costs the next process the solve
    return E


def device_functions(structure: Structure) -> list[tuple[ca.Function, ca.Function, DeviceModel]]:
    """``(step, init, model)`` per device group: velocity-mode step, initial state."""
    out = []
    for g in structure.groups:
        def build(name=g.model):
            return engine_device_functions(name)

        out.append(STEPS.get(StepKey(g.model), build))
    return out


def is_viscous(st: Structure) -> bool:
    """True when the structure has dashpot blocks (their coefficients change ``A``)."""
    return "viscous" in st.kinds


def shape_key(st: Structure) -> str:
    """Hash of what a configuration compiles in (see :class:`ConfigKey`).

    The building's matrices and heights, the stroke and location matrices,
    the block kinds, and the model and position of each model device. Not
    the device parameters, limits or dashpot coefficients.
    """
    b = st.building
    h = hashlib.sha1()
    for a in (b.M, b.K, b.C, b.heights, st.S, st.Lam):
        h.update(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes())
        h.update(b"|")
    h.update(",".join(st.kinds).encode())
    h.update(";".join(f"{g.model}:{list(g.index)}" for g in st.groups).encode())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class ParamLayout:
    """Layout of the parameter inputs ``Ps`` (sub-step) and ``Pm`` (sensors) of the graphs.

    ``Ps = [vec(theta) (np_max * mm); capacity (mm); actuation_max (mm);
    viscous_c (m); rho (4); vec(Phi) (N * N, viscous structures only)]`` and
    ``Pm = vec(Cy)`` (viscous structures only: the acceleration and force
    channels depend on the dashpots).
    """

    n: int
    m: int
    mm: int
    np_max: int
    ny: int
    viscous: bool

    @property
    def offsets(self) -> dict[str, tuple[int, int]]:
        """Start and end of each field in ``Ps``."""
        N = 2 * self.n
        sizes = [("theta", self.np_max * self.mm), ("capacity", self.mm),
                 ("actuation_max", self.mm), ("viscous_c", self.m), ("rho", 4),
                 ("phi", N * N if self.viscous else 0)]
        out, off = {}, 0
        for k, s in sizes:
            out[k] = (off, off + s)
            off += s
        return out

    @property
    def n_sub_params(self) -> int:
        """Size of ``Ps``."""
        return self.offsets["phi"][1]

    @property
    def n_meas_params(self) -> int:
        """Size of ``Pm``."""
        return self.ny * 2 * self.n if self.viscous else 0

    def pack(self, params: EngineParameters, rho: np.ndarray, Phi=None, Cy=None
             ) -> tuple[np.ndarray, np.ndarray]:
        """``(Ps, Pm)`` of one run (real or complex arrays)."""
        th = np.asarray(params.theta)
        parts = [th[: self.np_max].reshape(-1, order="F") if self.mm else np.zeros(0),
                 np.asarray(params.capacity, float), np.asarray(params.actuation_max),
                 np.asarray(params.viscous_c), np.asarray(rho, float)]
        if self.viscous:
            parts.append(np.asarray(Phi).reshape(-1, order="F"))
        Pm = np.asarray(Cy).reshape(-1, order="F") if self.viscous else np.zeros(0)
        return np.concatenate(parts), Pm


@dataclass(frozen=True, eq=False)
class Config:
    """Functions of one configuration, with the discretised building at its step ``h`` [s].

    ``Phi``, ``G0``, ``G1`` are those of the structure the configuration was
    built from (for a viscous structure they change with the dashpots and
    are recomputed per run). With ``jit`` the sub-step and period are
    compiled to C on first use (:attr:`substep`, :attr:`period`): a run with
    a symbolic law compiles its chunks with the sub-step inlined instead
    (:func:`native_chunk`) and never needs them.
    """

    h: float
    n_sub: int
    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    substep_sx: ca.Function
    measure0: ca.Function
    init: ca.Function
    n_x: int
    n_rec: int
    ny: int
    n_nl: int
    nd: int
    na: int
    layout: ParamLayout
    jit: bool
    key: ConfigKey
    lazy: dict = field(default_factory=dict, repr=False)

    def _build_period(self, sub: ca.Function, name: str) -> ca.Function:
        return _period(sub, self.measure0, self.n_x - 2 * self.n_nl - self.nd - self.na,
                       self.n_nl, self.layout, self.n_sub, self.n_x, self.ny, name)

    @property
    def period_source(self) -> ca.Function:
        """The period on the SX sub-step (MX around SX: C can be generated from it)."""
        if "period_source" not in self.lazy:
            self.lazy["period_source"] = self._build_period(self.substep_sx, "mfdopt_period")
        return self.lazy["period_source"]

    def _compiled(self) -> tuple[ca.Function, ca.Function]:
        if "compiled" not in self.lazy:
            src = self.period_source
            if self.jit:
                # one library: the sub-step and the whole period with it inlined
                (sub, per), ok = compile_functions([self.substep_sx, src], flags=NATIVE_FLAGS)
                self.lazy["compiled"] = (sub, per) if ok else (self.substep_sx, src)
            else:
                self.lazy["compiled"] = (self.substep_sx, src)
        return self.lazy["compiled"]

    @property
    def substep(self) -> ca.Function:
        """The sub-step: compiled C with ``jit`` (on first use), else the SX Function."""
        return self._compiled()[0]

    @property
    def period(self) -> ca.Function:
        """``N`` sub-steps with the command held, then the sensors (compiled with ``jit``)."""
        return self._compiled()[1]

    def period_ad(self) -> ca.Function:
        """The period Function with derivatives: through a C sub-step compiled with its
        forward and reverse derivatives (built on first use), or the SX one."""
        if not self.jit:
            return self.period
        if "period_ad" not in self.lazy:
            sx = self.substep_sx
            (sub, *_), ok = compile_functions([sx, sx.forward(1), sx.reverse(1)],
                                              flags=NATIVE_FLAGS)
            self.lazy["period_ad"] = self._build_period(sub if ok else sx, "mfdopt_period_ad")
        return self.lazy["period_ad"]

    def source(self) -> Config:
        """This configuration with :attr:`period` on the SX sub-step (for generating C)."""
        if "source" not in self.lazy:
            src = replace(self, jit=False, lazy={})
            src.lazy["compiled"] = (self.substep_sx, self.period_source)
            self.lazy["source"] = src
        return self.lazy["source"]


def _mat(a):
    return ca.DM(ca.sparsify(ca.DM(np.asarray(a, dtype=float))))


def substep_layout(st: Structure, h: float, measures: bool):
    """What both sub-step builders start from (this module's and :mod:`graph_dense`'s).

    Returns ``(Phi, G0, G1, steps, ns, nd, na, np_max, layout)``: the exact
    discretisation, the device steps per group, each group's state size per
    device, the device states, the measure accumulators, the largest
    parameter vector and the :class:`ParamLayout`.
    """
    Phi, G0, G1 = discretize(st.A, st.B, h)
    steps = device_functions(st)
    ns = [s[2].nz + s[2].nlatch for s in steps]
    nd = sum(ns[gi] * g.index.size for gi, g in enumerate(st.groups))
    na = n_accumulators(st.n, st.m) if measures else 0
    np_max = max([s[2].np for s in steps], default=0)
    lay = ParamLayout(st.n, st.m, st.n_nonlinear, np_max, 0, is_viscous(st))
    return Phi, G0, G1, steps, ns, nd, na, np_max, lay


def substep_function(st: Structure, h: float, rate_limit: float, measures: bool = True):
    """One sub-step of building and devices, ``sub(X, e, w, cmd, Ps) -> (X_next, rec)`` (SX, CSE).

    Parameters
    ----------
    st : Structure
    h : float [s]
        Sub-step.
    rate_limit : float [Pa/s]
        Largest rate of change of the applied actuation (``inf``: none).
    measures : bool
        Accumulate the response measures (:mod:`mfdopt.simulate.measures`).

    Returns
    -------
    sub : casadi.Function
        ``X = [s; D; F; u; A]`` (building state, device states, model device
        forces [N], applied actuation, measure accumulators), ``e`` (2n,) the
        load's contribution (:func:`mfdopt.simulate.loads.load_increments`),
        ``w = [p; ag]`` (n+1) the floor load [N] and ground acceleration
        [m/s^2] at the end of the sub-step, ``cmd`` the held commands, ``Ps``
        the parameters (:class:`ParamLayout`); ``rec = [s; F; u; a; d; d_dot]`` at
        the end of the sub-step (``a`` the absolute floor accelerations, ``d`` and
        ``d_dot`` the strokes and stroke rates of all device blocks: the loop
        computes them anyway, and recording them is cheaper than a product over
        the history afterwards).
    Phi, G0, G1 : ndarray
        :func:`discretize` at ``h`` of the structure as built.
    nd, na : int
        Sizes of ``D`` and ``A``.
    layout : ParamLayout (without ``ny``)
    """
    n, mm, m = st.n, st.n_nonlinear, st.m
    N = 2 * n
    Phi, G0, G1, steps, ns, nd, na, np_max, lay = substep_layout(st, h, measures)
    off = lay.offsets
    Ps = ca.SX.sym("Ps", lay.n_sub_params)

    def field(k):
        a, b = off[k]
        return Ps[a:b]

    theta = ca.reshape(field("theta"), np_max, mm) if mm else None
    cap, umax_in, vc, rho = field("capacity"), field("actuation_max"), field("viscous_c"), \
        field("rho")
    s = ca.SX.sym("s", N)
    D = ca.SX.sym("D", nd)
    F = ca.SX.sym("F", mm)
    u = ca.SX.sym("u", mm)
    Acc = ca.SX.sym("A", na)
    e = ca.SX.sym("e", N)
    w = ca.SX.sym("w", n + 1)
    cmd = ca.SX.sym("cmd", mm)
    X = ca.vertcat(s, D, F, u, Acc)
    PhiM = ca.reshape(field("phi"), N, N) if lay.viscous else _mat(Phi)

    if mm == 0:
        s1 = ca.mtimes(PhiM, s) + e
        Dn, fk, u1 = D, F, u
    else:
        Lam = st.lam_nl
        Snl = st.S[st.nonlinear]
        # selects, not fmin/fmax: inline in the generated C (a NaN command gives 0, as before)
        cmd_c = select_clip(cmd, 0, umax_in)
        if math.isinf(rate_limit):
            u1 = cmd_c
        else:
            du = rate_limit * h
            u1 = u + select_clip(cmd_c - u, -du, du)
        base = ca.mtimes(PhiM, s) + e + ca.mtimes(_mat(G0 @ Lam), F)
        G1L = G1 @ Lam
        Sx = _mat(Snl)
        x0 = ca.mtimes(Sx, s[:n])
        v0 = ca.mtimes(Sx, s[n:])
        xb = ca.mtimes(Sx, base[:n])
        vb = ca.mtimes(Sx, base[n:])
        Kx = _mat(Snl @ G1L[:n])
        Kv = _mat(Snl @ G1L[n:])
        thetas = {}  # by device (groups of two models may interleave)
        for gi, g in enumerate(st.groups):
            npg = steps[gi][2].np
            mask = capacity_mask(g.model)
            for j in g.index:
                # forces and stiffnesses scale with capacity, travels do not
                thetas[j] = theta[:npg, j] * (1 + (cap[j] - 1) * ca.DM(mask))

        def evaluate(x1, v1):
            d_next = []
            f_next = [None] * mm
            off_d = 0
            for gi, g in enumerate(st.groups):
                step = steps[gi][0]
                k = ns[gi]
                for j in g.index:
                    dj = D[off_d : off_d + k]
                    off_d += k
                    inp = ca.vertcat(x0[j], x1[j], v0[j], v1[j], u1[j], 0, 0, 0, h)
                    dn, out = step(dj, inp, thetas[j])
                    d_next.append(dn)
                    f_next[j] = out[0]
            return ca.vertcat(*d_next), ca.vertcat(*f_next)

        # P-E-C: predict the strokes with the forces held at F[k], evaluate the
        # devices there, correct the building with the new forces. (Extra corrector
        # passes and a final evaluation bought much less accuracy than halving the
        # step at the same cost, so the scheme has one pass.)
        Dn, fk = evaluate(xb + ca.mtimes(Kx, F), vb + ca.mtimes(Kv, F))
        s1 = base + ca.mtimes(_mat(G1L), fk)
    parts = [s1, Dn, fk, u1]
    b = st.building
    Sm = _mat(st.S)
    Pnl = np.zeros((m, mm))
    Pnl[st.nonlinear, np.arange(mm)] = 1.0
    x1, v1 = s1[:n], s1[n:]
    sr0, sr1 = ca.mtimes(Sm, s[n:]), ca.mtimes(Sm, v1)
    d1 = ca.mtimes(Sm, x1)
    f_all1 = ca.mtimes(_mat(Pnl), fk) + vc * sr1 if mm else vc * sr1
    # absolute floor accelerations, recorded (sparse constants here beat a dense
    # product in numpy after the run)
    Minv = st.Minv
    acc = (ca.mtimes(_mat(Minv), w[:n]) + ca.mtimes(_mat(Minv @ st.Lam), f_all1)
           - ca.mtimes(_mat(Minv @ b.K), x1) - ca.mtimes(_mat(Minv @ b.C), v1) + w[n])
    if measures:
        f_all0 = ca.mtimes(_mat(Pnl), F) + vc * sr0 if mm else vc * sr0
        dr = ca.mtimes(_mat(st.drift_matrix / b.heights[:, None]), x1)
        parts.append(accumulate(Acc, dr, acc, f_all1, d1, f_all0 * sr0,
                                f_all1 * sr1, rho, h))
    Xn = ca.vertcat(*parts)
    rec = ca.vertcat(s1, fk, u1, acc, d1, sr1)
    outs = ca.cse(ca.vertcat(Xn, rec))
    nx = X.size1()
    sub = ca.Function("mfdopt_substep", [X, e, w, cmd, Ps], [outs[:nx], outs[nx:]],
                      ["X", "e", "w", "cmd", "Ps"], ["X_next", "rec"])
    return sub, Phi, G0, G1, nd, na, lay


def initial_function(st: Structure, nd: int, na: int, lay: ParamLayout) -> ca.Function:
    """``init(s0, dir0, Ps) -> X0``: devices latched at their initial stroke, zero force.

    ``dir0`` (n_model_devices,) is the direction of the first motion (+-1).
    """
    n, mm = st.n, st.n_nonlinear
    s0 = ca.SX.sym("s0", 2 * n)
    d0 = ca.SX.sym("dir0", mm)
    Ps = ca.SX.sym("Ps", lay.n_sub_params)
    off = lay.offsets
    parts = [s0]
    if mm:
        theta = ca.reshape(Ps[off["theta"][0] : off["theta"][1]], lay.np_max, mm)
        cap = Ps[off["capacity"][0] : off["capacity"][1]]
        x_dev = ca.mtimes(_mat(st.S[st.nonlinear]), s0[:n])
        steps = device_functions(st)
        for gi, g in enumerate(st.groups):
            init, model = steps[gi][1], steps[gi][2]
            mask = ca.DM(capacity_mask(g.model))
            for j in g.index:
                th = theta[: model.np, j] * (1 + (cap[j] - 1) * mask)
                parts.append(init(x_dev[j], 0.0, d0[j], 0.0, th))
    parts += [ca.SX.zeros(2 * mm), ca.SX.zeros(na)]
    X0 = ca.vertcat(*parts)
    if X0.size1() != 2 * n + nd + 2 * mm + na:
        raise SolverError("initial state size does not match the sub-step state")
    return ca.Function("mfdopt_init", [s0, d0, Ps], [X0], ["s0", "dir0", "Ps"], ["X0"])


def measure_function(st: Structure, sensors: Sensors, nd: int, na: int = 0
                     ) -> tuple[ca.Function, int]:
    """``meas(X, p, ag, y_last, noise, drop, Pm) -> y`` (SX) and the number of channels.

    ``drop`` (0/1 per channel) holds the last delivered value ``y_last``;
    ``noise`` is added to the fresh samples. ``Pm`` is ``vec(Cy)`` for a
    viscous structure (the channels' dependence on the dashpots), else empty.
    """
    Cy, DyF, Dyp, Dyg = measurement_matrices(st, sensors)
    ny = Cy.shape[0]
    n, mm = st.n, st.n_nonlinear
    X = ca.SX.sym("X", 2 * n + nd + 2 * mm + na)
    p = ca.SX.sym("p", n)
    ag = ca.SX.sym("ag")
    y_last = ca.SX.sym("y_last", ny)
    noise = ca.SX.sym("noise", ny)
    drop = ca.SX.sym("drop", ny)
    viscous = is_viscous(st)
    Pm = ca.SX.sym("Pm", ny * 2 * n if viscous else 0)
    s = X[: 2 * n]
    F = X[2 * n + nd : 2 * n + nd + mm]
    CyM = ca.reshape(Pm, ny, 2 * n) if viscous else _mat(Cy)
    y = ca.mtimes(CyM, s) + ca.mtimes(_mat(Dyp), p) + ca.DM(Dyg) * ag
    if mm:
        y = y + ca.mtimes(_mat(DyF), F)
    y = drop * y_last + (1 - drop) * (y + noise)
    f = ca.Function("mfdopt_measure", [X, p, ag, y_last, noise, drop, Pm], [y])
    return f, ny


def _period(sub, meas, n2, mm, lay, n_sub, nx, ny, name, sequence: bool = False):
    """One control period: ``n_sub`` sub-steps, then the sensors.

    ``sequence=False``: the input ``cmd`` (mm,) is held over the sub-steps;
    ``sequence=True``: ``cmd`` is (mm, n_sub), one command per sub-step (the
    applied actuation of an actuator lag, :mod:`mfdopt.simulate.loop_law`).
    """
    n = n2 // 2
    acc = sub.mapaccum(f"{name}_acc", n_sub)
    X = ca.MX.sym("X", nx)
    E = ca.MX.sym("E", 2 * n, n_sub)
    W = ca.MX.sym("W", n + 1, n_sub)
    cmd = ca.MX.sym("cmd", mm, n_sub if sequence else 1)
    y_last = ca.MX.sym("y_last", ny)
    noise = ca.MX.sym("noise", ny)
    drop = ca.MX.sym("drop", ny)
    Ps = ca.MX.sym("Ps", lay.n_sub_params)
    Pm = ca.MX.sym("Pm", lay.n_meas_params)
    Xs, R = acc(X, E, W, cmd if sequence else ca.repmat(cmd, 1, n_sub),
                ca.repmat(Ps, 1, n_sub))
    X_end = Xs[:, -1]
    y = meas(X_end, W[:n, -1], W[n, -1], y_last, noise, drop, Pm)
    return ca.Function(
        name,
        [X, E, W, cmd, y_last, noise, drop, Ps, Pm],
        [X_end, y, R],
        ["X", "E", "W", "cmd", "y_last", "noise", "drop", "Ps", "Pm"],
        ["X_end", "y", "rec"],
    )


def sequence_period(cfg: Config, ad: bool = False) -> ca.Function:
    """The period Function with one command per sub-step (built on first use, kept in
    ``cfg.lazy``); ``ad=True`` through the SX sub-step (for derivatives)."""
    key = "period_seq_ad" if ad else "period_seq"
    if key not in cfg.lazy:
        sub = cfg.substep_sx if ad else cfg.substep
        cfg.lazy[key] = _period(sub, cfg.measure0, cfg.Phi.shape[0], cfg.n_nl, cfg.layout,
                                cfg.n_sub, cfg.n_x, cfg.ny, f"mfdopt_{key}", sequence=True)
    return cfg.lazy[key]


def _mark_key(key: ConfigKey) -> str:
    """What a compiled configuration is remembered by on disk: its key but the jit choice."""
    return repr(key._replace(jit=None))


def configuration(st: Structure, h: float, n_sub: int, *, rate_limit: float,
                  sensors: Sensors, jit: bool | str, n_steps: int,
                  measures: bool = True) -> Config:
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
    measures : bool
        Accumulate the response measures in the loop state.
    """
    from mfdopt.simulate import graph_dense as gd  # large structures (lazy: no cycle)

    dense = gd.use_dense(st)
    # the path is part of the key: the two never share compiled code
    key = ConfigKey(shape_key(st) + (":dense" if dense else ""), round(h, 15), n_sub,
                    rate_limit, sensors.channels, bool(jit) if jit != "auto" else "auto",
                    bool(measures))
    cached = CONFIGS.peek(key)
    if cached is not None:
        # "auto": a configuration first run briefly in the VM is compiled when a long run comes
        if cached.jit or jit != "auto" or find_compiler() is None:
            return cached
        if gd.instructions(cached.substep_sx) * n_steps <= JIT_THRESHOLD \
                and not was_compiled(_mark_key(key)):
            return cached
    build = gd.substep_dense if dense else substep_function
    sub, Phi, G0, G1, nd, na, lay = build(st, h, rate_limit, measures)
    # "auto": long runs, and every run of a configuration compiled before (its libraries are
    # on disk: loading them costs less than one run on the virtual machine)
    use_jit = jit is True or (
        jit == "auto" and find_compiler() is not None
        and (gd.instructions(sub) * n_steps > JIT_THRESHOLD or was_compiled(_mark_key(key)))
    )
    if use_jit and find_compiler() is None:
        warnings.warn("no C compiler ($CC, gcc or cc) found: the engine runs on CasADi's "
                      "virtual machine (slower, same results)", RuntimeWarning, stacklevel=3)
        use_jit = False
    meas, ny = (gd.measure_dense if dense else measure_function)(st, sensors, nd, na)
    lay = ParamLayout(lay.n, lay.m, lay.mm, lay.np_max, ny, lay.viscous)
    nx = sub.size1_in(0)
    n_rec = sub.size1_out(1)
    init = initial_function(st, nd, na, lay)
    cfg = Config(h, n_sub, Phi, G0, G1, sub, meas, init, nx, n_rec, ny,
                 st.n_nonlinear, nd, na, lay, use_jit, key)
    return CONFIGS.put(key, cfg)


def law_chunk(cfg: Config, law: ca.Function, law_key: str, nc: int, n_periods: int,
              kind: str = "full") -> ca.Function:
    """``n_periods`` control periods with the symbolic law in the loop, one Function.

    ``law`` is either a loop law of :func:`mfdopt.simulate.loop_law.loop_law`,
    ``law(y, c, g, u_applied, umax) -> (U, c_next, cmd, z)`` (``u_applied``
    read from the loop state, ``umax`` from ``Ps``; ``U`` held over the period
    or one column per sub-step), or a plain ``law(y, c, g) -> (commands,
    c_next)``. ``law_key`` identifies the law (a hash of its serialisation),
    ``nc`` is the size of its state ``c``. Inputs ``[X, y, c, E, W, noise,
    drop, Ps, Pm, g]``. ``kind="full"``: outputs ``[X_end, ys, c_end, rec, U]``
    (plain law) or ``[X_end, ys, c_end, rec, cmds, zs]`` (loop law: the
    issued commands and the internals per period); ``kind="lean"``:
    ``[X_end, y_end, c_end]`` only (batches of measures); ``kind="ad"``: the
    same through the SX sub-step, for derivatives.
    """
    key = ChunkKey(cfg.key, law_key, n_periods, kind)
    cached = CHUNKS.peek(key)
    if cached is not None:
        return cached
    if kind not in ("full", "lean", "ad"):
        raise ValueError("kind must be 'full', 'lean' or 'ad'")
    step = control_step(cfg, law, nc, kind)
    loop = law.n_in() == 5
    ny = cfg.ny
    n2 = cfg.Phi.shape[0]
    n = n2 // 2
    acc = step.mapaccum("mfdopt_ctrl_acc", n_periods, 3)
    X = ca.MX.sym("X", cfg.n_x)
    y = ca.MX.sym("y", ny)
    c = ca.MX.sym("c", nc)
    Ps = ca.MX.sym("Ps", cfg.layout.n_sub_params)
    Pm = ca.MX.sym("Pm", cfg.layout.n_meas_params)
    g = ca.MX.sym("g", law.size1_in(2))
    Ej = ca.MX.sym("E", n2, cfg.n_sub * n_periods)
    Wj = ca.MX.sym("W", n + 1, cfg.n_sub * n_periods)
    Nj = ca.MX.sym("N", ny, n_periods)
    Dj = ca.MX.sym("D", ny, n_periods)
    rep = [ca.repmat(a, 1, n_periods) for a in (Ps, Pm, g)]
    Xs, ys, cs, R, Us, Zs = acc(X, y, c, Ej, Wj, Nj, Dj, *rep)
    ins = [X, y, c, Ej, Wj, Nj, Dj, Ps, Pm, g]
    # only the final state leaves the Function: converting every period's state to
    # numpy would cost more than computing it
    if kind == "full":
        outs = [Xs[:, -1], ys, cs[:, -1], R, Us] + ([Zs] if loop else [])
        f = ca.Function("mfdopt_ctrl_chunk", ins, outs)
    else:
        f = ca.Function(f"mfdopt_ctrl_{kind}", ins, [Xs[:, -1], ys[:, -1], cs[:, -1]])
    return CHUNKS.put(key, f)


def control_step(cfg: Config, law: ca.Function, nc: int, kind: str = "full") -> ca.Function:
    """One control period with the law in the loop (the step of :func:`law_chunk`).

    ``step(X, y, c, E, W, noise, drop, Ps, Pm, g) -> (X1, y1, c1, rec, cmd, z)``
    for one period (``E``, ``W``, ``rec`` with one column per sub-step); ``z``
    is empty for a plain law. ``kind="ad"``: through the SX sub-step.
    """
    nx, ny, mm = cfg.n_x, cfg.ny, cfg.n_nl
    n2 = cfg.Phi.shape[0]
    n = n2 // 2
    X = ca.MX.sym("X", nx)
    y = ca.MX.sym("y", ny)
    c = ca.MX.sym("c", nc)
    E = ca.MX.sym("E", n2, cfg.n_sub)
    W = ca.MX.sym("W", n + 1, cfg.n_sub)
    noise = ca.MX.sym("noise", ny)
    drop = ca.MX.sym("drop", ny)
    Ps = ca.MX.sym("Ps", cfg.layout.n_sub_params)
    Pm = ca.MX.sym("Pm", cfg.layout.n_meas_params)
    g = ca.MX.sym("g", law.size1_in(2))
    loop = law.n_in() == 5
    if loop:
        u_off = n2 + cfg.nd + mm  # X = [s; D; F; u; A]
        a, b = cfg.layout.offsets["actuation_max"]
        U, c1, cmd, z = law(y, c, g, X[u_off : u_off + mm], Ps[a:b])
    else:
        U, c1 = law(y, c, g)
        cmd, z = U, ca.MX(0, 1)
    if U.size1() != mm:
        raise InputError(f"controller law returns {U.size1()} commands for {mm} devices")
    if U.size2() == 1:
        period = cfg.period_ad() if kind == "ad" else cfg.period
    else:
        period = sequence_period(cfg, ad=kind == "ad")
    X1, y1, rec = period(X, E, W, U, y, noise, drop, Ps, Pm)
    # dense outputs: the chunks' C loop (_loop_code) steps through them by their size
    # (a law may return structural zeros, e.g. ca.SX(m, 1))
    return ca.Function(
        "mfdopt_ctrl_step",
        [X, y, c, E, W, noise, drop, Ps, Pm, g],
        [ca.densify(v) for v in (X1, y1, c1, rec, cmd, z)],
    )


#: chunk sizes compiled together on a configuration's first run with a law (those of
#: :func:`chunk_sizes` by default): one C compilation serves every run length
NATIVE_SIZES = (100, 10, 1)

#: the compiled loop's period is one flat SX Function (law, sub-steps and sensors
#: inlined) when sub-steps per period times the sub-step's instructions are at most this;
#: else the period calls the sub-step (the generated C grows with the sub-steps inlined)
FLAT_MAX = 60_000


def _renamed(f: ca.Function, name: str) -> ca.Function:
    """``f`` under another name (several chunks share one library)."""
    ins = [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    return ca.Function(name, ins, f.call(ins), f.name_in(), f.name_out())


def _loop_code(step: ca.Function, J: int, full: bool, n_out: int, name: str) -> str:
    """C source of ``name``: a chunk of ``J`` periods that calls the exported ``step`` in a loop.

    Same signature and results as :func:`law_chunk` (``full``: outputs ``[X_end, ys, c_end,
    rec, cmds(, zs)]``, ``n_out`` of them; else ``[X_end, y_end, c_end]``). CasADi's
    ``mapaccum`` copies every period's state and records through each level of its call
    tree and work vector; here each period writes its measurements, records and commands
    straight into the caller's output arrays and the state goes back and forth between two
    buffers (a period never writes the buffer it reads).
    """
    sn = step.name()
    if not all(step.sparsity_in(i).is_dense() for i in range(step.n_in())) or not all(
            step.sparsity_out(i).is_dense() for i in range(step.n_out())):
        raise ValueError(f"{sn}: the chunk loop needs dense inputs and outputs")
    nx, ny, nc = (step.nnz_in(i) for i in range(3))
    se, sw_, sn_, sd = (step.nnz_in(i) for i in (3, 4, 5, 6))
    sr, su, sz = (step.nnz_out(i) for i in (3, 4, 5))
    rows_in = [step.size1_in(i) for i in range(10)]
    cols_in = [step.size2_in(i) * (J if i in (3, 4, 5, 6) else 1) for i in range(10)]
    if full:
        outs = [(nx, 1), (ny, J), (nc, 1), (step.size1_out(3), step.size2_out(3) * J),
                (step.size1_out(4), J), (step.size1_out(5), J)][:n_out]
    else:
        outs = [(nx, 1), (ny, 1), (nc, 1)]
    sp = "".join(f"static const casadi_int {name}_s{k}[3] = {{{r}, {c}, 1}};\n"
                 for k, (r, c) in enumerate(list(zip(rows_in, cols_in, strict=True)) + outs))
    cases_in = "".join(f"    case {i}: return {name}_s{i};\n" for i in range(10))
    cases_out = "".join(f"    case {i}: return {name}_s{10 + i};\n" for i in range(len(outs)))
    nw = step.sz_w() + 2 * (nx + ny + nc)
    n_o = len(outs)
    # full: y of period j is column j of the output (the next period reads it from there)
    y_next = (f"res[1] ? res[1] + j * {ny} : yb[j % 2]" if full
              else "(last && res[1]) ? res[1] : yb[j % 2]")
    rec = (f"""      sres[3] = res[3] ? res[3] + j * {sr} : 0;
      sres[4] = res[4] ? res[4] + j * {su} : 0;
      sres[5] = {"res[5] ? res[5] + j * " + str(sz) + " : 0" if n_out > 5 else "0"};
""" if full else "      sres[3] = 0; sres[4] = 0; sres[5] = 0;\n")
    return f"""
/* {name}: {J} periods of {sn} in a loop (mfdopt.simulate.graph._loop_code) */
{sp}
CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw,
                                casadi_real* w, int mem) {{
  const casadi_real** sarg = arg + 10;
  casadi_real** sres = res + {n_o};
  casadi_real* sw = w + {2 * (nx + ny + nc)};
  casadi_real *xb[2], *yb[2], *cb[2];
  const casadi_real *x = arg[0], *y = arg[1], *c = arg[2];
  casadi_int j;
  int last;
  xb[0] = w; xb[1] = w + {nx}; yb[0] = w + {2 * nx}; yb[1] = w + {2 * nx + ny};
  cb[0] = w + {2 * nx + 2 * ny}; cb[1] = w + {2 * nx + 2 * ny + nc};
  for (j = 0; j < {J}; ++j) {{
    last = j == {J - 1};
    {{
      casadi_real* xn = (last && res[0]) ? res[0] : xb[j % 2];
      casadi_real* yn = {y_next};
      casadi_real* cn = (last && res[2]) ? res[2] : cb[j % 2];
      sarg[0] = x; sarg[1] = y; sarg[2] = c;
      sarg[3] = arg[3] ? arg[3] + j * {se} : 0;
      sarg[4] = arg[4] ? arg[4] + j * {sw_} : 0;
      sarg[5] = arg[5] ? arg[5] + j * {sn_} : 0;
      sarg[6] = arg[6] ? arg[6] + j * {sd} : 0;
      sarg[7] = arg[7]; sarg[8] = arg[8]; sarg[9] = arg[9];
      sres[0] = xn; sres[1] = yn; sres[2] = cn;
{rec}      if ({sn}(sarg, sres, iw, sw, 0)) return 1;
      x = xn; y = yn; c = cn;
    }}
  }}
  return 0;
}}
CASADI_SYMBOL_EXPORT int {name}_checkout(void) {{ return 0; }}
CASADI_SYMBOL_EXPORT void {name}_release(int mem) {{ }}
CASADI_SYMBOL_EXPORT void {name}_incref(void) {{ }}
CASADI_SYMBOL_EXPORT void {name}_decref(void) {{ }}
CASADI_SYMBOL_EXPORT casadi_int {name}_n_in(void) {{ return 10; }}
CASADI_SYMBOL_EXPORT casadi_int {name}_n_out(void) {{ return {n_o}; }}
CASADI_SYMBOL_EXPORT const casadi_int* {name}_sparsity_in(casadi_int i) {{
  switch (i) {{
{cases_in}    default: return 0;
  }}
}}
CASADI_SYMBOL_EXPORT const casadi_int* {name}_sparsity_out(casadi_int i) {{
  switch (i) {{
{cases_out}    default: return 0;
  }}
}}
CASADI_SYMBOL_EXPORT int {name}_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                                     casadi_int* sz_w) {{
  if (sz_arg) *sz_arg = {10 + step.sz_arg()};
  if (sz_res) *sz_res = {n_o + step.sz_res()};
  if (sz_iw) *sz_iw = {step.sz_iw()};
  if (sz_w) *sz_w = {nw};
  return 0;
}}
"""


def native_chunk(cfg: Config, law: ca.Function, law_key: str, nc: int, n_periods: int,
                 kind: str = "full", sizes=NATIVE_SIZES, **options) -> ca.Function:
    """:func:`law_chunk` compiled to C as one Function, the sub-step and sensors inlined.

    With ``cfg.jit`` the chunk of ``n_periods`` and those of ``sizes`` and
    :data:`NATIVE_SIZES` that are not yet built are generated as C together (one library, one
    compilation; the period's code once) and cached under the kind
    ``"<kind>:native"``. The virtual machine then no longer runs between
    the sub-steps: inside a chunk the whole loop (law, sub-steps, sensors)
    is compiled code. The period is generated from :func:`control_step`
    (one flat SX Function up to :data:`FLAT_MAX`), and each chunk is a C loop
    over it (:func:`_loop_code`) that writes every period's outputs in place,
    instead of CasADi's ``mapaccum`` (same operations in the same order: the
    results are bit for bit those of :func:`law_chunk`). Without ``jit``, for
    ``kind="ad"`` (derivatives need the graph) or when C cannot be generated for the law, this is
    :func:`law_chunk` itself (CasADi generates C for a Python callback only
    as a stub, so such a law is found out by the failed compilation, which
    warns). Same inputs, outputs and results. Further keyword ``options`` go
    to :func:`law_chunk` unchanged (and into the cache key).
    """
    if not cfg.jit or kind not in ("full", "lean"):
        return law_chunk(cfg, law, law_key, nc, n_periods, kind, **options)
    tag = f"{kind}:native" + (f":{sorted(options.items())!r}" if options else "")
    key = ChunkKey(cfg.key, law_key, n_periods, tag)
    hit = CHUNKS.peek(key)
    if hit is not None:
        return hit
    want = sorted({int(n_periods), *(int(J) for J in sizes), *NATIVE_SIZES})
    want = [J for J in want
            if J == n_periods or ChunkKey(cfg.key, law_key, J, tag) not in CHUNKS]
    names = tuple(f"mfdopt_{kind}_chunk_{J}" for J in want)
    # the library of these chunks when an earlier process compiled it: loaded without
    # building the period's graph and generating its code again (a hash of the sources is
    # part of the key)
    index_key = repr(("chunks", _mark_key(cfg.key), law_key, tag, tuple(want), NATIVE_FLAGS))
    found = indexed_functions(index_key, names)
    if found is not None:
        for J, g in zip(want, found, strict=True):
            CHUNKS.put(ChunkKey(cfg.key, law_key, J, tag), g)
        return CHUNKS.peek(key)
    src = cfg.source()
    try:
        step = control_step(src, law, nc)
        # the loops call the period by its exported name: one name per configuration and
        # law, so that no other loaded library's period can stand in for it
        tag_step = hashlib.sha1(repr((_mark_key(cfg.key), law_key)).encode()).hexdigest()[:12]
        step_name = f"mfdopt_{kind}_step_{tag_step}"
        # (a dense sub-step, mfdopt.simulate.graph_dense, is never expanded: its code would
        # grow with the building again)
        if cfg.substep_sx.is_a("SXFunction") \
                and cfg.n_sub * cfg.substep_sx.n_instructions() <= FLAT_MAX:
            # one SX Function per period (law, sub-steps and sensors inlined): no calls and
            # copies between them (tall bench case, chunk of 100 periods, cache-warm:
            # 0.95 ms with CasADi's mapaccum, 0.79 ms this way)
            try:
                step = step.expand(step_name, {})
            except RuntimeError:  # a law that has no SX form (e.g. a callback)
                step = _renamed(step, step_name)
        else:
            step = _renamed(step, step_name)
        n_out = 6 if law.n_in() == 5 else 5
        code = "".join(_loop_code(step, J, kind == "full", n_out, nm)
                       for J, nm in zip(want, names, strict=True))
        compiled, ok = compile_functions([step], flags=NATIVE_FLAGS, extra_code=code,
                                         extra_names=names, index_key=index_key)
        compiled = compiled[1:]
    except RuntimeError as exc:  # a law CasADi generates no C for (e.g. a callback)
        warnings.warn(f"controller law {law.name()!r}: no C code for the compiled loop "
                      f"({str(exc).splitlines()[0][:120]}); its chunks run through the "
                      "virtual machine", RuntimeWarning, stacklevel=2)
        ok = False
    if not ok:  # remembered for every size: one failed attempt per law and configuration
        compiled = [law_chunk(cfg, law, law_key, nc, J, kind, **options) for J in want]
    else:
        mark_compiled(_mark_key(cfg.key))
    for J, g in zip(want, compiled, strict=True):
        CHUNKS.put(ChunkKey(cfg.key, law_key, J, tag), g)
    return CHUNKS.peek(key)


def derived_chunk(base: ca.Function, key: ChunkKey, what: str, build) -> ca.Function:
    """A Function derived from a chunk (its reverse, forward or batched form), cached."""
    return CHUNKS.get(ChunkKey(key.config, key.law, key.n_periods, f"{key.kind}:{what}"), build)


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

