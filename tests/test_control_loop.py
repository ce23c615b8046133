"""Controller laws in the loop: named inputs (t, u_applied), internals, delay, actuator lag."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from mfdopt.errors import InputError
from mfdopt.models.parameters import ParameterSet
from mfdopt.simulate.engine import Engine, EngineOptions, Excitation, reference_response
from mfdopt.simulate.loop_law import actuator_function, lag_factors, normal_law
from mfdopt.simulate.structure import build_structure

DTC = 0.01
TAU = 0.015  # [s] actuator time constant of the tests (1.5 control periods)


def _lagged(st, tau=TAU):
    ps = replace(st.params[int(st.nonlinear[0])], actuator_tau_s=tau,
                 actuator_tau_source="test value")
    return build_structure(st.building, st.layout, params={0: ps})


def _sine(T=0.6, h=None):
    t = np.arange(0.0, T + 1e-12, h)
    ag = 2.0 * np.sin(2 * np.pi * 4.0 * t) * np.minimum(t / 0.3, 1.0)
    return Excitation(t, ground_accel=ag, name="sine"), t, ag


class SchedulePy:
    """Python controller: a time schedule; records the applied actuation it is given."""

    name = "schedule"
    passive = False

    def __init__(self, umax):
        self.levels = np.array([1.0, 0.2, 0.6, 0.4, 1.3]) * umax  # 1.3: clipped
        self.seen = []

    def reset(self, n_devices, dt_control):
        self.n = n_devices
        self.seen = []

    def command(self, t, y, u_applied=None):
        self.seen.append(np.array(u_applied))
        return np.full(self.n, self.levels[int(np.floor(t / 0.05 + 1e-9)) % 5])


class ScheduleSym:
    """The same schedule as a symbolic law reading ``t`` and ``u_applied`` by name,
    recording both as internals."""

    name = "schedule-sym"
    passive = False

    def __init__(self, umax):
        self.umax = umax

    def reset(self, n_devices, dt_control):
        pass

    def build_law(self, n_devices, n_measurements, dt_control):
        y, c, t = ca.SX.sym("y", n_measurements), ca.SX.sym("c", 0), ca.SX.sym("t")
        ua = ca.SX.sym("u_applied", n_devices)
        k = ca.floor(t / 0.05 + 1e-9)
        idx = k - 5 * ca.floor(k / 5)
        lv = np.array([1.0, 0.2, 0.6, 0.4, 1.3]) * self.umax
        u = ca.pw_const(idx, ca.DM([0.5, 1.5, 2.5, 3.5]), ca.DM(lv))
        law = ca.Function("law_sched", [t, y, ua, c],
                          [ca.repmat(u, n_devices, 1), c, ua, t],
                          ["t", "y", "u_applied", "c"], ["u", "c_next", "seen", "time"])
        return law, np.zeros(0)


def test_normal_law_maps_inputs_by_name_and_keeps_old_forms():
    y, c, g = ca.SX.sym("y", 2), ca.SX.sym("c", 1), ca.SX.sym("g", 1)
    old = ca.Function("old", [y, c], [y[0] + c, c + 1])
    f, internals = normal_law(old)
    assert internals == () and f.name_in() == ["y", "c", "g", "t", "u_applied"]
    assert float(f([2.0, 0.0], 1.0, ca.DM(0, 1), 0.0, 0.0)[0]) == 3.0
    with_g = ca.Function("with_g", [y, c, g], [g * y[0], c])  # positional y, c, g
    assert float(normal_law(with_g)[0]([2.0, 0.0], 1.0, 4.0, 0.0, 0.0)[0]) == 8.0
    t, ua = ca.SX.sym("t"), ca.SX.sym("u_applied")
    named = ca.Function("named", [ua, y, t, c], [t * ua, c, y[1]],
                        ["u_applied", "y", "t", "c"], ["u", "c_next", "force"])
    f, internals = normal_law(named)
    assert internals == (("force", 1),)
    u, _, z = f([1.0, 5.0], 0.0, ca.DM(0, 1), 2.0, 3.0)
    assert float(u) == 6.0 and float(z) == 5.0
    bad = ca.Function("bad", [y, c, t, ua], [y[0], c])  # unnamed 4-input law
    with pytest.raises(InputError, match="name its"):
        normal_law(bad)


def test_actuator_step_is_the_exact_exponential_and_respects_the_rate_limit():
    h, N = 1e-3, 10
    a = lag_factors([TAU, None], h)
    assert a[1] == 0.0 and a[0] == pytest.approx(np.exp(-h / TAU))
    U = np.asarray(actuator_function(a, N, h, np.inf)([2.0, 5.0], [0.5, 0.0], [1.0, 4.0]))
    t = h * np.arange(1, N + 1)
    # clipped command 1.0 (device 1), no lag on device 2: the clipped command at once
    np.testing.assert_allclose(U[0], 1.0 + (0.5 - 1.0) * np.exp(-t / TAU), rtol=1e-13)
    np.testing.assert_array_equal(U[1], 4.0)
    U = np.asarray(actuator_function(a, N, h, 100.0)([1.0, 4.0], [0.0, 0.0], [1.0, 4.0]))
    assert np.all(np.diff(np.c_[np.zeros(2), U], axis=1) <= 100.0 * h + 1e-15)


def test_lag_and_delay_against_the_reference_with_the_shifted_commands(lab_structure):
    """Engine (Python controller) with a 2-period delay and a 15 ms lag against Radau.

    The reference integrates the lag as an ODE from the issued commands shifted
    by the delay. Measured (max error / peak, 0.6 s, step 0.42 ms, reference
    rtol 1e-8): actuation 2.4e-9 (the exponential step is exact: 4.2e-11 with
    rtol 1e-9 and a step limit), drift 0.049%, force 0.34%.
    """
    st = _lagged(lab_structure)
    umax = float(st.actuation_max[0])
    h0, _ = Engine(st, EngineOptions(jit=False)).step_sizes()
    h = DTC / (2 * round(DTC / h0))
    exc, t, ag = _sine(h=h)
    D = 2
    eng = Engine(st, EngineOptions(jit=False, dt=h, dt_control=DTC, computation_delay=D))
    ctrl = SchedulePy(umax)
    res = eng.run(exc, ctrl)
    assert res.success
    issued = res.commands[:, 0]
    tk = res.command_time
    applied = np.r_[np.zeros(D), issued[:-D]]  # what acts over each period
    Mi = st.building.M @ np.ones(st.n)

    def ag_of(tt):
        return 2.0 * np.sin(2 * np.pi * 4.0 * tt) * min(tt / 0.3, 1.0)

    ref = reference_response(st, lambda tt: -Mi * ag_of(tt), res.time, (tk, applied[:, None]),
                             rtol=1e-8)

    def err(a, b):
        return float(np.abs(a - b).max() / np.abs(b).max())

    e_u = err(res.actuation[:, 0], ref["actuation"][:, 0])
    e_d = err(res.drift, ref["x"] @ st.drift_matrix.T)
    e_f = err(res.device_force[:, 0], ref["f_nl"][:, 0])
    assert e_u < 1e-6 and e_d < 1.5e-3 and e_f < 1e-2, (e_u, e_d, e_f)
    # the controller saw the applied actuation at each period start (0 while waiting)
    seen = np.array(ctrl.seen)[:, 0]
    n_sub = int(round(DTC / h))
    np.testing.assert_allclose(seen, res.actuation[::n_sub][: seen.size, 0], rtol=0, atol=1e-9)
    assert np.all(seen[: D + 1] == 0.0)
    # the lag and the delay matter: the held (delayed or not) commands are far off
    held = np.repeat(np.clip(applied, 0, umax), n_sub)[: res.time.size - 1]
    held_now = np.repeat(np.clip(issued, 0, umax), n_sub)[: res.time.size - 1]
    assert err(res.actuation[1:, 0], held) > 0.1 and err(res.actuation[1:, 0], held_now) > 0.1


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_compiled_and_python_loops_agree_with_delay_and_lag(lab_structure, delay):
    """The symbolic law compiled into the loop and the same schedule from Python: same run."""
    st = _lagged(lab_structure)
    umax = float(st.actuation_max[0])
    exc, _, _ = _sine(T=0.4, h=1e-3)
    o = EngineOptions(jit=False, dt_control=DTC, computation_delay=delay)
    r_sym = Engine(st, o).run(exc, ScheduleSym(umax))
    py = SchedulePy(umax)
    r_py = Engine(st, o).run(exc, py)
    assert r_sym.compiled_loop and not r_py.compiled_loop
    np.testing.assert_allclose(r_sym.commands, r_py.commands, rtol=1e-14)
    np.testing.assert_allclose(r_sym.actuation, r_py.actuation, rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(r_sym.displacement, r_py.displacement, rtol=1e-10, atol=1e-15)
    # the law's internals are recorded: the time and the applied actuation it was given
    hist = r_sym.controller_history
    np.testing.assert_allclose(hist["time"][:, 0], r_sym.command_time, atol=1e-12)
    np.testing.assert_allclose(hist["seen"][:, 0], np.array(py.seen)[:, 0], atol=1e-6)
    if delay:
        assert np.all(hist["seen"][: delay + 1, 0] == 0.0)
        assert hist["seen"][delay + 2, 0] > 0.0


def test_delay_shifts_what_the_devices_get(lab_structure):
    st = lab_structure
    umax = float(st.actuation_max[0])
    exc, _, _ = _sine(T=0.3, h=1e-3)
    r0 = Engine(st, EngineOptions(jit=False, dt_control=DTC)).run(exc, ScheduleSym(umax))
    r2 = Engine(st, EngineOptions(jit=False, dt_control=DTC, computation_delay=2)).run(
        exc, ScheduleSym(umax))
    n_sub = int(round(DTC / r0.dt))
    a0 = r0.actuation[n_sub::n_sub, 0]  # end of each period: what acted over it
    a2 = r2.actuation[n_sub::n_sub, 0]
    np.testing.assert_array_equal(a2[2:], a0[:-2])
    assert np.all(a2[:2] == 0.0) and np.all(a0 <= umax)
    with pytest.raises(InputError, match="computation_delay"):
        EngineOptions(computation_delay=-1)


def test_parameter_set_actuator_time_constant_round_trips_and_needs_a_source(lab_structure):
    ps = lab_structure.params[int(lab_structure.nonlinear[0])]
    lag = replace(ps, actuator_tau_s=0.02, actuator_tau_source="measured step response")
    d = lag.to_dict()
    assert d["actuation"]["tau_s"] == 0.02
    back = ParameterSet.from_dict(d)
    assert back.actuator_tau_s == 0.02 and back.actuator_tau_source.startswith("measured")
    assert "tau_s" not in ps.to_dict()["actuation"]
    with pytest.raises(InputError, match="tau_source"):
        replace(ps, actuator_tau_s=0.02)
    d["actuation"]["tau_s"] = -1.0
    with pytest.raises(InputError, match="tau_s"):
        ParameterSet.from_dict(d, origin="x.json")



def test_delay_feedback_history_records_the_applied_actuation(lab_structure):
    """MDC (a Python controller) is given the actuation the device has, lag and delay included."""
    from mfdopt.control.context import controller_context
    from mfdopt.control.mdc import MDC, MDCSettings, structure_defaults
    from mfdopt.simulate.sensors import Sensors

    st = _lagged(lab_structure)
    sensors = Sensors(("stroke:all",))
    ctx = controller_context(st, sensors, DTC)
    d = structure_defaults(ctx)
    ctrl = MDC(MDCSettings(tau=d.tau, gains=(0.0, d.gain), channels=d.channels,
                           force_capacity=300.0), ctx)
    exc, _, _ = _sine(T=0.5, h=1e-3)
    res = Engine(st, EngineOptions(jit=False, dt_control=DTC, computation_delay=1),
                 sensors).run(exc, ctrl)
    h = res.controller_history
    n_sub = int(round(DTC / res.dt))
    np.testing.assert_allclose(h["applied"][:, 0], res.actuation[::n_sub][: len(h["t"]), 0],
                               rtol=0, atol=1e-9)
    # lagged and delayed: what the device had differs from what was asked
    assert np.abs(h["applied"][1:, 0] - h["command"][1:, 0]).max() > 0.1 * st.actuation_max[0]


def test_gradients_through_the_actuator_lag_and_delay(lab_structure):
    """The adjoint of a loop with lag and delay (sequence period, SX sub-step) against
    central differences: a passive command and a device parameter."""
    from mfdopt.control.passive import PassiveController

    st = _lagged(lab_structure)
    eng = Engine(st, EngineOptions(jit=False, dt=0.001, computation_delay=2))
    rng = np.random.default_rng(3)
    t = np.arange(0, 0.6, 0.001)
    a = sum(np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
            for f in rng.uniform(2.0, 25.0, 12))
    exc = Excitation(t, ground_accel=4.0 * a / 3 * np.minimum(t / 0.1, 1), name="broadband")
    ctrl = PassiveController(3e5)
    measures = ["ks_drift_ratio[0]", "ks_device_force[0]", "energy[0]"]
    wrt = ["gains[0]", "theta[0].Cc_fwd"]
    g = eng.gradient(exc, ctrl, measures=measures, wrt=wrt, mode="reverse")
    assert g.success
    p0 = eng.parameters(ctrl)
    fd = np.zeros((len(measures), len(wrt)))
    for q, w in enumerate(wrt):
        v = p0.value(w, st)
        d = 1e-6 * abs(v)
        m = [eng.run(exc, ctrl, params=p0.with_value(w, v + s * d, st)).measures
             for s in (1.0, -1.0)]
        fd[:, q] = [(getattr(m[0], nm.split("[")[0])[0] - getattr(m[1], nm.split("[")[0])[0])
                    / (2 * d) for nm in measures]

    def _rel(a, b):
        return np.abs(a - b) / np.maximum(np.abs(b), 1e-12 * np.abs(b).max(axis=0,
                                                                         keepdims=True))

    assert _rel(g.jacobian, fd).max() < 1e-4
    # the lag matters to the gradient: without it the derivative differs
    g0 = Engine(st, EngineOptions(jit=False, dt=0.001, computation_delay=2,
                                  actuator_lag=False)).gradient(
        exc, ctrl, measures=measures, wrt=wrt, mode="reverse")
    assert _rel(g0.jacobian, g.jacobian).max() > 1e-2


def test_batch_runs_with_lag_and_delay_give_the_single_runs_measures(lab_structure):
    from mfdopt.control.passive import PassiveController

    st = _lagged(lab_structure)
    exc, _, _ = _sine(T=0.3, h=1e-3)
    eng = Engine(st, EngineOptions(jit=False, dt_control=DTC, computation_delay=2))
    ctrl = PassiveController(3e5)
    b = eng.run_batch([exc, exc], ctrl)
    r = eng.run(exc, ctrl)
    assert b.success
    np.testing.assert_allclose(b.measures[1].max_drift_ratio, r.measures.max_drift_ratio,
                               rtol=1e-12)
    # the delay and the lag are in the batch too: without them the run differs (a
    # constant command: only the first periods change, dissipated energy by 8e-5)
    b0 = Engine(st, EngineOptions(jit=False, dt_control=DTC, actuator_lag=False)).run_batch(
        [exc], ctrl)
    assert abs(b0.measures[0].energy[0] / b.measures[0].energy[0] - 1) > 1e-5
