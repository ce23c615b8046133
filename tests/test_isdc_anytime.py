"""ISDC's anytime schedule: the same updates as the one-shot update, spread over control periods."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial import cKDTree

from mfdopt.control import delay_stability as delay_stability_module
from mfdopt.control import embedding
from mfdopt.control import isdc as isdc_module
from mfdopt.control.delay_stability import delay_stability, sdof_delay_system
from mfdopt.control.isdc import ISDC, ISDCSettings

M = 1.0
W = 2 * np.pi
K = M * W**2
C = 2 * 0.02 * M * W
DT = 0.005


def _recorded(n: int) -> np.ndarray:
    """Response [x, x'] of the 1 Hz SDOF to a two-tone load plus 5 % noise, every DT."""
    A = np.array([[0.0, 1.0], [-K / M, -C / M]])
    Ad = expm(A * DT)
    Bd = np.linalg.solve(A, Ad - np.eye(2)) @ np.array([0.0, 1.0 / M])
    z = np.zeros(2)
    out = np.zeros((n, 2))
    for i in range(n):
        out[i] = z
        t = i * DT
        z = Ad @ z + Bd * (np.sin(W * t) + 3.0 * np.sin(2.9 * W * t))
    rng = np.random.default_rng(1)
    return out + 0.05 * out.std(axis=0) * rng.standard_normal(out.shape)


def _drive(anytime: bool, y: np.ndarray, window: int, every: int) -> ISDC:
    c = _drive_settings(window, every, y, anytime=anytime)
    for i, yy in enumerate(y):  # open loop: both see the same measurements
        c.command(i * DT, yy)
    return c


def _drive_settings(window: int, every: int, y: np.ndarray, **kw) -> ISDC:
    s = ISDCSettings(
        tau=0.25,
        gains=(0.0, 0.5),
        window=window,
        recompute_every=every,
        tau_min=0.05,
        tau_max=0.6,
        d_max=4,
        target_force=0.05,
        stability="sdof",
        sdof_mass=M,
        sdof_stiffness=K,
        sdof_damping=C,
        **kw,
    )
    c = ISDC(s, realise=lambda f, v: f)
    c.reset(1, DT)
    return c


@pytest.mark.parametrize("window", [200, 600])
def test_anytime_updates_equal_the_one_shot_updates_a_few_periods_later(window):
    every = 20
    y = _recorded(window + 40 * every)
    one = _drive(False, y, window, every)
    any_ = _drive(True, y, window, every)
    assert len(one.updates) == len(any_.updates) >= 20
    kinds = {u.quantity for u in one.updates}
    assert {"tau", "gains"} <= kinds and (window > 200 or "d" in kinds)
    for a, b in zip(one.updates, any_.updates, strict=True):
        assert (a.quantity, a.accepted) == (b.quantity, b.accepted)
        assert a.candidate_tau == b.candidate_tau
        np.testing.assert_allclose(b.candidate_gains, a.candidate_gains, rtol=1e-13, atol=0)
        assert abs(a.abscissa - b.abscissa) < 1e-10
        # same window; the verdict a bounded number of periods later, before the next update
        assert b.t_window == a.t_window == a.t
        lag_periods = round((b.t - b.t_window) / DT)
        # gains: loop, generator, eigenvalues, Newton; tau: 1 more (the MI minimum);
        # d: up to 2 x (1 tree + 4 queries) more
        want = {"gains": (4, 4), "tau": (5, 5), "d": (5, 14)}[a.quantity]
        assert want[0] <= lag_periods <= want[1] < every
    # the cheap check (history-only generator, refinement from the right) against the full one
    for u in any_.updates:
        full = delay_stability(sdof_delay_system(M, C, K, u.candidate_tau, u.candidate_gains))
        assert abs(u.abscissa - full.abscissa) < 1e-9
        assert u.accepted == (full.abscissa < 0)
    # the law holds the old gains until the verdict: the histories differ only there
    h1, h2 = one.history_arrays(), any_.history_arrays()
    assert np.array_equal(h1["t"], h2["t"])
    assert not np.array_equal(h1["tau"], h2["tau"]) or not np.array_equal(h1["d"], h2["d"])
    first = round(any_.updates[0].t_window / DT)
    np.testing.assert_array_equal(h1["force"][:first], h2["force"][:first])


def test_sliced_mi_delay_is_the_vmdc_delay():
    y = _recorded(3000)[:, 0]
    c = _drive_settings(600, 20, y)
    for start in range(0, 2400, 150):
        x = y[start : start + 600]
        steps = c._mi_lag_steps(x)
        next(steps)
        with pytest.raises(StopIteration) as done:
            next(steps)
        assert done.value.value == c._mi_lag(x)  # VMDC's one-shot delay


def test_anytime_update_work_is_one_slice_per_period(monkeypatch):
    window, every = 200, 20
    y = _recorded(window + 20 * every)
    work = {"trees": 0, "queries": 0}

    class CountingTree(cKDTree):
        def __init__(self, data, *a, **kw):
            work["trees"] += 1
            super().__init__(data, *a, **kw)

        def query(self, x, *a, **kw):
            work["queries"] += 1
            assert len(x) <= 32
            return super().query(x, *a, **kw)

    monkeypatch.setattr(embedding, "cKDTree", CountingTree)
    eig = {"n": 0}
    real_eig = delay_stability_module.rightmost_eigenvalues

    def counting_eig(*a, **kw):
        eig["n"] += 1
        return real_eig(*a, **kw)

    monkeypatch.setattr(isdc_module, "rightmost_eigenvalues", counting_eig)
    c = _drive_settings(window, every, y, fnn_chunk=32)
    per_period = []
    for i, yy in enumerate(y):
        before = (work["trees"], work["queries"], eig["n"])
        c.command(i * DT, yy)
        after = (work["trees"], work["queries"], eig["n"])
        per_period.append([n - b for n, b in zip(after, before, strict=True)])
    per_period = np.array(per_period)
    assert per_period.sum(axis=0).min() >= 2  # trees, queries and checks all happened
    # at most one piece of FNN or eigenvalue work per control period
    assert per_period.sum(axis=1).max() == 1
    assert any(u.quantity == "d" for u in c.updates)
