"""Sub-step and sensor graphs of large structures: dense products, one mapped device step.

The sub-step of :func:`mfdopt.simulate.graph.substep_function` is one SX
Function: every product with a constant matrix (``Phi``, ``G0 Lam``,
``G1 Lam``, ``M^-1 K``, ...) is unrolled into one scalar instruction per
matrix entry and every device is inlined on its own. That is the fastest code
for small buildings, but its size grows with the square of the stories, and
so do C generation, compilation (minutes beyond 100 stories) and memory.

Here the same sub-step, with the same signature, inputs, outputs and
operations, is an MX graph whose size does not depend on the building:

* each product with a building matrix is one MX ``mtimes`` with the matrix a
  constant of the graph (a static array in the generated C, multiplied in one
  loop; for a structure with dashpots ``Phi`` is read from ``Ps`` as on the
  SX path);
* the devices of one model are one SX Function of a single device (its
  step, with the capacity scaling of its parameters and the step's constant
  inputs folded in) mapped over the group's devices (``Function.map``: one
  loop in the generated C);
* the rest (command clipping, rate limit, accelerations, measure
  accumulators) are vector operations.

:func:`mfdopt.simulate.graph.configuration` takes this path for structures
of at least :data:`DENSE_MIN_STORIES` stories (:func:`use_dense`); the
choice is part of the configuration's key, so the two paths never share
compiled code. Derivatives work on both (MX graphs have forward and reverse
modes; where a caller expands a period to SX, the expansion is the SX
path's size again, see :func:`instructions`).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from mfdopt.simulate.friction_step import select_clip
from mfdopt.simulate.inputs import capacity_mask
from mfdopt.simulate.measures import accumulate
from mfdopt.simulate.sensors import Sensors, measurement_matrices
from mfdopt.simulate.structure import Structure

__all__ = ["DENSE_MIN_STORIES", "instructions", "measure_dense", "substep_dense", "use_dense"]

#: structures with at least this many stories get the dense sub-step (bench/building_scale.py:
#: below it the unrolled SX sub-step compiles in seconds and runs faster)
DENSE_MIN_STORIES = 40

#: attribute of a dense sub-step Function holding its scalar operations per call
_COST = "mfdopt_cost"


def use_dense(st: Structure) -> bool:
    """True when ``st`` gets the dense sub-step (:data:`DENSE_MIN_STORIES` stories or more)."""
    return st.n >= DENSE_MIN_STORIES


def instructions(f: ca.Function) -> int:
    """Scalar operations of one call of a sub-step Function, either path.

    The SX sub-step's instruction count; for a dense one, the entries of its
    matrices plus its devices' instructions (what the SX path would unroll,
    for :data:`mfdopt.simulate.graph.JIT_THRESHOLD` and
    :data:`mfdopt.simulate.graph.FLAT_MAX`). Another MX Function counts as
    unbounded, so that no caller expands it to SX.
    """
    if f.is_a("SXFunction"):
        return int(f.n_instructions())
    return int(getattr(f, _COST, 2**62))


#: a constant matrix with at least this share of nonzero entries is multiplied as dense
DENSE_SHARE = 0.5


def _mat(a: np.ndarray) -> ca.DM:
    """A constant of the graph, its exact zeros dropped (as on the SX path)."""
    return ca.sparsify(ca.DM(np.asarray(a, dtype=float)))


def _times(a: np.ndarray, x: ca.MX) -> ca.MX:
    """``a @ x`` for a constant matrix ``a`` and a vector ``x``: one product in the C.

    A mostly dense ``a`` gets one empty column more (and ``x`` a zero): CasADi
    then generates its sparse product, a loop down each column of ``a`` that
    adds it to the result (no chain of dependent additions), where its dense
    product accumulates each entry of the result in turn (4 to 5 times slower
    at 400 states: ``bench/building_scale.py``). Both sum each entry's terms in
    the column order of the SX path. A sparse ``a`` is multiplied over its
    nonzeros.
    """
    a = np.asarray(a, dtype=float)
    r, c = a.shape
    if not a.size or np.count_nonzero(a) < DENSE_SHARE * a.size:
        return ca.mtimes(_mat(a), x)
    sp = ca.Sparsity(r, c + 1, [*range(0, r * c + 1, r), r * c], [*range(r)] * c)
    return ca.mtimes(ca.DM(sp, a.reshape(-1, order="F")), ca.vertcat(x, 0))


def _device(step: ca.Function, model: str, k: int, npg: int, h: float) -> ca.Function:
    """One device of a group: ``dev(D, q, theta, cap) -> (D_next, force)``.

    ``q = [x0, x1, v0, v1, u]`` (stroke and stroke rate at both ends of the
    sub-step [m, m/s], the applied actuation); the step's other inputs are
    the constants of velocity mode and ``h`` [s]; forces and stiffnesses of
    ``theta`` scale with the capacity ``cap`` [-], travels do not.
    """
    D = ca.SX.sym("D", k)
    q = ca.SX.sym("q", 5)
    th = ca.SX.sym("theta", npg)
    cap = ca.SX.sym("cap")
    scaled = th * (1 + (cap - 1) * ca.DM(capacity_mask(model)))
    dn, out = step(D, ca.vertcat(q, 0, 0, 0, h), scaled)
    name = "".join(c if c.isalnum() else "_" for c in model)  # a C identifier
    return ca.Function(f"mfdopt_device_{name}", [D, q, th, cap], [dn, out[0]])


def substep_dense(st: Structure, h: float, rate_limit: float, measures: bool = True):
    """The dense form of :func:`mfdopt.simulate.graph.substep_function` (same returns).

    Parameters
    ----------
    st : Structure
    h : float [s]
        Sub-step.
    rate_limit : float [Pa/s]
        Largest rate of change of the applied actuation (``inf``: none).
    measures : bool
        Accumulate the response measures.

    Returns
    -------
    sub, Phi, G0, G1, nd, na, layout
        As :func:`mfdopt.simulate.graph.substep_function`; ``sub`` is an MX
        Function with the same inputs and outputs.
    """
    # graph imports this module lazily (its dispatch points): no import cycle
    from mfdopt.simulate.graph import substep_layout

    n, mm, m = st.n, st.n_nonlinear, st.m
    N = 2 * n
    Phi, G0, G1, steps, ns, nd, na, np_max, lay = substep_layout(st, h, measures)
    off = lay.offsets
    Ps = ca.MX.sym("Ps", lay.n_sub_params)

    def field(k):
        a, b = off[k]
        return Ps[a:b]

    cap, umax_in, vc, rho = (field(k) for k in ("capacity", "actuation_max", "viscous_c", "rho"))
    X = ca.MX.sym("X", N + nd + 2 * mm + na)
    e = ca.MX.sym("e", N)
    w = ca.MX.sym("w", n + 1)
    cmd = ca.MX.sym("cmd", mm)
    s, D = X[:N], X[N : N + nd]
    F, u = X[N + nd : N + nd + mm], X[N + nd + mm : N + nd + 2 * mm]
    Acc = X[N + nd + 2 * mm :]
    # a dashpot structure's Phi is an input (column-major in Ps, as on the SX path)
    phi_s = ca.mtimes(ca.reshape(field("phi"), N, N), s) if lay.viscous else _times(Phi, s)
    # what the SX path unrolls: the matrices' entries, the devices, O(n) vector operations
    cost = (N * N if lay.viscous else int(np.count_nonzero(Phi))) + 40 * (n + m)

    if mm == 0:
        s1 = phi_s + e
        Dn, fk, u1 = D, F, u
    else:
        theta = ca.reshape(field("theta"), np_max, mm)
        cmd_c = select_clip(cmd, 0, umax_in)
        if math.isinf(rate_limit):
            u1 = cmd_c
        else:
            du = rate_limit * h
            u1 = u + select_clip(cmd_c - u, -du, du)
        G0L = G0 @ st.lam_nl
        G1L = G1 @ st.lam_nl
        Snl = st.S[st.nonlinear]
        base = phi_s + e + _times(G0L, F)
        # strokes and rates at the start, and predicted with the forces held at F[k]
        Sx = np.kron(np.eye(2), Snl)
        q0 = _times(Sx, s)
        KF = np.vstack([Snl @ G1L[:n], Snl @ G1L[n:]])
        q1 = _times(Sx, base) + _times(KF, F)
        forces, states, order = [], [], []
        off_d = 0
        for gi, g in enumerate(st.groups):
            step, _, model = steps[gi]
            k, ng, idx = ns[gi], g.index.size, [int(j) for j in g.index]
            one = _device(step, g.model, k, model.np, h)
            dev = one.map(ng)
            cost += ng * int(one.n_instructions())
            Q = ca.vertcat(q0[:mm][idx].T, q1[:mm][idx].T, q0[mm:][idx].T, q1[mm:][idx].T,
                           u1[idx].T)
            dn, fg = dev(ca.reshape(D[off_d : off_d + k * ng], k, ng), Q,
                         theta[: model.np, idx], cap[idx].T)
            off_d += k * ng
            forces.append(fg.T)
            states.append(ca.vec(dn))
            order += idx
        Dn, fk = ca.vertcat(*states), ca.vertcat(*forces)
        if order != list(range(mm)):  # back to the order of the model devices
            fk = fk[[int(i) for i in np.argsort(order)]]
        # P-E-C, as on the SX path: predict, evaluate the devices, correct the building
        s1 = base + _times(G1L, fk)
        cost += sum(int(np.count_nonzero(a)) for a in (G0L, G1L, KF))
    b = st.building
    Pnl = np.zeros((m, mm))
    Pnl[st.nonlinear, np.arange(mm)] = 1.0
    x1, v1 = s1[:n], s1[n:]
    sr0, sr1 = _times(st.S, s[n:]), _times(st.S, v1)
    d1 = _times(st.S, x1)
    f_all1 = _times(Pnl, fk) + vc * sr1 if mm else vc * sr1
    Minv = st.Minv
    acc = (_times(Minv, w[:n]) + _times(Minv @ st.Lam, f_all1) - _times(Minv @ b.K, x1)
           - _times(Minv @ b.C, v1) + w[n])
    cost += sum(int(np.count_nonzero(a)) for a in (Minv, Minv @ b.K, Minv @ b.C))
    parts = [s1, Dn, fk, u1]
    if measures:
        f_all0 = _times(Pnl, F) + vc * sr0 if mm else vc * sr0
        dr = _times(st.drift_matrix / b.heights[:, None], x1)
        parts.append(accumulate(Acc, dr, acc, f_all1, d1, f_all0 * sr0, f_all1 * sr1, rho, h))
    sub = ca.Function("mfdopt_substep", [X, e, w, cmd, Ps],
                      [ca.vertcat(*parts), ca.vertcat(s1, fk, u1, acc, d1, sr1)],
                      ["X", "e", "w", "cmd", "Ps"], ["X_next", "rec"])
    setattr(sub, _COST, cost)
    return sub, Phi, G0, G1, nd, na, lay


def measure_dense(st: Structure, sensors: Sensors, nd: int, na: int = 0
                  ) -> tuple[ca.Function, int]:
    """The dense form of :func:`mfdopt.simulate.graph.measure_function` (same returns, MX)."""
    from mfdopt.simulate.graph import is_viscous

    Cy, DyF, Dyp, Dyg = measurement_matrices(st, sensors)
    ny = Cy.shape[0]
    n, mm = st.n, st.n_nonlinear
    X = ca.MX.sym("X", 2 * n + nd + 2 * mm + na)
    p = ca.MX.sym("p", n)
    ag = ca.MX.sym("ag")
    y_last = ca.MX.sym("y_last", ny)
    noise = ca.MX.sym("noise", ny)
    drop = ca.MX.sym("drop", ny)
    viscous = is_viscous(st)
    Pm = ca.MX.sym("Pm", ny * 2 * n if viscous else 0)
    s = X[: 2 * n]
    y = ca.mtimes(ca.reshape(Pm, ny, 2 * n), s) if viscous else _times(Cy, s)
    y = y + _times(Dyp, p) + ca.DM(Dyg) * ag
    if mm:
        y = y + _times(DyF, X[2 * n + nd : 2 * n + nd + mm])
    y = drop * y_last + (1 - drop) * (y + noise)
    return ca.Function("mfdopt_measure", [X, p, ag, y_last, noise, drop, Pm], [y]), ny
