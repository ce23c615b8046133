"""Response measures accumulated in the loop: true maxima, KS bound, RMS, dissipated energy."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mfdopt.control.passive import PassiveController
from mfdopt.simulate.engine import Engine, EngineOptions, Excitation, MeasureOptions
from mfdopt.simulate.structure import viscous_structure


def _quake(T=0.4, amp=2.0, f=4.0):
    t = np.arange(0, T, 0.001)
    return Excitation(t, ground_accel=amp * np.sin(2 * np.pi * f * t) * np.minimum(t / 0.1, 1))


def _history(res):
    return {
        "drift_ratio": res.drift_ratio[1:],
        "acceleration": res.acceleration[1:],
        "device_force": res.device_force[1:],
        "stroke": res.stroke[1:],
    }


@pytest.fixture(scope="module")
def run(lab_structure):
    eng = Engine(lab_structure, EngineOptions(jit=False, dt=0.001))
    return eng.run(_quake(), PassiveController(3e5))


def test_true_maxima_rms_and_energy_match_the_history(run):
    m = run.measures
    hist = _history(run)
    for q, v in hist.items():
        np.testing.assert_allclose(getattr(m, f"max_{q}"), np.abs(v).max(axis=0), rtol=1e-12)
    T = run.time[-1]
    for q in ("drift_ratio", "acceleration"):
        rms = np.sqrt(np.sum(hist[q] ** 2, axis=0) * run.dt / T)
        np.testing.assert_allclose(getattr(m, f"rms_{q}"), rms, rtol=1e-10)
    p = run.device_force * run.stroke_rate
    energy = np.sum(0.5 * (p[1:] + p[:-1]), axis=0) * run.dt
    np.testing.assert_allclose(m.energy, energy, rtol=1e-10)
    assert np.all(m.energy > 0)  # a friction device only dissipates


def test_ks_bound_holds(run):
    m = run.measures
    for i, q in enumerate(("drift_ratio", "acceleration", "device_force", "stroke")):
        excess = getattr(m, f"ks_{q}") - getattr(m, f"max_{q}")
        assert np.all(excess >= 0), q
        assert np.all(excess <= m.ks_bound[i] * (1 + 1e-12)), q


@pytest.mark.parametrize("sharpness", [2000.0, 0.5])
def test_ks_is_the_log_sum_exp_of_the_history(lab_structure, run, sharpness):
    # the loop's shifted one-exponential update equals the KS of the recorded |v_k|
    # (at a low sharpness every sample counts, not only those near the maximum)
    mo = MeasureOptions(sharpness=sharpness)
    if sharpness != MeasureOptions().sharpness:
        o = EngineOptions(jit=False, dt=0.001, measure_options=mo)
        run = Engine(lab_structure, o).run(_quake(0.1), PassiveController(3e5))
    m = run.measures
    rho = mo.rho(run.structure)
    for i, (q, v) in enumerate(_history(run).items()):
        a = np.abs(v) * rho[i]
        top = a.max(axis=0)
        ks = (top + np.log(np.exp(a - top).sum(axis=0))) / rho[i]
        np.testing.assert_allclose(getattr(m, f"ks_{q}"), ks, rtol=1e-12, err_msg=q)


def test_ks_tends_to_the_true_maximum(lab_structure):
    exc = _quake()
    excess = []
    for sharp in (30.0, 300.0, 3000.0, 30000.0):
        o = EngineOptions(jit=False, dt=0.001, measure_options=MeasureOptions(sharpness=sharp))
        m = Engine(lab_structure, o).run(exc, PassiveController(3e5)).measures
        e = np.concatenate([m.ks_drift_ratio - m.max_drift_ratio,
                            m.ks_device_force - m.max_device_force])
        rel = e / np.concatenate([m.max_drift_ratio, m.max_device_force])
        assert np.all(e >= 0)
        excess.append(float(rel.max()))
    assert all(b < a for a, b in zip(excess, excess[1:], strict=False))
    assert excess[-1] < 1e-3


def test_viscous_energy_is_c_v_squared(lab_structure):
    vs = viscous_structure(lab_structure, 1e-3)
    res = Engine(vs, EngineOptions(jit=False, dt=0.001)).run(_quake())
    c = vs.viscous_c
    pw = c * res.stroke_rate**2
    energy = np.sum(0.5 * (pw[1:] + pw[:-1]), axis=0) * res.dt
    np.testing.assert_allclose(res.measures.energy, energy, rtol=1e-10)
    np.testing.assert_allclose(res.measures.max_device_force,
                               np.abs(res.device_force[1:]).max(axis=0), rtol=1e-12)


def test_measures_can_be_switched_off(lab_structure):
    o = EngineOptions(jit=False, dt=0.001, measures=False)
    res = Engine(lab_structure, o).run(_quake(0.05))
    assert res.measures is None
    on = Engine(lab_structure, replace(o, measures=True)).run(_quake(0.05))
    np.testing.assert_allclose(res.displacement, on.displacement, rtol=0, atol=1e-15)


def test_ks_bound_is_attained_by_equal_magnitudes():
    # K samples of equal |v| and alternating sign: KS - max = log(K) / rho exactly, the
    # bound ks_bound reports (the aggregate runs over |v_k|, not over +-v_k)
    import casadi as ca

    from mfdopt.simulate.measures import accumulate, measures_from_state, n_accumulators

    n, m, K = 1, 1, 7
    A = ca.SX.sym("A", n_accumulators(n, m))
    v = ca.SX.sym("v", 4)
    rho = ca.SX.sym("rho", 4)
    step = ca.Function("acc", [A, v, rho], [accumulate(A, v[0], v[1], v[2], v[3], 0, 0,
                                                       rho, 0.01)])
    r = np.array([3.0, 2.0, 1.0, 0.5])
    a = np.zeros(n_accumulators(n, m))
    for k in range(K):
        a = np.asarray(step(a, (-1.0) ** k * np.array([0.4, 0.3, 2.0, 1.5]), r)).ravel()
    ms = measures_from_state(a, r, n, m, K, 0.07)
    np.testing.assert_allclose(ms.ks_bound, np.log(K) / r, rtol=1e-15)
    for i, q in enumerate(("drift_ratio", "acceleration", "device_force", "stroke")):
        excess = getattr(ms, f"ks_{q}") - getattr(ms, f"max_{q}")
        np.testing.assert_allclose(excess, ms.ks_bound[i], rtol=1e-12, err_msg=q)
