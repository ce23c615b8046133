"""MR damper (modified Bouc-Wen): parameter set, fixed-step integrator against Radau, levels."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mfdopt.models.mr_damper import MR_MODEL, MRDamperModel
from mfdopt.models.parameters import load_parameter_set
from mfdopt.simulate.mr_step import (
    N_STEP_INPUTS,
    MRDamperSimulator,
    build_mr_initial_state,
    build_mr_step,
)

CM = 1e-2
X_AMP = 1.5 * CM  # Spencer et al. 1997: 2.5 Hz, 1.5 cm sinusoid
FREQ = 2.5
W = 2 * np.pi * FREQ


@pytest.fixture(scope="module")
def theta():
    return np.array(load_parameter_set("mr-dyke1996").vector())


def test_parameter_set_is_the_published_one_in_si():
    ps = load_parameter_set("mr-dyke1996")
    assert ps.model == MR_MODEL and ps.actuation_kind == "voltage" and ps.actuation_max == 2.25
    published_cgs = {  # Spencer et al. 1997, in N, cm, s, V
        "c0a": 21.0, "c0b": 3.50, "k0": 46.9, "c1a": 283.0, "c1b": 2.95, "k1": 5.00,
        "alpha_a": 140.0, "alpha_b": 695.0,
    }
    for k, v in published_cgs.items():
        assert ps.values[k] == pytest.approx(v * 100.0, rel=1e-12), k  # per cm -> per m
    assert ps.values["x0"] == pytest.approx(0.143)
    assert ps.values["gamma"] == pytest.approx(363e4) and ps.values["beta"] == pytest.approx(363e4)
    assert (ps.values["A"], ps.values["n"], ps.values["eta"]) == (301.0, 2.0, 190.0)


def _reference(theta, t, volts):
    """Tight Radau integration of the same CasADi right-hand side; force with the offset."""
    m = MRDamperModel()
    q = ca.SX.sym("q", 3)
    x, xd, v = ca.SX.sym("x"), ca.SX.sym("xd"), ca.SX.sym("v")
    th = ca.SX.sym("th", m.np)
    r = m.rhs(q, x, xd, v, th)
    f = ca.Function("f", [q, x, xd, v, th],
                    [r, ca.jacobian(r, q), m.force(q, x, xd, th, offset=True)])

    def drive(tt):
        return X_AMP * np.sin(W * tt), X_AMP * W * np.cos(W * tt)

    sol = solve_ivp(lambda tt, qq: np.asarray(f(qq, *drive(tt), volts, theta)[0]).ravel(),
                    (t[0], t[-1]), [0.0, 0.0, volts], method="Radau", rtol=1e-9, atol=1e-12,
                    t_eval=t, jac=lambda tt, qq: np.asarray(f(qq, *drive(tt), volts, theta)[1]))
    assert sol.success
    return np.array([float(f(sol.y[:, k], *drive(tk), volts, theta)[2])
                     for k, tk in enumerate(t)])


@pytest.fixture(scope="module")
def loops(theta):
    """Force histories at 0 V and 2.25 V: fixed step (1 ms) and Radau reference."""
    t = np.arange(0.0, 1.2 + 1e-12, 1e-3)  # three cycles
    x, v = X_AMP * np.sin(W * t), X_AMP * W * np.cos(W * t)
    sim = MRDamperSimulator()
    out = {}
    for volts in (0.0, 2.25):
        f = sim.simulate(theta, t, x, v, volts, offset=True)["force"]
        out[volts] = (t, x, v, f, _reference(theta, t, volts))
    return out


@pytest.mark.parametrize("volts", [0.0, 2.25])
def test_fixed_step_matches_radau_over_whole_loops(loops, volts):
    t, x, v, f, ref = loops[volts]
    # the whole history, start transient and every reversal included: 0.05% of the peak
    # force at a 1 ms step (4 SDIRK sub-steps); measured 0.009% (0 V) and 0.019% (2.25 V)
    err = np.abs(f - ref).max() / np.abs(ref).max()
    assert err < 5e-4


def test_peak_force_levels(loops, theta):
    """Peak forces against the figures of Spencer et al. (1997) and a post-yield estimate.

    At 2.25 V the paper's loops for this input reach about 1.5 kN. At 0 V the
    post-yield force at the peak velocity ``vmax = X w`` (0.236 m/s) is about
    ``c1/(c0+c1) (c0a vmax + alpha_a z_sat)`` with ``z_sat = sqrt(A/(gamma+beta))``,
    0.54 kN, to within the ``k0 y`` term (at most ``k0 X`` = 70 N).
    """
    k1x0 = theta[7] * theta[8]
    peaks = {V: np.abs(loops[V][3] + k1x0).max() for V in loops}  # offset removed
    assert 1.3e3 < peaks[2.25] < 1.8e3
    vmax = X_AMP * W
    p = dict(zip(MRDamperModel().param_names, theta, strict=True))
    zsat = np.sqrt(p["A"] / (p["gamma"] + p["beta"]))
    est = p["c1a"] / (p["c0a"] + p["c1a"]) * (p["c0a"] * vmax + p["alpha_a"] * zsat)
    assert abs(peaks[0.0] - est) < p["k0"] * X_AMP
    assert 2.0 < peaks[2.25] / peaks[0.0] < 4.0


def test_loops_dissipate_more_at_full_voltage(loops):
    """Area of the force-displacement loop (energy per cycle) grows with the voltage."""
    work = {}
    for V, (t, _x, v, f, _) in loops.items():
        last = t >= 0.8  # last cycle
        work[V] = np.trapezoid(f[last] * v[last], t[last])
    assert work[0.0] > 0 and work[2.25] > 2.5 * work[0.0]


def test_step_signature_and_filter(theta):
    step = build_mr_step()
    init = build_mr_initial_state()
    assert step.size1_in(1) == N_STEP_INPUTS and step.size1_in(0) == 3
    s = np.asarray(init(0.0, 0.0, 1.0, 0.0, theta)).ravel()
    # at rest with a 2 V command the filtered voltage follows 1 - exp(-eta t) exactly
    h = 1e-3
    for k in range(5):
        s, out = step(s, [0, 0, 0, 0, 2.0, 0, 1, 0, h], theta)
        s = np.asarray(s).ravel()
        assert s[2] == pytest.approx(2.0 * (1 - np.exp(-190.0 * (k + 1) * h)), rel=1e-12)
    assert float(out[0]) == pytest.approx(0.0, abs=1e-9)  # no motion, no preload: no force


def test_newton_iterations_have_converged(theta):
    """Four unrolled Newton iterations per stage give the converged implicit solution."""
    t = np.arange(0.0, 0.6 + 1e-12, 1e-3)
    x, v = X_AMP * np.sin(W * t), X_AMP * W * np.cos(W * t)
    f4 = MRDamperSimulator(4, 4).simulate(theta, t, x, v, 2.25)["force"]
    f20 = MRDamperSimulator(4, 20).simulate(theta, t, x, v, 2.25)["force"]
    f1 = MRDamperSimulator(4, 1).simulate(theta, t, x, v, 2.25)["force"]
    assert np.abs(f4 - f20).max() < 1e-6 * np.abs(f20).max()
    assert np.abs(f1 - f20).max() > 1e-4 * np.abs(f20).max()  # one iteration is not enough


def test_z_saturates_at_its_analytic_level_in_steady_sliding(theta):
    """At constant velocity z settles where zdot = 0: (A / (gamma + beta))^(1/n) = 6.44 mm."""
    t = np.arange(0.0, 0.3 + 1e-12, 1e-3)
    out = MRDamperSimulator().simulate(theta, t, 0.1 * t, np.full_like(t, 0.1), 1.0)
    zsat = float(ca.evalf(MRDamperModel().z_saturation(ca.DM(theta))))
    assert zsat == pytest.approx(np.sqrt(301.0 / (2 * 363e4)), rel=1e-12)
    assert out["state"][-1, 1] == pytest.approx(zsat, rel=1e-9)
