"""Tangents of the engine inputs a gradient is taken for, and the dashpot rows.

Used by :mod:`mfdopt.simulate.gradients`: per input, its direction in the
compiled loop's parameter vectors (``Ps``, ``Pm``, ``g``) and in the load
increments ``E``. Dashpot coefficients also move the discretisation; forward
mode takes their tangents by a complex step, reverse mode the part through
``Phi`` and ``E`` from one real Fréchet derivative per seed
(:func:`dashpot_rows`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

from mfdopt.errors import InputError
from mfdopt.simulate.graph import discretize
from mfdopt.simulate.inputs import parse_name
from mfdopt.simulate.loads import load_increments
from mfdopt.simulate.sensors import measurement_matrices
from mfdopt.simulate.structure import with_viscous_coefficients

__all__ = ["augmented", "dashpot_rows", "first_order_hold", "input_tangents"]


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
    return math.ceil(h / excitation.dt - 1e-9) <= 1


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


def dashpot_rows(r, tans, lamPs, lamE) -> np.ndarray:
    """The Jacobian columns of the dashpot coefficients through ``Phi`` and ``E``.

    With ``F = expm(Z)`` (:func:`augmented`), ``Phi = F11``, ``G0 = F12 - F13``,
    ``G1 = F13`` and ``E = G0 P0^T + G1 P1^T`` (``P0``, ``P1`` the floor loads at the
    start and end of each step), a seed's row is ``<dF, W>`` with ``W11 = lamPhi``,
    ``W12 = lamE P0``, ``W13 = lamE (P1 - P0)``. The Fréchet derivative ``dF = L(Z,
    dZ)`` satisfies ``<L(Z, dZ), W> = <dZ, L(Z^T, W)>``, and ``dZ11 = h dA``: one
    Fréchet derivative per seed (:func:`scipy.linalg.expm_frechet`, real) serves
    every coefficient, where the complex step takes a complex ``expm`` per coefficient.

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
    Zt = augmented(st.A, st.B, r.h).T
    P0, P1 = r.p[:-1], r.p[1:]
    out = np.zeros((q, len(tans)))
    with threadpool_limits(limits=1, user_api="blas"):
        for s in range(q):
            W = np.zeros_like(Zt)
            W[:N, :N] = lamPs[a:b, s].reshape(N, N, order="F")
            W0 = lamE[:, :, s] @ P0
            W[:N, N : N + nq] = W0
            W[:N, N + nq :] = lamE[:, :, s] @ P1 - W0
            M = scipy.linalg.expm_frechet(Zt, W, compute_expm=False)[:N, :N]
            out[s, cols] = r.h * np.tensordot(dA, M, axes=([1, 2], [0, 1]))
    return out
