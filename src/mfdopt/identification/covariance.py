"""Uncertainty of a joint fit: sandwich covariance with a white-plus-AR(1) residual model
and the stroke noise propagated through the model by Monte Carlo.

Gauss-Newton sandwich ``B M B`` with ``B = (J^T J)^+``; the middle term ``M``
holds white force noise and an AR(1) drift per test (correlation time pooled
over the tests), plus the noise of the recorded stroke propagated through the
fitted model (:func:`input_noise_meat`), since the measured stroke is the
model's input.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mfdopt.identification.problem import JointProblem


def _ar1_filter(J: np.ndarray, rho: float) -> np.ndarray:
    """``R J`` with ``R_ij = rho^|i-j|``, by a forward and a backward recursion."""
    from scipy.signal import lfilter

    fwd = lfilter([1.0], [1.0, -rho], J, axis=0)
    bwd = lfilter([1.0], [1.0, -rho], J[::-1], axis=0)[::-1]
    return fwd + bwd - J


def _autocov(r: np.ndarray, lag: int) -> float:
    # not demeaned: the noise has zero mean by model, and its mean over a test
    # (slow drift) is part of what the intervals must reflect
    return float(r[:-lag] @ r[lag:]) / r.size if 0 < lag < r.size else float(r @ r) / r.size


def correlated_meat(r: np.ndarray, J: np.ndarray, segments: list[int], dts: list[float],
                     lag_s: float = 0.5, input_var: list[float] | None = None):
    """``J^T Sigma J`` with a white-plus-AR(1) residual covariance per test.

    Slow sensor drift and systematic model error make the residuals of a test
    correlated over many samples; treating them as white would make the
    intervals far too narrow. The noise model is white noise plus a
    first-order (AR(1)) process whose correlation time ``tau`` is shared by all
    tests (one instrument) and estimated from the pooled autocovariances at
    ``lag_s`` and ``2 lag_s`` (``c(2L)/c(L) = exp(-L/tau)``); the two variances
    are estimated per test (``c(0) = sw2 + sd2``, ``c(L) = sd2 exp(-L/tau)``).
    ``input_var`` is the part of each test's residual variance that the noise of
    the recorded stroke causes (see :func:`input_noise_meat`, which accounts for
    it where it sits); it is taken out of the white variance here.
    """
    p = J.shape[1]
    parts, start = [], 0
    for n in segments:
        parts.append((r[start:start + n], J[start:start + n]))
        start += n
    c1s, c2s = [], []
    for (rr, _), dt in zip(parts, dts, strict=True):
        m = max(1, int(round(lag_s / dt)))
        ok = rr.size > 4 * m
        c1s.append(_autocov(rr, m) if ok else 0.0)
        c2s.append(_autocov(rr, 2 * m) if ok else 0.0)
    c1, c2 = sum(c1s), sum(c2s)
    tau = -lag_s / np.log(c2 / c1) if (c1 > 0 and 0 < c2 < c1) else 0.0
    meat = np.zeros((p, p))
    models = []
    input_var = input_var or [0.0] * len(parts)
    for (rr, JJ), dt, c1i, vin in zip(parts, dts, c1s, input_var, strict=True):
        c0 = _autocov(rr, 0)
        if tau > 0 and c1i > 0:
            rho = float(np.exp(-dt / tau))
            sd2 = min(c1i * float(np.exp(lag_s / tau)), c0)
        else:
            rho, sd2 = 0.0, 0.0
        # what the stroke noise explains is not sensor noise of the force (kept >= 10%)
        sw2 = max(c0 - sd2 - vin, 0.1 * (c0 - sd2))
        meat += sw2 * (JJ.T @ JJ)
        if sd2 > 0:
            meat += sd2 * (JJ.T @ _ar1_filter(JJ, rho))
        models.append({"white_var": sw2, "ar1_var": sd2, "ar1_rho": rho, "tau_s": tau,
                       "input_var": vin})
    return 0.5 * (meat + meat.T), models


def input_noise_meat(problem: JointProblem, xi: np.ndarray, J: np.ndarray, draws: int,
                      seed: int, resid_var: list[float] | None = None,
                      pilot: int = 8) -> tuple[np.ndarray, list[float]]:
    """Covariance of the score ``J^T r`` caused by the noise of the recorded stroke.

    The model is driven by the measured stroke, so the stroke's noise (what the
    smoothing leaves of it) reaches the force through the model: strongly where
    the force is stiff in the stroke (release, anchor rise; through the latched
    reversal positions too), not at all in sliding. Least squares treats the
    input as exact, and a residual model with one variance per test spreads this
    error evenly, so the intervals of the parameters whose information sits
    exactly there come out too narrow. Here it is propagated by Monte Carlo:
    ``draws`` replicas of the noise (white at the file's noise level, smoothed
    with the same Savitzky-Golay window, decimated like the data; a recorded
    velocity gets its own white noise) drive the fitted model, and the spread of
    the resulting scores is added to the meat of the sandwich. Returns that
    meat and, per test, the mean residual variance it explains.

    A pilot of ``pilot`` replicas comes first: where the stroke noise explains
    under 1% of every test's residual variance ``resid_var`` (real data, whose
    residual is model error), the pilot's estimate is kept, being negligible
    anyway, and the remaining replicas are skipped.
    """

    p = J.shape[1]
    if draws <= 1 or not any(td.stroke_noise > 0 for td in problem.tests):
        return np.zeros((p, p)), [0.0] * len(problem.tests)
    theta = problem.theta(xi)
    gaps = problem.gap_values(xi)
    f0s = problem.initial_force_values(xi)
    base = [problem.sim.force(theta, td.drive, float(f0), float(g))
            for td, f0, g in zip(problem.tests, f0s, gaps, strict=True)]
    if resid_var is not None and 1 < pilot < draws:
        meat, var = _propagate(problem, J, theta, gaps, f0s, base, pilot, seed)
        if all(v < 0.01 * rv for v, rv in zip(var, resid_var, strict=True)):
            return meat, var
    return _propagate(problem, J, theta, gaps, f0s, base, draws, seed)


def _propagate(problem: JointProblem, J, theta, gaps, f0s, base, draws: int, seed: int):
    """Monte Carlo core of :func:`input_noise_meat`."""
    from scipy.signal import savgol_filter

    p = J.shape[1]
    rng = np.random.default_rng(seed)
    scores = np.zeros((draws, p))
    var = np.zeros(len(problem.tests))
    start = 0
    for i, (td, m) in enumerate(zip(problem.tests, problem.masks, strict=True)):
        nrow = int(m.sum())
        Ji = J[start:start + nrow]
        start += nrow
        if td.stroke_noise <= 0:
            continue
        d = td.drive
        f = base[i]
        win, stride = td.smooth_window, td.stride
        n_full = (d.n - 1) * stride + 1
        pad = max(win, 1)
        dr = np.empty((draws, nrow))
        for j in range(draws):
            e = rng.normal(0.0, td.stroke_noise, n_full + 2 * pad)
            ex = savgol_filter(e, win, 3) if win else e
            dx = ex[pad:pad + n_full:stride][: d.n]
            if td.velocity_noise is None:
                ev = (savgol_filter(e, win, 3, deriv=1, delta=td.dt_original) if win
                      else np.gradient(e, td.dt_original))
                dv = ev[pad:pad + n_full:stride][: d.n]
            else:
                dv = rng.normal(0.0, td.velocity_noise, d.n)
            pert = replace(d, displacement=d.displacement + dx, velocity=d.velocity + dv)
            fp = problem.sim.force(theta, pert, float(f0s[i]), float(gaps[i]))
            dr[j] = td.weight * (fp - f)[m]
        # centred: the mean shift is a bias of the input noise, not a spread
        dr -= dr.mean(axis=0)
        var[i] = float(np.mean(dr**2)) * draws / (draws - 1)
        scores += dr @ Ji
    meat = scores.T @ scores / (draws - 1)
    return 0.5 * (meat + meat.T), var.tolist()


def uncertainty(problem: JointProblem, xi: np.ndarray, lo, hi, draws: int = 0, seed: int = 0):
    """Sandwich covariance of the free parameters [SI], and flags."""
    r, J = problem.residual_and_jacobian(xi)
    segs = [int(m.sum()) for m in problem.masks]
    dof = max(r.size - J.shape[1], 1)
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    tol = s[0] * 1e-10 if s.size else 0.0
    inv_s = np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0), 0.0)
    bread = (Vt.T * inv_s**2) @ Vt  # (J^T J)^+
    dts = [float(np.median(np.diff(td.drive.time))) for td in problem.tests]
    # the noise model describes the sensor noise itself: add back the part the
    # fitted load-cell offsets absorbed (the mean of the drift in each test), or
    # its low-frequency power, and with it the intervals, would be underestimated;
    # the offset columns of J account for what the offsets do absorb
    noise = r.copy()
    start = 0
    for td, n, o in zip(problem.tests, segs, problem.offset_values(xi), strict=True):
        noise[start:start + n] -= td.weight * o
        start += n
    resid_var = [float(np.mean(noise[a:a + n] ** 2))
                 for a, n in zip(np.cumsum([0] + segs[:-1]), segs, strict=True)]
    meat_in, input_var = input_noise_meat(problem, xi, J, draws, seed, resid_var)
    meat, lags = correlated_meat(noise, J, segs, dts, input_var=input_var)
    meat = meat + meat_in
    cov_xi = bread @ meat @ bread * (r.size / dof)
    D = np.diag(np.concatenate([problem.scale, problem.nuisance_scale()]))
    cov = D @ cov_xi @ D
    names = problem.free + problem.nuisance_names()
    null = [names[j] for j in range(J.shape[1])
            if np.any(np.abs(Vt[s <= tol][:, j]) > 0.3)] if np.any(s <= tol) else []
    return cov, null, lags


__all__ = ["correlated_meat", "input_noise_meat", "uncertainty"]
