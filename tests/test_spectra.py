"""Response spectra (Nigam-Jennings), ASCE 7-16 design spectrum and record scaling."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from mfdopt.errors import InputError
from mfdopt.hazards.ground_motion import GroundMotion, load_shipped
from mfdopt.hazards.spectra import (
    asce7_design_spectrum,
    asce7_parameters,
    asce7_site_coefficients,
    nigam_jennings_coefficients,
    response_spectrum,
    scale_to_spectrum,
    sdof_displacement,
)
from mfdopt.units import G0


def _van_loan(T: float, z: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """One-step matrices from the matrix exponential of the augmented system."""
    w = 2 * np.pi / T
    M = np.zeros((4, 4))
    M[:2, :2] = [[0.0, 1.0], [-w * w, -2 * z * w]]
    M[1, 2] = -1.0  # input a enters as -a
    M[2, 3] = 1.0 / h  # a(s) = a_k + (a_{k+1} - a_k) s / h
    E = expm(M * h)
    G0_, G1 = E[:2, 2], E[:2, 3]
    return E[:2, :2], np.column_stack([G0_ - G1, G1])


@pytest.mark.parametrize("T", [0.01, 0.1, 1.0, 10.0, 200.0, 2000.0])
@pytest.mark.parametrize("z", [0.0, 0.05, 0.2])
def test_recurrence_matches_matrix_exponential(T, z):
    h = 0.02
    A, B = nigam_jennings_coefficients(np.array([T]), z, h)
    A2, B2 = _van_loan(T, z, h)
    # compare row by row relative to the row's largest entry (rows differ in units)
    rowA = np.max(np.abs(A2), axis=1, keepdims=True)
    np.testing.assert_allclose(A[0] / rowA, A2 / rowA, atol=1e-11)
    # the velocity row's natural scale is w times the displacement row's (both can vanish
    # when w h is a multiple of 2 pi)
    w = 2 * np.pi / T
    du = np.max(np.abs(B2[0]))
    rowB = np.array([[du], [max(np.max(np.abs(B2[1])), w * du)]])
    tol = 1e-9 if T <= 10 else 1e-3  # round-off of the closed form grows like T^3
    np.testing.assert_allclose(B[0] / rowB, B2 / rowB, atol=tol)


def test_ramp_response_is_exact():
    # u'' + 2 z w u' + w^2 u = -c t from rest: u = -c/w^2 (t - 2z/w) + homogeneous part
    T, z, c, dt = 0.7, 0.05, 3.0, 0.05  # coarse step: the recurrence is exact for linear input
    w = 2 * np.pi / T
    wd = w * np.sqrt(1 - z * z)
    t = np.arange(0, 5.0, dt)
    u = sdof_displacement(c * t, dt, T, z)
    up0, vp0 = 2 * z * c / w**3, -c / w**2  # particular solution at t = 0
    C1 = -up0
    C2 = (-vp0 + z * w * C1) / wd
    exact = -c / w**2 * (t - 2 * z / w) + np.exp(-z * w * t) * (
        C1 * np.cos(wd * t) + C2 * np.sin(wd * t)
    )
    np.testing.assert_allclose(u, exact, atol=1e-12 * np.max(np.abs(exact)))


def test_harmonic_response_converges_to_analytic():
    # a_g = A0 sin(W t) from rest (Chopra 2012, Sec. 3.2): steady state plus transient
    T, z, A0, W = 1.0, 0.05, 2.0, 2 * np.pi * 0.8
    w = 2 * np.pi / T
    wd = w * np.sqrt(1 - z * z)
    dt = 0.001
    t = np.arange(0, 10.0, dt)
    u = sdof_displacement(A0 * np.sin(W * t), dt, T, z)
    r = W / w
    p0 = -A0 / w**2
    den = (1 - r * r) ** 2 + (2 * z * r) ** 2
    Cs, Dc = p0 * (1 - r * r) / den, p0 * (-2 * z * r) / den
    Acoef = -Dc
    Bcoef = (z * w * Acoef - Cs * W) / wd
    exact = np.exp(-z * w * t) * (Acoef * np.cos(wd * t) + Bcoef * np.sin(wd * t))
    exact += Cs * np.sin(W * t) + Dc * np.cos(W * t)
    assert np.max(np.abs(u - exact)) < 1e-5 * np.max(np.abs(exact))


def test_impulse_response():
    # a short triangular pulse of area I: afterwards u = -(I/wd) e^{-z w t} sin(wd t)
    T, z, dt = 2.0, 0.05, 1e-4
    w = 2 * np.pi / T
    wd = w * np.sqrt(1 - z * z)
    t = np.arange(0, 6.0, dt)
    a = np.zeros_like(t)
    a[1] = 1.0 / dt  # triangle over [0, 2 dt] with area 1 m/s
    u = sdof_displacement(a, dt, T, z)
    tau = t - dt  # the pulse's centroid
    exact = -(1.0 / wd) * np.exp(-z * w * tau) * np.sin(wd * tau)
    late = t > 0.1
    assert np.max(np.abs(u[late] - exact[late])) < 1e-3 * np.max(np.abs(exact))


def test_short_period_limit_is_pga():
    gm = load_shipped("elcentro1940_ns")
    sp = response_spectrum(gm, None, [0.0, 0.002, 0.005])
    assert sp.sa[0] == gm.pga and sp.sd[0] == 0.0
    np.testing.assert_allclose(sp.sa[1:], gm.pga, rtol=0.01)


def test_pseudo_quantities():
    gm = load_shipped("kobe1995_jma_ns")
    T = np.geomspace(0.05, 5, 30)
    sp = response_spectrum(gm.accel, gm.dt, T, damping=0.02)
    w = 2 * np.pi / T
    np.testing.assert_allclose(sp.sv, w * sp.sd)
    np.testing.assert_allclose(sp.sa, w**2 * sp.sd)


def _double_integral(a: np.ndarray, dt: float) -> np.ndarray:
    """Exact double integral of a piecewise-linear acceleration, from rest."""
    v = np.concatenate(([0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * dt)))
    dd = v[:-1] * dt + (2 * a[:-1] + a[1:]) * dt**2 / 6
    return np.concatenate(([0.0], np.cumsum(dd)))


def test_long_period_sd_tends_to_peak_ground_displacement():
    # a very flexible oscillator stays put while the ground moves: u -> -u_g
    gm = load_shipped("elcentro1940_ns")
    pgd = np.max(np.abs(_double_integral(gm.accel, gm.dt)))
    T = np.array([20.0, 100.0, 500.0, 2000.0])
    sd = response_spectrum(gm, None, T).sd
    err = np.abs(sd / pgd - 1)
    assert np.all(np.diff(err) < 0)  # closer as the period grows
    assert err[-1] < 0.02


def test_asce7_site_coefficients_table_values():
    # ASCE 7-16 Table 11.4-1 / 11.4-2 entries
    assert asce7_site_coefficients(1.5, 0.6, "D") == (1.0, 1.7)
    assert asce7_site_coefficients(0.25, 0.1, "D") == (1.6, 2.4)
    assert asce7_site_coefficients(1.0, 0.3, "C") == (1.2, 1.5)
    assert asce7_site_coefficients(0.5, 0.5, "B") == (0.9, 0.8)
    assert asce7_site_coefficients(2.0, 1.0, "A") == (0.8, 0.8)
    Fa, Fv = asce7_site_coefficients(0.6, 0.15, "D")  # straight-line interpolation
    assert Fa == pytest.approx(1.4 + (1.2 - 1.4) * 0.1 / 0.25)
    assert Fv == pytest.approx(2.4 + (2.2 - 2.4) * 0.5)
    # Site Class D as the default: Fa not below 1.2 (Sec. 11.4.4)
    assert asce7_site_coefficients(1.5, 0.6, "D_default")[0] == 1.2
    assert asce7_site_coefficients(0.25, 0.6, "D_default")[0] == 1.6
    assert asce7_site_coefficients(1.0, 0.4, "B_unmeasured") == (1.0, 1.0)


@pytest.mark.parametrize("args", [(1.0, 0.05, "E"), (0.5, 0.3, "E"), (0.5, 0.3, "F")])
def test_asce7_site_specific_cases_raise(args):
    with pytest.raises(InputError, match="11.4.8"):
        asce7_site_coefficients(*args)


def test_asce7_unknown_class():
    with pytest.raises(InputError, match="site class"):
        asce7_site_coefficients(1.0, 0.4, "Q")


def test_asce7_spectrum_shape():
    # Ss = 1.5, S1 = 0.6, D: SDS = 2/3 x 1.0 x 1.5 = 1.0 g, SD1 = 2/3 x 1.7 x 0.6 = 0.68 g
    p = asce7_parameters(1.5, 0.6, "D", TL=8.0)
    assert p.SDS == pytest.approx(1.0) and p.SD1 == pytest.approx(0.68)
    assert p.T0 == pytest.approx(0.136) and p.Ts == pytest.approx(0.68)
    T = np.array([0.0, p.T0 / 2, p.T0, 0.4, p.Ts, 1.0, p.TL, 10.0])
    sa = asce7_design_spectrum(T, 1.5, 0.6, "D", TL=8.0) / G0
    expected = [0.4, 0.7, 1.0, 1.0, 1.0, 0.68, 0.68 / 8.0, 0.68 * 8.0 / 100.0]
    np.testing.assert_allclose(sa, expected, rtol=1e-12)
    # continuous at the corners
    for Tc in (p.T0, p.Ts, p.TL):
        lo, hi = asce7_design_spectrum([Tc * (1 - 1e-9), Tc * (1 + 1e-9)], 1.5, 0.6, "D") / G0
        assert lo == pytest.approx(hi, rel=1e-6)


@pytest.fixture(scope="module")
def el_centro() -> GroundMotion:
    return load_shipped("elcentro1940_ns")


def test_scaling_mean_ratio_is_one(el_centro):
    design = (1.0, 0.4, "D")
    k, det = scale_to_spectrum(el_centro, design, T1=0.992)
    assert det.band == pytest.approx((0.1984, 1.488))
    # least squares in log: the geometric-mean ratio over the band is exactly 1
    assert np.exp(np.mean(np.log(det.ratio))) == pytest.approx(1.0, rel=1e-12)
    # the arithmetic mean is close to 1 as well
    assert np.mean(det.ratio) == pytest.approx(1.0, rel=0.1)
    # scaling the scaled record again gives 1; twice the design gives twice the factor
    k2, _ = scale_to_spectrum(el_centro.scaled(k), design, T1=0.992)
    assert k2 == pytest.approx(1.0, rel=1e-10)
    f = lambda T: 2.0 * asce7_design_spectrum(T, *design)  # noqa: E731
    k3, _ = scale_to_spectrum(el_centro, f, T1=0.992)
    assert k3 == pytest.approx(2.0 * k, rel=1e-12)


def test_scaling_not_below_90(el_centro):
    k, det = scale_to_spectrum(el_centro, (1.0, 0.4, "D"), T1=0.992, method="not_below_90")
    assert det.ratio.min() == pytest.approx(0.9, rel=1e-12)
    kmean, _ = scale_to_spectrum(el_centro, (1.0, 0.4, "D"), T1=0.992)
    assert k > kmean


def test_scaling_bad_inputs(el_centro):
    with pytest.raises(InputError, match="method"):
        scale_to_spectrum(el_centro, (1.0, 0.4, "D"), 1.0, method="median")
    with pytest.raises(InputError, match="design spectrum"):
        scale_to_spectrum(el_centro, "ASCE", 1.0)
    with pytest.raises(InputError, match="T1"):
        scale_to_spectrum(el_centro, (1.0, 0.4, "D"), -1.0)
