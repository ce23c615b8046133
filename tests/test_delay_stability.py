"""Delay stability: generator discretisation + Newton against closed forms and root searches."""

from __future__ import annotations

import numpy as np
import pytest

from mfdopt.control.delay_stability import (
    DelaySystem,
    _generator,
    delay_stability,
    generator_matrix,
    history_basis,
    modal_truncation,
    refine_eigenvalues,
    rightmost_eigenvalues,
    sdof_delay_system,
    state_feedback_delay_system,
)
from mfdopt.errors import InputError

M, C = 2.0, 0.4
W0 = 2 * np.pi * 1.5
K = M * W0**2


def _crossings(g: float):
    """Frequencies and smallest delays where m s^2 + c s + k - g e^{-s tau} has a root s = i w.

    |k - m w^2 + i c w| = g  ->  m^2 w^4 + (c^2 - 2 m k) w^2 + k^2 - g^2 = 0,
    and e^{-i w tau} = (k - m w^2 + i c w) / g fixes tau.
    """
    a, b, c0 = M**2, C**2 - 2 * M * K, K**2 - g**2
    disc = np.sqrt(b * b - 4 * a * c0)
    out = []
    for w2 in ((-b + disc) / (2 * a), (-b - disc) / (2 * a)):
        if w2 > 0:
            w = np.sqrt(w2)
            z = (K - M * w2 + 1j * C * w) / g
            tau = np.mod(-np.angle(z), 2 * np.pi) / w
            out.append((w, tau))
    return out


def test_single_delay_stability_boundary_matches_closed_form_crossing():
    g = 0.3 * K  # < k: stable without delay; destabilising when the delay turns it into -damping
    w, tau_c = min(_crossings(g), key=lambda p: p[1])
    below = delay_stability(sdof_delay_system(M, C, K, tau_c * 0.97, [0.0, g]))
    above = delay_stability(sdof_delay_system(M, C, K, tau_c * 1.03, [0.0, g]))
    at = delay_stability(sdof_delay_system(M, C, K, tau_c, [0.0, g]))
    assert below.stable and below.success
    assert not above.stable and above.status == "unstable"
    assert abs(at.abscissa) < 1e-8
    top = at.roots[np.argmax(at.roots.real)]
    assert abs(abs(top.imag) - w) < 1e-7 * w
    # at tau = 0 the loop only softens the spring (k - g > 0): stable
    assert delay_stability(sdof_delay_system(M, C, K, tau_c, [g, 0.0])).stable


def _quasi_polynomial(s, tau, gains):
    """m s^2 + c s + k - sum_i g_i e^{-i tau s} and its derivative (vectorised)."""
    s = np.asarray(s, dtype=complex)
    f = M * s**2 + C * s + K
    df = 2 * M * s + C
    for i, g in enumerate(gains):
        e = g * np.exp(-i * tau * s)
        f = f - e
        df = df + i * tau * e
    return f, df


def _newton_many_starts(tau, gains, box):
    """Scalar Newton on the quasi-polynomial from a grid of starts (all at once)."""
    re0, re1, im0, im1 = box
    sr, si = np.meshgrid(np.linspace(re0, re1, 16), np.linspace(im0, im1, 60))
    z = (sr + 1j * si).ravel()
    with np.errstate(all="ignore"):
        for _ in range(60):
            f, df = _quasi_polynomial(z, tau, gains)
            z = z - f / df
        f, _ = _quasi_polynomial(z, tau, gains)
    ok = np.isfinite(z) & (np.abs(f) < 1e-8 * np.maximum(1, np.abs(z)) ** 2)
    ok &= (z.real >= re0) & (z.real <= re1) & (z.imag >= im0) & (z.imag <= im1)
    roots = []
    for r in z[ok]:
        if all(abs(r - q) > 1e-6 for q in roots):
            roots.append(r)
    return np.array(roots)


def _argument_principle_count(tau, gains, box, n=20000):
    re0, re1, im0, im1 = box
    edges = [
        np.linspace(re0, re1, n) + 1j * im0,
        re1 + 1j * np.linspace(im0, im1, n),
        np.linspace(re1, re0, n) + 1j * im1,
        re0 + 1j * np.linspace(im1, im0, n),
    ]
    f, _ = _quasi_polynomial(np.concatenate(edges), tau, gains)
    return int(round(np.sum(np.diff(np.unwrap(np.angle(f)))) / (2 * np.pi)))


