"""Delay stability: generator discretisation + Newton against closed forms and root searches."""

from __future__ import annotations

import numpy as np
import pytest

from mfdopt.control.delay_stability import (
    DelaySystem,
    characteristic_matrix,
    delay_stability,
    refine_root,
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


def _newton_many_starts(system, box):
    re0, re1, im0, im1 = box
    roots = []
    for sr in np.linspace(re0, re1, 9):
        for si in np.linspace(im0, im1, 25):
            r, ok = refine_root(system, complex(sr, si), max_iter=60)
            if not ok or not (re0 <= r.real <= re1 and im0 <= r.imag <= im1):
                continue
            if abs(np.linalg.det(characteristic_matrix(system, r)[0])) > 1e-6 * max(1, abs(r)) ** 2:
                continue
            if all(abs(r - q) > 1e-6 for q in roots):
                roots.append(r)
    return np.array(sorted(roots, key=lambda z: (round(z.real, 6), z.imag)))


def _argument_principle_count(system, box, n=4000):
    re0, re1, im0, im1 = box
    edges = [
        np.linspace(re0, re1, n) + 1j * im0,
        re1 + 1j * np.linspace(im0, im1, n),
        np.linspace(re1, re0, n) + 1j * im1,
        re0 + 1j * np.linspace(im1, im0, n),
    ]
    z = np.concatenate(edges)
    f = np.array([np.linalg.det(characteristic_matrix(system, s)[0]) for s in z])
    return int(round(np.sum(np.diff(np.unwrap(np.angle(f)))) / (2 * np.pi)))


@pytest.mark.parametrize(
    "tau,gains", [(0.12, [0.0, 0.5 * K]), (0.05, [0.1 * K, -0.2 * K, 0.3 * K])]
)
def test_rightmost_roots_agree_with_newton_from_many_starts_and_argument_principle(tau, gains):
    sys_ = sdof_delay_system(M, C, K, tau, gains)
    res = delay_stability(sys_, n_roots=20)
    box = (-6.0, 6.0, -1.0, 3 * W0)  # upper half plane (roots come in conjugate pairs)
    inside = np.array([r for r in res.roots if -6 <= r.real <= 6 and -1 <= r.imag <= 3 * W0])
    starts = _newton_many_starts(sys_, box)
    assert inside.size == starts.size == _argument_principle_count(sys_, box)
    np.testing.assert_allclose(np.sort_complex(inside), np.sort_complex(starts), rtol=0, atol=1e-8)
    # every reported root solves the quasi-polynomial
    for r in res.roots:
        q = M * r**2 + C * r + K - sum(g * np.exp(-i * tau * r) for i, g in enumerate(gains))
        assert abs(q) < 1e-7 * max(1.0, abs(r)) ** 2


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
