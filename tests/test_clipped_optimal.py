"""Clipped-optimal control: LQR and Kalman designs against independent routes, closed loop."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg

from mfdopt.control.clipped_optimal import (
    ClippedOptimalController,
    LQRWeights,
    design_clipped_optimal,
    discretize_plant,
    kalman_design,
    lqr_design,
)
from mfdopt.control.context import controller_context
from mfdopt.control.passive import passive_case
from mfdopt.errors import InputError
from mfdopt.hazards import load_shipped
from mfdopt.models.building_io import load_building
from mfdopt.models.layout import uniform_layout
from mfdopt.models.parameters import load_parameter_set
from mfdopt.simulate.engine import Engine, EngineOptions, Excitation
from mfdopt.simulate.sensors import Sensors
from mfdopt.simulate.structure import build_structure

SENSORS = Sensors(("accel:all", "stroke:1", "force:1"))
DT = 0.001


@pytest.fixture(scope="module")
def dyke(lab_structure):
    """dyke3 with one scaled MFD at story 1 (tests/conftest.py) and its context."""
    return lab_structure, controller_context(lab_structure, SENSORS, DT)



def test_lqr_gain_matches_the_continuous_riccati_equation(dyke):
    _, ctx = dyke
    w = LQRWeights(drift=1.0, accel=0.3, control=1e-4)
    K, Q, R, N = lqr_design(ctx, w)
    Bf = ctx.B @ ctx.Lam
    # independent route: scipy's ARE with the cross term, K = R^-1 (B' P + N')
    P = scipy.linalg.solve_continuous_are(ctx.A, Bf, Q, R, s=N)
    K_ref = np.linalg.solve(R, Bf.T @ P + N.T)
    np.testing.assert_allclose(K, K_ref, rtol=1e-6, atol=1e-9 * np.abs(K_ref).max())
    # the closed loop is stable and the gain is not trivial
    assert np.all(np.linalg.eigvals(ctx.A - Bf @ K).real < 0)
    assert np.abs(K).max() > 0


def test_kalman_covariance_matches_python_control(dyke):
    _, ctx = dyke
    Lc, P, Qd, Rd = kalman_design(ctx)
    Ad, _, _ = discretize_plant(ctx)
    Qreg = Qd + 1e-12 * np.trace(Qd) * np.eye(Qd.shape[0]) / Qd.shape[0]
    L_pc, P_pc, _ = control.dlqe(Ad, np.eye(Ad.shape[0]), ctx.Cy, Qreg, Rd)
    np.testing.assert_allclose(P, P_pc, rtol=1e-6, atol=1e-9 * np.abs(P_pc).max())
    # python-control's predictor gain is Ad times the current-estimate gain
    np.testing.assert_allclose(Ad @ Lc, L_pc, rtol=1e-6, atol=1e-9 * np.abs(L_pc).max())


def test_observer_converges_on_the_linear_plant(dyke):
    """Discrete linear plant, known forces, no ground motion: the estimate error decays."""
    _, ctx = dyke
    d = design_clipped_optimal(ctx)
    law_p = ClippedOptimalController(d).parametric_law(ctx.n_measurements)
    rng = np.random.default_rng(1)
    s = rng.normal(size=ctx.A.shape[0]) * np.r_[np.full(3, 1e-3), np.full(3, 1e-2)]
    s_hat = np.zeros_like(s)
    e0 = np.linalg.norm(s - s_hat)
    errs = []
    for _ in range(1500):
        F = rng.normal(size=1) * 100.0
        y = ctx.Cy @ s + ctx.DyF @ F
        _, s_hat_next, _ = law_p(y, s_hat, d.gains)
        # the filtered estimate at k (before the prediction) is compared with s_k
        s_hat = np.asarray(s_hat_next).ravel()
        s = d.Ad @ s + d.Bd @ F
        errs.append(np.linalg.norm(s - s_hat))
    Acl = d.Ad - d.Ad @ d.Lc @ ctx.Cy
    rho = max(abs(np.linalg.eigvals(Acl)))
    assert rho < 1
    assert errs[-1] < 1e-6 * e0
    assert errs[-1] < 10 * rho**1500 * e0 + 1e-12


def test_gains_are_inputs_of_the_law(dyke):
    _, ctx = dyke
    ctrl = ClippedOptimalController(design_clipped_optimal(ctx))
    law, c0 = ctrl.build_law(1, ctx.n_measurements, DT)
    y = np.zeros(ctx.n_measurements)
    y[-1] = 50.0  # measured force, no motion
    N = ctrl.n_states
    y[:3] = [1.0, -2.0, 3.0]
    u_design = float(law(y, c0)[0])
    c_zero = c0.copy()
    c_zero[N:] = 0.0  # no gains: no desired force, the clipping commands the minimum
    assert float(law(y, c_zero)[0]) == 0.0
    c_big = c0.copy()
    c_big[N : 2 * N] *= -1.0  # the LQR gain (k = 1 row of 2n) reversed: the other limit
    assert {u_design, float(law(y, c_big)[0])} == {0.0, float(ctx.actuation_max[0])}


def test_force_must_be_measured_and_sizes_checked(dyke):
    st, ctx = dyke
    with pytest.raises(InputError, match="force:1"):
        design_clipped_optimal(controller_context(st, Sensors(("accel:all",)), DT))
    ctrl = ClippedOptimalController(design_clipped_optimal(ctx))
    with pytest.raises(InputError, match="channels"):
        ctrl.build_law(1, ctx.n_measurements + 1, DT)
    with pytest.raises(InputError, match="control period"):
        ctrl.build_law(1, ctx.n_measurements, 2 * DT)


def test_closed_loop_reduces_peak_drift_below_passive_off(dyke):
    """Dyke et al.'s setting: the three-story model under El Centro, time-compressed to 20%.

    The MR damper cannot run in the engine yet, so the device is the 200 kN MFD
    scaled to the model (tests/conftest.py). Measured: peak story drift 2.14 mm
    clipped-optimal, 3.17 mm passive-off (6 s, 1 ms control period).
    """
    st, ctx = dyke
    gm = load_shipped("elcentro1940_ns")
    exc = Excitation((gm.time - gm.time[0]) * 0.2, ground_accel=gm.accel, name="elcentro x0.2")
    eng = Engine(st, EngineOptions(jit=False, dt_control=DT), SENSORS)
    r = eng.run(exc, ClippedOptimalController(design_clipped_optimal(ctx)), duration=6.0)
    _, off = passive_case("passive-off", st)
    r_off = eng.run(exc, off, duration=6.0)

    def peak_drift(res):
        x = res.displacement
        return np.abs(np.diff(np.hstack([np.zeros((x.shape[0], 1)), x]), axis=1)).max()

    assert peak_drift(r) < 0.8 * peak_drift(r_off)
    # bang-bang: the clipping rule commands only the two limits
    u = r.commands[:, 0]
    assert np.all((u == 0.0) | (u == st.actuation_max[0]))
    assert 0.1 < np.mean(u > 0) < 0.95


def test_design_on_the_mr_damper_structure_is_bang_bang_in_volts():
    """Dyke et al.'s plant: dyke3 with the MR damper; the law commands 0 or 2.25 V."""
    b = load_building("dyke3")
    mr = load_parameter_set("mr-dyke1996")
    st = build_structure(b, uniform_layout([1], brace="chevron"), params={0: mr})
    ctx = controller_context(st, SENSORS, DT)
    d = design_clipped_optimal(ctx)
    assert d.rules == ("clipped",)
    ctrl = ClippedOptimalController(d)
    ctrl.reset(1, DT)
    rng = np.random.default_rng(3)
    u = []
    for _ in range(400):
        y = rng.normal(size=ctx.n_measurements) * np.r_[1.0, 1.0, 1.0, 1e-3, 200.0]
        u.append(float(ctrl.command(0.0, y)[0]))
    assert set(u) == {0.0, 2.25}


