"""Commanded devices: the engine against the scipy reference with the same actuation history."""

from __future__ import annotations

import numpy as np
import pytest

from mfdopt.errors import InputError
from mfdopt.simulate.engine import Engine, EngineOptions, Excitation, reference_response

SWITCH = 0.05  # [s] the schedule switches every 5 control periods


def _schedule(umax):
    """Pressure levels switched every SWITCH seconds: full, 20%, 60%, 40%, repeat.

    (Zero pressure is left out. At a drop to 0 Pa the bristle state collapses
    within microseconds, and the model's bristle damping ``sigma1 zdot``
    delivers an impulse ``sigma1 * dz`` that the reference integrates and the
    engine's end-of-step device force misses, whatever the step.)
    """
    levels = np.array([1.0, 0.2, 0.6, 0.4]) * umax

    def u(t):
        return levels[int(np.floor(t / SWITCH + 1e-9)) % levels.size]

    return u


class ScheduleController:
    """Python controller that ignores its measurements and follows a time schedule."""

    name = "schedule"
    passive = False

    def __init__(self, u):
        self.u = u

    def reset(self, n_devices, dt_control):
        self.n = n_devices

    def command(self, t, y):
        return np.full(self.n, self.u(t))


def test_switched_pressures_match_the_reference_history(lab_structure):
    """Whole histories, engine vs Radau, under a switched (piecewise constant) actuation.

    Measured (max error over 0.8 s / peak), engine at half its default step
    (0.42 ms): drift 0.18%, acceleration 0.61%, force 1.0%.
    """
    st = lab_structure
    umax = float(st.actuation_max[0])
    u = _schedule(umax)
    w = 2 * np.pi * 4.0

    def ag(t):
        return 2.0 * np.sin(w * np.asarray(t)) * np.minimum(np.asarray(t) / 0.3, 1.0)

    T = 0.8
    h0, _ = Engine(st, EngineOptions(jit=False)).step_sizes()
    h = 0.01 / (2 * round(0.01 / h0))
    eng = Engine(st, EngineOptions(jit=False, dt=h, dt_control=0.01))
    t = np.arange(0.0, T + 1e-12, h)
    res = eng.run(Excitation(t, ground_accel=ag(t), name="sine"), ScheduleController(u))
    assert res.success
    # the schedule as (switching times, values): the reference integrates it piece by piece
    tk = np.arange(0.0, T, SWITCH)
    uk = np.array([[u(x)] for x in tk])
    Mi = st.building.M @ np.ones(st.n)
    ref = reference_response(st, lambda tt: -Mi * ag(tt), res.time, (tk, uk))
    assert ref["n_events"] >= 4
    # the engine applied what the reference integrates (sample k: the step ending there)
    np.testing.assert_array_equal(res.actuation[1:, 0], ref["actuation"][1:, 0])
    p = -np.outer(ag(res.time), Mi)
    acc_ref = st.absolute_acceleration(ref["x"], ref["xd"], p, ref["f_nl"], ag(res.time))
    drift_ref = ref["x"] @ st.drift_matrix.T

    def err(a, b):
        return float(np.abs(a - b).max() / np.abs(b).max())

    e = (err(res.drift, drift_ref), err(res.acceleration, acc_ref),
         err(res.device_force[:, 0], ref["f_nl"][:, 0]))
    assert e[0] < 2.5e-3 and e[1] < 1e-2 and e[2] < 1.5e-2, e
    # the switching matters: the reference at constant full pressure is far off
    ref_on = reference_response(st, lambda tt: -Mi * ag(tt), res.time, umax)
    assert err(res.device_force[:, 0], ref_on["f_nl"][:, 0]) > 10 * e[2]


def test_actuation_schedule_is_checked(lab_structure):
    st = lab_structure
    with pytest.raises(InputError, match="increasing"):
        reference_response(st, lambda tt: np.zeros(3), np.array([0.0, 0.1]),
                           (np.array([0.0, 0.0]), np.zeros((2, 1))))


def _zero_drop_errors(st, div):
    """Engine vs Radau with a schedule that drops to 0 Pa: (drift, force) errors / peak."""
    umax = float(st.actuation_max[0])
    levels = np.array([1.0, 0.0, 0.6, 0.4]) * umax

    def u(t):
        return levels[int(np.floor(t / SWITCH + 1e-9)) % levels.size]

    w = 2 * np.pi * 4.0

    def ag(t):
        return 2.0 * np.sin(w * np.asarray(t)) * np.minimum(np.asarray(t) / 0.3, 1.0)

    T = 0.8
    h0, _ = Engine(st, EngineOptions(jit=False)).step_sizes()
    h = 0.01 / (div * round(0.01 / h0))
    eng = Engine(st, EngineOptions(jit=False, dt=h, dt_control=0.01))
    t = np.arange(0.0, T + 1e-12, h)
    res = eng.run(Excitation(t, ground_accel=ag(t), name="sine"), ScheduleController(u))
    tk = np.arange(0.0, T, SWITCH)
    uk = np.array([[u(x)] for x in tk])
    Mi = st.building.M @ np.ones(st.n)
    ref = reference_response(st, lambda tt: -Mi * ag(tt), res.time, (tk, uk))
    drift_ref = ref["x"] @ st.drift_matrix.T
    return (float(np.abs(res.drift - drift_ref).max() / np.abs(drift_ref).max()),
            float(np.abs(res.device_force[:, 0] - ref["f_nl"][:, 0]).max()
                  / np.abs(ref["f_nl"][:, 0]).max()))


def test_a_drop_to_zero_pressure_is_a_known_step_independent_error(lab_structure):
    """Known limit, characterised. At a drop to 0 Pa the bristle state collapses within
    microseconds and ``sigma1 zdot`` gives an impulse the reference integrates and the
    engine's end-of-step force misses: measured at half the default step, 1.1% drift
    and 3.4% force error over 0.8 s (the switched schedule without 0 Pa: 0.18%, 1.0%);
    at an eighth of the step 0.99% and 2.9% (slow test below): it does not go with h."""
    e = _zero_drop_errors(lab_structure, 2)
    assert 5e-3 < e[0] < 2e-2 and e[1] < 5e-2, e


@pytest.mark.slow
def test_the_zero_pressure_error_does_not_shrink_with_the_step(lab_structure):
    coarse, fine = _zero_drop_errors(lab_structure, 2), _zero_drop_errors(lab_structure, 8)
    assert fine[0] > 0.7 * coarse[0], (coarse, fine)
