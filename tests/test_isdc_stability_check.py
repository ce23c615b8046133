"""ISDC's "context" stability check on dyke3 with the MR damper at floor 1 (3DOF study).

The check against an independent sampled-data model of the same loop built from M, K, C,
and the limitation stated in :mod:`mfdopt.control.isdc`: with the collocated floor-1
displacement, ISDC's quarter-period gain shape drives mode 2 unstable, and no candidate
the rule can make from the study's initial setting is stable
(``design/controllers/threedof/stability_check.py`` prints the full evidence).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import eigh, expm

from mfdopt.control.context import controller_context
from mfdopt.control.isdc import ISDC, ISDCSettings, damping_gain_shape
from mfdopt.models.building_io import load_building
from mfdopt.models.layout import uniform_layout
from mfdopt.simulate.sensors import Sensors
from mfdopt.simulate.structure import build_structure

DT = 1e-3  # control period [s]
TAU0, G0 = 0.046, 3.0e5  # initial setting of design/controllers/threedof/isdc.toml


def _isdc(floor: int):
    b = load_building("dyke3")
    st = build_structure(b, uniform_layout([1], brace="chevron", params="mr-dyke1996"))
    ctx = controller_context(st, Sensors((f"displacement:{floor}", "stroke_rate:1")), DT)
    s = ISDCSettings(tau=TAU0, gains=(0.0, G0), channels=(f"displacement_{floor}",),
                     force_capacity=1000.0, window=500, tau_min=0.005, tau_max=0.15,
                     stability_nodes=12, stability_modes=3)
    c = ISDC(s, ctx)
    c.reset(1, DT)
    return b, c


def _sampled_abscissa(b, floor: int, gains, lag: int, h: float) -> tuple[float, float]:
    """Rightmost root [1/s] and its frequency [Hz] of ``u = sum g_i y(t - i lag h)`` (ZOH).

    Plant from M, K, C: ``u`` [N] pushes floor 1 (the SDOF convention of the
    controllers), ``y`` the displacement of ``floor``; state ``[z_k, y_{k-1}, ..]``.
    """
    M, K, C = (np.asarray(m, float) for m in (b.M, b.K, b.C))
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    B = np.r_[np.zeros(n), Mi[:, 0]]
    cy = np.zeros(2 * n)
    cy[floor - 1] = 1.0
    E = expm(np.block([[A, B[:, None]], [np.zeros((1, 2 * n + 1))]]) * h)
    Ad, Bd = E[: 2 * n, : 2 * n], E[: 2 * n, 2 * n]
    L = (len(gains) - 1) * lag
    T = np.zeros((2 * n + L, 2 * n + L))
    T[: 2 * n, : 2 * n] = Ad + gains[0] * np.outer(Bd, cy)
    for i in range(1, len(gains)):
        T[: 2 * n, 2 * n + i * lag - 1] += gains[i] * Bd
    T[2 * n, : 2 * n] = cy
    T[2 * n + 1:, 2 * n: 2 * n + L - 1] = np.eye(L - 1)
    mu = np.linalg.eigvals(T)
    s = np.log(mu[np.argmax(np.abs(mu))]) / h
    return float(s.real), float(abs(s.imag) / (2 * math.pi))


@pytest.mark.parametrize("floor, tau, gains", [
    (1, TAU0, (0.0, G0)),  # the study's initial setting: unstable (mode 2)
    (3, TAU0, (0.0, G0)),  # same setting, sensor 3: stable
    (1, 0.083, (0.0, 8785.35 * math.pi / (2 * 0.083))),  # the stable window at 81-85 ms
    (1, 0.030, (0.0, 1.0e5, 0.0, -5.0e4)),  # d = 4, a third-party gain vector
])
def test_context_check_matches_an_independent_sampled_data_loop(floor, tau, gains):
    b, c = _isdc(floor)
    lag = round(tau / DT)
    a = c.check(lag, np.asarray(gains, float))
    # sampled at 0.2 ms the zero-order hold adds ~0.1 ms of delay: agreement to 0.1 1/s
    ref, _ = _sampled_abscissa(b, floor, gains, lag * 5, 2e-4)
    assert a == pytest.approx(ref, abs=0.1)
    assert (a < 0) == (ref < 0)


def test_collocated_initial_setting_is_unstable_in_mode_two_and_not_with_sensor_three():
    b, c1 = _isdc(1)
    _, c3 = _isdc(3)
    gains = np.array([0.0, G0])
    lag = round(TAU0 / DT)
    a1, a3 = c1.check(lag, gains), c3.check(lag, gains)
    ref1, f1 = _sampled_abscissa(b, 1, gains, lag, DT)  # the 1 ms loop as the controller runs
    w2, _ = eigh(np.asarray(b.K, float), np.asarray(b.M, float))
    f_mode2 = math.sqrt(w2[1]) / (2 * math.pi)
    assert 5.5 < a1 < 6.5 and 5.5 < ref1 < 6.5
    assert abs(f1 - f_mode2) < 0.5  # 15.9 Hz against mode 2 at 15.8 Hz
    assert a3 < -1.5


def test_no_candidate_the_rule_can_make_from_the_initial_setting_is_stable():
    """Candidates keep c_eq (tau, d) or double it (gains, the RMS target asks for more).

    Even half the initial magnitude is unstable at the initial delay, and the initial
    magnitude is unstable over the mutual-information delays of the El Centro run
    (35-76 ms); d = 3 gives the d = 2 loop.
    """
    _, c = _isdc(1)
    lag0 = round(TAU0 / DT)
    ceq0 = G0 / (math.pi / (2 * TAU0))
    shape = damping_gain_shape(2, lag0, DT)
    assert c.check(lag0, 0.5 * ceq0 * shape) > 0
    assert c.check(lag0, 2.0 * ceq0 * shape) > 0
    for lag in range(35, 77):
        assert c.check(lag, ceq0 * damping_gain_shape(2, lag, DT)) > 0, lag
    g3 = ceq0 * damping_gain_shape(3, lag0, DT)
    assert np.allclose(g3, [0.0, G0, 0.0], atol=1e-6)
    assert c.check(lag0, g3) == pytest.approx(c.check(lag0, ceq0 * shape), abs=1e-9)
    # the stable settings exist, but away from the candidates
    assert c.check(lag0, 0.05 * ceq0 * shape) < 0
    assert c.check(83, ceq0 * damping_gain_shape(2, 83, DT)) < 0