@pytest.mark.parametrize(
    "tau,gains", [(0.12, [0.0, 0.5 * K]), (0.05, [0.1 * K, -0.2 * K, 0.3 * K])]
)
def test_rightmost_roots_agree_with_newton_from_many_starts_and_argument_principle(tau, gains):
    sys_ = sdof_delay_system(M, C, K, tau, gains)
    res = delay_stability(sys_, n_roots=20)
    # upper half plane (roots come in conjugate pairs), deep enough to hold 4-5 roots
    box = (-75.0, 6.0, -1.0, 160.0)
    inside = np.array(
        [r for r in res.roots if box[0] <= r.real <= box[1] and box[2] <= r.imag <= box[3]]
    )
    assert inside.size >= 4
    starts = _newton_many_starts(tau, gains, box)
    assert inside.size == starts.size == _argument_principle_count(tau, gains, box)
    np.testing.assert_allclose(np.sort_complex(inside), np.sort_complex(starts), rtol=0, atol=1e-8)
    # every reported root solves the quasi-polynomial
    q, _ = _quasi_polynomial(res.roots, tau, gains)
    assert np.all(np.abs(q) < 1e-7 * np.maximum(1.0, np.abs(res.roots)) ** 2)


@pytest.mark.parametrize("g_over_k", [0.01, 0.03])
def test_quarter_period_delay_acts_as_damping_g_over_omega(g_over_k):
    # x(t - T/4) = -x'(t)/w for harmonic motion: u = g x(t - T/4) ~ -(g/w) x'
    g = g_over_k * K
    tau = 0.25 * 2 * np.pi / W0
    res = delay_stability(sdof_delay_system(M, C, K, tau, [0.0, g]))
    predicted = -(C + g / W0) / (2 * M)
    bare = -C / (2 * M)
    added, added_pred = res.abscissa - bare, predicted - bare
    assert added < 0
    assert abs(added - added_pred) < 0.05 * abs(added_pred)


def test_velocity_feedback_and_modal_plant():
    # delayed velocity feedback h x'(t - tau) with h < 0 and small tau is added damping -h
    h = -0.5
    res = delay_stability(sdof_delay_system(M, C, K, 1e-4, [0.0, 0.0], velocity_gains=[0.0, h]))
    assert abs(res.abscissa - (-(C - h) / (2 * M))) < 1e-3
    # two uncoupled modes through a state-space plant: roots are the union of the SDOF roots
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 0], A[2, 2] = -K / M, -C / M
    A[3, 1], A[3, 3] = -4 * K / M, -C / M
    B = np.array([[0, 0], [0, 0], [1 / M, 0], [0, 1 / M]])
    Cm = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    tau = 0.07
    Kd = [np.zeros((2, 2)), np.diag([0.4 * K, 0.2 * K])]
    two = delay_stability(state_feedback_delay_system(A, B, Cm, Kd, tau), n_roots=30)
    one = delay_stability(sdof_delay_system(M, C, K, tau, [0.0, 0.4 * K]))
    other = delay_stability(sdof_delay_system(M, C, 4 * K, tau, [0.0, 0.2 * K]))
    assert abs(two.abscissa - max(one.abscissa, other.abscissa)) < 1e-9


def test_bad_systems_raise_one_line_errors():
    with pytest.raises(InputError, match="delay"):
        DelaySystem(np.eye(2), (np.eye(2),), (0.0,))
    with pytest.raises(InputError, match="SDOF"):
        sdof_delay_system(-1.0, C, K, 0.1, [1.0])


def test_modal_truncation_keeps_the_lowest_modes_and_their_delay_roots():
    # 4-storey chain, mass 1, storey stiffness 100, Rayleigh-like damping 0.02 K
    n = 4
    Kc = 100.0 * (2 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1))
    Kc[-1, -1] = 100.0
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Kc, -0.02 * Kc]])
    B = np.vstack([np.zeros((n, 1)), np.eye(n)[:, [0]]])
    Cm = np.eye(n, 2 * n)[[0]]  # first-storey drift (= displacement of floor 1)
    Ar, Br, Cr = modal_truncation(A, B, Cm, 2)
    lam = np.linalg.eigvals(A)
    low = np.sort_complex(lam[np.argsort(np.abs(lam))][:4])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Ar)), low, rtol=1e-10)
    # keeping every mode is an exact change of coordinates: same transfer function
    s = 3.0 + 7.0j

    def tf(a, b, c):
        return (c @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b))[0, 0]

    Aa, Ba, Ca = modal_truncation(A, B, Cm, n)
    assert abs(tf(Aa, Ba, Ca) - tf(A, B, Cm)) < 1e-10 * abs(tf(A, B, Cm))
    # delayed feedback tuned to mode 1: reduced and full checks agree on the rightmost root
    w = np.sort(np.abs(lam.imag))[0]
    tau = 0.25 * 2 * np.pi / w
    K = [np.zeros((1, 1)), np.array([[0.5]])]
    full = delay_stability(state_feedback_delay_system(A, B, Cm, K, tau), n_nodes=24, n_roots=12)
    red = delay_stability(state_feedback_delay_system(Ar, Br, Cr, K, tau), n_roots=12)
    assert abs(full.abscissa - red.abscissa) < 0.02 * abs(full.abscissa)


