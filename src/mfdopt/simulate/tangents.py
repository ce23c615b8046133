"""Tangents of the engine inputs a gradient is taken for, and the dashpot rows.

Used by :mod:`mfdopt.simulate.gradients`: per input, its direction in the
compiled loop's parameter vectors (``Ps``, ``Pm``, ``g``) and in the load
increments ``E``. Dashpot coefficients also move the discretisation; forward
mode takes their tangents by a complex step, reverse mode the part through
``Phi`` and ``E`` from one real Fréchet derivative per seed
(:func:`dashpot_rows`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

from mfdopt.errors import InputError
from mfdopt.simulate.graph import discretize
from mfdopt.simulate.inputs import parse_name
from mfdopt.simulate.loads import MAX_SAMPLES_PER_STEP, load_increments, samples_per_step
from mfdopt.simulate.sensors import measurement_matrices
from mfdopt.simulate.structure import with_viscous_coefficients

#: steps per block of the sub-sampled load adjoint in :func:`dashpot_rows`
_COLUMNS = 256

__all__ = ["augmented", "dashpot_rows", "first_order_hold", "frechet_ready", "input_tangents",
           "sub_samples"]


def input_tangents(eng, r, exc, wrt, adjoint_dashpots: bool = False) -> list[dict]:
    """Per parameter: its tangent in ``Ps``, ``Pm``, ``g`` and ``E`` (None when zero).

    ``adjoint_dashpots``: a dashpot coefficient gets, instead of its tangents
    of ``Phi`` (in ``Ps``) and ``E``, ``"dA"``: the derivative of ``A``
    (:func:`dashpot_rows` takes the discretisation's part from the adjoints).
    """
    # one BLAS thread: the complex matrix exponentials of the dashpot tangents are small,
    # and two OpenBLAS threads made them several times slower on a loaded 2-core machine
    # (bench/design.py --blas-check)
    with threadpool_limits(limits=1, user_api="blas"):
        return _tangents_serial(eng, r, exc, wrt, adjoint_dashpots)


def _tangents_serial(eng, r, exc, wrt, adjoint_dashpots: bool) -> list[dict]:
    lay = r.cfg.layout
    off = lay.offsets
    out = []
    Cy0 = None
    for name in wrt:
        field, j, k = parse_name(name, eng.structure, r.params)
        t = {"Ps": np.zeros(lay.n_sub_params), "Pm": np.zeros(lay.n_meas_params),
             "g": np.zeros(r.g.size), "E": None}
        if field == "theta":
            t["Ps"][off["theta"][0] + j * lay.np_max + k] = 1.0
        elif field == "gains":
            t["g"][j] = 1.0
        elif field in ("capacity", "actuation_max"):
            t["Ps"][off[field][0] + j] = 1.0
        else:  # viscous_c: Phi, Cy and E move with it
            if not lay.viscous:
                raise InputError(f"parameter {name!r}: the structure has no dashpot blocks")
            t["Ps"][off["viscous_c"][0] + j] = 1.0
            vc = np.asarray(r.params.viscous_c, dtype=float)
            # A and Cy are linear in the coefficients: a unit difference is exact
            vc1 = vc.copy()
            vc1[j] += 1.0
            st1 = with_viscous_coefficients(r.st, vc1)
            if adjoint_dashpots:
                t["dA"] = st1.A - r.st.A
            else:
                d = 1e-30 * max(1.0, abs(vc[j]))
                vcc = vc.astype(complex)
                vcc[j] += 1j * d
                stc = with_viscous_coefficients(r.st, vcc)
                Phi, G0, G1 = discretize(stc.A, stc.B, r.h)
                a, b = off["phi"]
                t["Ps"][a:b] = (Phi.imag / d).reshape(-1, order="F")
                _, _, _, Ec = load_increments(stc, exc, r.h, r.K, Phi, G0, G1)
                t["E"] = np.asfortranarray(np.asarray(Ec).imag / d)
            if Cy0 is None:
                Cy0 = measurement_matrices(r.st, eng.sensors)[0]
            Cy1 = measurement_matrices(st1, eng.sensors)[0]
            t["Pm"] = (Cy1 - Cy0).reshape(-1, order="F")
        out.append(t)
    return out


def first_order_hold(excitation, h: float) -> bool:
    """True when :func:`~mfdopt.simulate.loads.load_increments` gives ``E = G0 p[:-1]^T +
    G1 p[1:]^T`` (the load sampled no finer than ``h``: its rule, ``ceil(h / dt) <= 1``)."""
    return sub_samples(excitation, h) <= 1


def sub_samples(excitation, h: float) -> int:
    """Load samples per step ``h`` as :func:`~mfdopt.simulate.loads.load_increments` counts
    them (:func:`~mfdopt.simulate.loads.samples_per_step`)."""
    return samples_per_step(excitation, h)


def frechet_ready(excitation, h: float) -> bool:
    """True when :func:`dashpot_rows` covers the load increments of ``excitation``: sampled
    no finer than ``h``, or first-order hold over at most
    :data:`~mfdopt.simulate.loads.MAX_SAMPLES_PER_STEP` samples per step."""
    return sub_samples(excitation, h) <= MAX_SAMPLES_PER_STEP


def augmented(A: np.ndarray, B: np.ndarray, h: float) -> np.ndarray:
    """The matrix whose exponential :func:`~mfdopt.simulate.graph.discretize` takes:
    ``expm(Z) = [[Phi, G0 + G1, G1], [0, I, I], [0, 0, I]]`` (tests/test_gradient_cost.py
    checks it against ``discretize``)."""
    N, q = B.shape
    Z = np.zeros((N + 2 * q, N + 2 * q))
    Z[:N, :N] = A * h
    Z[:N, N : N + q] = B * h
    Z[N : N + q, N + q :] = np.eye(q)
    return Z


def dashpot_rows(r, tans, lamPs, lamE, excitation=None) -> np.ndarray:
    """The Jacobian columns of the dashpot coefficients through ``Phi`` and ``E``.

    With ``F = expm(Z)`` (:func:`augmented`), ``Phi = F11``, ``G0 = F12 - F13``,
    ``G1 = F13`` and ``E = G0 P0^T + G1 P1^T`` (``P0``, ``P1`` the floor loads at the
    start and end of each step), a seed's row is ``<dF, W>`` with ``W11 = lamPhi``,
    ``W12 = lamE P0``, ``W13 = lamE (P1 - P0)``. The Fréchet derivative ``dF = L(Z,
    dZ)`` satisfies ``<L(Z, dZ), W> = <dZ, L(Z^T, W)>``, and ``dZ11 = h dA``: one
    Fréchet derivative per seed (:func:`scipy.linalg.expm_frechet`, real) serves
    every coefficient, where the complex step takes a complex ``expm`` per coefficient.

    A load sampled ``q > 1`` times per step (``excitation`` given) enters through
    the sub-step recursion of :func:`~mfdopt.simulate.loads.load_increments`,
    ``E_i = Phi_f E_(i-1) + G0_f P_(i-1) + G1_f P_i`` (``i = 1..q``, ``E = E_q``),
    whose adjoint ``L_q = lamE``, ``L_(i-1) = Phi_f^T L_i`` gives ``W11 = sum_i L_i
    E_(i-1)^T``, ``W12 = sum_i L_i P_(i-1)^T``, ``W13 = sum_i L_i (P_i - P_(i-1))^T``
    for a second Fréchet derivative at ``h / q``.

    Returns
    -------
    ndarray (q, n_wrt)
        Zero in the columns without ``"dA"``.
    """
    st = r.st
    N, nq = st.B.shape
    a, b = r.cfg.layout.offsets["phi"]
    q = lamPs.shape[1]
    cols = [i for i, t in enumerate(tans) if "dA" in t]
    dA = np.stack([tans[i]["dA"] for i in cols])
    nsub = 1 if excitation is None else sub_samples(excitation, r.h)
    if nsub > MAX_SAMPLES_PER_STEP:
        raise ValueError("dashpot_rows: the load is averaged onto blocks (use the complex step)")
    Zt = augmented(st.A, st.B, r.h).T
    out = np.zeros((q, len(tans)))
    with threadpool_limits(limits=1, user_api="blas"):
        for s in range(q):
            W = np.zeros_like(Zt)
            W[:N, :N] = lamPs[a:b, s].reshape(N, N, order="F")
            if nsub == 1:
                W0 = lamE[:, :, s] @ r.p[:-1]
                W[:N, N : N + nq] = W0
                W[:N, N + nq :] = lamE[:, :, s] @ r.p[1:] - W0
            M = scipy.linalg.expm_frechet(Zt, W, compute_expm=False)[:N, :N]
            out[s, cols] = r.h * np.tensordot(dA, M, axes=([1, 2], [0, 1]))
        if nsub > 1:
            hf = r.h / nsub
            Zf = augmented(st.A, st.B, hf)
            Ff = scipy.linalg.expm(Zf)
            Phi_f, G1f = Ff[:N, :N], Ff[:N, N + nq :]
            G0f = Ff[:N, N : N + nq] - G1f
            for s in range(q):
                Wf = np.zeros_like(Zf)
                for c0 in range(0, r.K, _COLUMNS):  # blocks of steps: memory stays bounded
                    t0 = np.arange(c0, min(c0 + _COLUMNS, r.K)) * r.h
                    P = [st.floor_load(*excitation.sample(t0 + i * hf, st.n), t0.size).T
                         for i in range(nsub + 1)]  # (n, steps): the sub-step loads
                    Ls = [lamE[:, c0 : c0 + t0.size, s]]
                    for _ in range(nsub - 1):
                        Ls.append(Phi_f.T @ Ls[-1])
                    Ls.reverse()  # Ls[i - 1] = L_i
                    E = np.zeros((N, t0.size))
                    for i in range(1, nsub + 1):
                        L = Ls[i - 1]
                        Wf[:N, :N] += L @ E.T
                        Wf[:N, N : N + nq] += L @ P[i - 1].T
                        Wf[:N, N + nq :] += L @ (P[i] - P[i - 1]).T
                        E = Phi_f @ E + G0f @ P[i - 1] + G1f @ P[i]
                Mf = scipy.linalg.expm_frechet(Zf.T, Wf, compute_expm=False)[:N, :N]
                out[s, cols] += hf * np.tensordot(dA, Mf, axes=([1, 2], [0, 1]))
    return out