@pytest.mark.slow
def test_mr_damper_in_the_engine_loop_with_clipped_optimal_control():
    """Dyke et al.'s setting with the MR damper itself, in the existing engine loop.

    The engine finds the MR step (:func:`mfdopt.simulate.mr_step.build_mr_step`,
    the friction step's signature) in its device registry
    (:mod:`mfdopt.simulate.devices`) and runs it unchanged. Measured peak story drift (El Centro
    time-compressed to 20%, 6 s, 1 ms control): clipped-optimal 0.965 mm,
    observer-based SMC (smc2, Dyke's clipping) 0.965 mm,
    passive-on (2.25 V) 1.301 mm, passive-off (0 V) 2.025 mm, the same to 0.1%
    at 0.2 and 0.1 ms steps.
    """
    from mfdopt.control.passive import PassiveController
    from mfdopt.control.smc import SMCController, design_smc
    b = load_building("dyke3")
    st = build_structure(b, uniform_layout([1], brace="chevron"),
                         params={0: load_parameter_set("mr-dyke1996")})
    gm = load_shipped("elcentro1940_ns")
    exc = Excitation((gm.time - gm.time[0]) * 0.2, ground_accel=gm.accel, name="elcentro x0.2")
    ctx = controller_context(st, SENSORS, DT)
    peaks = {}
    for h in (2e-4, 1e-4):
        eng = Engine(st, EngineOptions(jit=False, dt=h, dt_control=DT), SENSORS)
        for name, ctrl in (("off", PassiveController(0.0)), ("on", PassiveController(2.25)),
                           ("co", ClippedOptimalController(design_clipped_optimal(ctx))),
                           ("smc", SMCController(design_smc(ctx, "smc2")))):
            r = eng.run(exc, ctrl, duration=6.0)
            x = r.displacement
            peaks[name, h] = np.abs(np.diff(np.hstack([np.zeros((x.shape[0], 1)), x]),
                                            axis=1)).max()
            if name == "co":
                assert set(np.unique(r.commands[:, 0])) == {0.0, 2.25}
    for name in ("off", "on", "co", "smc"):  # converged in the step
        assert peaks[name, 2e-4] == pytest.approx(peaks[name, 1e-4], rel=5e-3)
    assert peaks["co", 1e-4] < 0.8 * peaks["off", 1e-4]
    assert peaks["co", 1e-4] < peaks["on", 1e-4] < peaks["off", 1e-4]
    assert peaks["smc", 1e-4] < peaks["on", 1e-4]