def test_history_only_generator_gives_the_roots_of_the_full_generator():
    # the delayed terms of displacement feedback read x only: history of rank 1 of 2
    tau, gains = 0.12, [0.1 * K, -0.4 * K, 0.3 * K]
    sys_ = sdof_delay_system(M, C, K, tau, gains)
    Q = history_basis(sys_)
    assert Q.shape == (1, 2)
    N = 24
    full = _generator(sys_, N)  # Q = I: the (N + 1) n matrix of Breda et al.
    small = generator_matrix(sys_, N)
    assert full.shape == (2 * (N + 1),) * 2 and small.shape == (2 + N,) * 2
    ev_full = rightmost_eigenvalues(full, 6)
    ev_small = rightmost_eigenvalues(small, 6)
    r_full = refine_eigenvalues(sys_, ev_full)
    r_small = refine_eigenvalues(sys_, ev_small)
    np.testing.assert_allclose(r_small.roots[:4], r_full.roots[:4], rtol=0, atol=1e-9)
    # the discretisations themselves agree on the rightmost (well resolved) pair
    np.testing.assert_allclose(ev_small[:2], ev_full[:2], rtol=1e-6)
    # one delayed term reads one combination g x + h x'; two different ones need x and x'
    vel = sdof_delay_system(M, C, K, tau, [0.0, 0.2 * K], velocity_gains=[0.0, 0.3])
    assert history_basis(vel).shape == (1, 2)
    vel2 = sdof_delay_system(M, C, K, tau, [0.0, 0.2 * K, 0.1 * K], velocity_gains=[0.0, 0.3, -0.2])
    assert history_basis(vel2).shape == (2, 2)
    a1 = delay_stability(vel, n_nodes=24)
    b1 = refine_eigenvalues(vel, rightmost_eigenvalues(_generator(vel, 24), 12))
    assert abs(a1.abscissa - b1.abscissa) < 1e-10
    # two devices on a modal plant: rank 2 of 8
    A = np.zeros((8, 8))
    A[:4, 4:] = np.eye(4)
    A[4:, :4] = -np.diag([1.0, 4.0, 9.0, 16.0]) * K / M
    A[4:, 4:] = -np.eye(4) * C / M
    B = np.vstack([np.zeros((4, 2)), np.eye(4)[:, :2] / M])
    Cm = np.eye(8)[[0, 1]]
    two = state_feedback_delay_system(A, B, Cm, [np.zeros((2, 2)), 0.3 * K * np.eye(2)], tau)
    assert history_basis(two).shape == (2, 8)
    a_small = delay_stability(two, n_nodes=24, n_roots=8)
    G = _generator(two, 24)
    a_full = refine_eigenvalues(two, rightmost_eigenvalues(G, 8))
    assert abs(a_small.abscissa - a_full.abscissa) < 1e-10


@pytest.mark.parametrize(
    "tau,gains",
    [
        (0.12, [0.0, 0.5 * K]),
        (0.05, [0.1 * K, -0.2 * K, 0.3 * K]),
        (0.3, [0.0, 0.05 * K, 0.02 * K]),
    ],
)
def test_rightmost_only_refinement_gives_the_same_abscissa_and_verdict(tau, gains):
    sys_ = sdof_delay_system(M, C, K, tau, gains)
    every = delay_stability(sys_, n_nodes=24, n_roots=12)
    cheap = delay_stability(sys_, n_nodes=24, n_roots=4, rightmost_only=True)
    assert abs(cheap.abscissa - every.abscissa) < 1e-10
    assert cheap.stable == every.stable and cheap.success


def test_cheap_check_keeps_the_closed_form_stability_boundary():
    g = 0.3 * K
    w, tau_c = min(_crossings(g), key=lambda p: p[1])
    for f, stable in ((0.97, True), (1.03, False)):
        res = delay_stability(
            sdof_delay_system(M, C, K, tau_c * f, [0.0, g]),
            n_nodes=24,
            n_roots=4,
            rightmost_only=True,
        )
        assert res.stable is stable
    at = delay_stability(
        sdof_delay_system(M, C, K, tau_c, [0.0, g]), n_nodes=24, n_roots=4, rightmost_only=True
    )
    assert abs(at.abscissa) < 1e-8
    assert abs(abs(at.roots[0].imag) - w) < 1e-7 * w
