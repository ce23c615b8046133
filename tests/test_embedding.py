"""Delay embedding: mutual-information delay and false-nearest-neighbour dimension."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mfdopt.control.embedding import (
    default_bins,
    delay_from_mutual_information,
    embedding_dimension,
    false_nearest_neighbours,
    false_nearest_neighbours_steps,
    first_minimum,
    mutual_information,
)
from mfdopt.errors import InputError

DT = 0.01


def _lorenz_x(n: int) -> np.ndarray:
    def rhs(t, s):
        return [10.0 * (s[1] - s[0]), s[0] * (28.0 - s[2]) - s[1], s[0] * s[1] - 8.0 / 3.0 * s[2]]

    t = 20.0 + DT * np.arange(n)  # 20 s of transient dropped
    sol = solve_ivp(rhs, (0.0, t[-1]), [1.0, 1.0, 1.0], t_eval=t, rtol=1e-10, atol=1e-10)
    return sol.y[0]


@pytest.mark.parametrize("noise", [0.0, 0.1])
@pytest.mark.parametrize("n", [200, 1000])
@pytest.mark.parametrize("period_samples", [40, 100])
def test_mutual_information_delay_of_a_sinusoid_is_a_quarter_period(noise, n, period_samples):
    rng = np.random.default_rng(3)
    k = np.arange(n)
    x = np.sin(2 * np.pi * k / period_samples + 0.3)
    x = x + noise * np.std(x) * rng.standard_normal(n)  # noise: 10 % of the signal's std
    est = delay_from_mutual_information(x, max_lag=period_samples // 2 + period_samples // 4)
    assert est.clear
    # tolerance: 2 samples or 5 % of T/4, whichever is larger
    tol = max(2.0, 0.05 * period_samples / 4)
    assert abs(est.lag - period_samples / 4) <= tol


def test_mutual_information_of_white_noise_is_the_estimator_bias_only():
    rng = np.random.default_rng(0)
    white = rng.standard_normal(2000)
    mi = mutual_information(white, 20)
    # independent samples: r ~ N(0, 1/N), so I ~ r^2 / 2 is of order 1 / (2 N) = 2.5e-4
    assert np.argmax(mi) == 0 and np.max(mi[1:]) < 5e-3
    nb = default_bins(white.size)
    mih = mutual_information(white, 20, estimator="histogram")
    # plug-in histogram: only its Miller-Madow bias (B - 1)^2 / (2 N) is left at lags > 0
    bias = (nb - 1) ** 2 / (2 * white.size)
    assert np.argmax(mih) == 0
    assert 0.7 * bias < np.mean(mih[1:]) < 1.3 * bias
    assert default_bins(200) == 6 and default_bins(1000) == 14


def test_first_minimum_fallback_when_curve_has_no_minimum():
    v = np.exp(-np.arange(30) / 5.0)  # monotone: falls below v0/e at index 5
    k, clear = first_minimum(v, smooth=1)
    assert not clear and k == 6  # first index strictly below v0 / e
    k2, clear2 = first_minimum(np.r_[3.0, 2.0, 1.0, 2.0], smooth=1)
    assert clear2 and k2 == 2


def test_fnn_gives_three_for_the_lorenz_attractor():
    x = _lorenz_x(1000)
    frac = false_nearest_neighbours(x, lag=10, d_max=5)  # lag 0.1 s
    assert frac[0] > 0.5  # d = 1 folds the attractor
    assert frac[1] > 0.01  # d = 2 still crosses itself
    assert embedding_dimension(frac) == 3


@pytest.mark.parametrize("zeta", [0.0, 0.01])
def test_fnn_gives_two_for_a_linear_oscillator(zeta):
    t = DT * np.arange(1000)
    w = 2 * np.pi * 1.0
    wd = w * np.sqrt(1 - zeta**2)
    x = np.exp(-zeta * w * t) * np.cos(wd * t)
    lag = delay_from_mutual_information(x, 60).lag
    frac = false_nearest_neighbours(x, lag, d_max=4)
    assert frac[0] > 0.2
    assert embedding_dimension(frac) == 2


@pytest.mark.parametrize("chunk", [1, 64, 100])
def test_fnn_in_bounded_steps_equals_the_one_shot_fractions(chunk):
    # the pieces of the anytime schedule partition the same computation: equal bit for bit
    x = _lorenz_x(1000)
    want = false_nearest_neighbours(x, lag=10, d_max=4, dims=(2, 3))
    steps = false_nearest_neighbours_steps(x, lag=10, d_max=4, dims=(2, 3), chunk=chunk)
    pieces = 0
    while True:
        try:
            next(steps)
            pieces += 1
        except StopIteration as done:
            got = done.value
            break
    np.testing.assert_array_equal(got, want)
    assert got[1] > 0.01 > got[2]  # d = 3 on the Lorenz attractor, as in one shot
    # one tree build plus ceil(256 / chunk) queries per dimension
    assert pieces == 2 * (1 + -(-256 // chunk))


def test_bad_windows_raise_one_line_errors():
    with pytest.raises(InputError, match="max_lag"):
        mutual_information(np.arange(100.0), 80)
    with pytest.raises(InputError, match="too few"):
        false_nearest_neighbours(np.sin(np.arange(50.0)), lag=20, d_max=3)
    with pytest.raises(InputError, match="NaN"):
        mutual_information(np.r_[np.ones(20), np.nan], 3)
    with pytest.raises(InputError, match="estimator"):
        mutual_information(np.arange(100.0), 3, estimator="kde")
