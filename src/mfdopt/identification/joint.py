"""Joint, gradient-based identification of a device model from many lab tests.

Formulation [OURS; see the identification study for the comparison]:

* **Single shooting.** Every test is simulated from its first sample with the
  fixed-step device integrator; the unknowns are the parameters only. The
  device dynamics are contractive (the bristle state forgets its past within a
  few millimetres of travel, the latched reversal values are reset at every
  turning point), so the sensitivities stay bounded over long tests and
  shooting needs no intermediate states. Multiple shooting would add five
  states per sample (hundreds of thousands of unknowns) for no gain in
  robustness here.
* **Reversals from the data.** Turning points come from the measured
  displacement (:mod:`mfdopt.simulate.device`), so the latch pattern does not
  depend on the parameters and the residual is smooth in them.
* **Exact Jacobians** by forward sensitivities of each step
  (:mod:`mfdopt.simulate.sensitivity`), JIT-compiled.
* **Solver**: bounded Levenberg-Marquardt (Gauss-Newton steps with adaptive
  damping, :mod:`mfdopt.identification.lm`) on scaled variables
  ``xi = theta / scale``. Alternatives on the same exact Jacobians:
  scipy's trust-region reflective ``least_squares`` (``method="trf"``, which
  spends most of its time in an SVD of the full Jacobian) and IPOPT on the
  sum of squares (``method="ipopt"``).
* **Pressure laws inside the model**: one parameter vector for all tests; the
  actuation of each test enters the laws of thesis Table 2.2.
* **Weights**: each test's residual is divided by its noise level
  (:mod:`mfdopt.identification.prepare`); the cost is ``0.5 sum r^2``. With
  ``reweight`` the best start is refined once with each test weighted by its
  own residual level instead (feasible weighted least squares), which matters
  for real data where model error dominates sensor noise.
* **Initial state**: where the shoes sit in the gap at the start of a test is
  unknown; it is estimated per test (a nuisance in [0, 1] of ``d2``). With
  ``initial_gap="centre"`` it is assumed centred instead and the samples
  before the first reversal are left out of the cost (wash-out). The force
  held at the start is estimated per test too (``initial_force="fit"``):
  the first measured sample carries the sensor noise, and the slow start of a
  test is where the low-velocity friction shows, so one noisy sample taken as
  the initial state moved the Stribeck parameters by standard errors.
* **Uncertainty**: Gauss-Newton sandwich covariance ``B M B`` with
  ``B = (J^T J)^+``; the middle term ``M`` holds white force noise and an AR(1)
  drift per test (correlation time pooled over the tests), plus the noise of
  the recorded stroke propagated through the fitted model by Monte Carlo
  (:func:`_input_noise_meat`), since the measured stroke is the model's input.
* **Multi-start**: the data-driven guess plus ``n_starts - 1`` log-normal
  perturbations of it (fixed seed). Each start is screened for a few
  iterations; the best one is continued to convergence.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from datetime import date

import numpy as np
from scipy.optimize import least_squares

from mfdopt.errors import InputError, SolverError
from mfdopt.identification.initial import initial_guess
from mfdopt.identification.labdata import LabTest
from mfdopt.identification.lm import gauss_newton_decrement, levenberg_marquardt
from mfdopt.identification.metrics import fit_metrics
from mfdopt.identification.prepare import TestData, prepare_tests
from mfdopt.models.friction import DeviceModel
from mfdopt.models.parameters import (
    MODEL_PARAMS,
    SPECS,
    ParameterSet,
    Provenance,
)
from mfdopt.simulate.sensitivity import SensitivitySimulator

#: parameters fixed by the thesis's laws unless the user frees them
_ZERO_INTERCEPTS = ("Fc0_fwd", "Fc0_bwd", "Fs0_fwd", "Fs0_bwd")
_GAINS = ("Cc_fwd", "Cc_bwd", "Cs_fwd", "Cs_bwd", "alpha_sigma0")

#: bounds used by the fit where the parameter set gives none, relative to the guess
_FIT_SPAN = 1e3


@dataclass(frozen=True)
class FitOptions:
    """Options of a joint fit (all explicit; nothing is read from globals).

    Attributes
    ----------
    method : {"gauss-newton", "trf", "ipopt"}
        Bounded Levenberg-Marquardt on exact Jacobians (:mod:`.lm`), scipy's
        trust-region reflective least squares on the same Jacobians, or IPOPT.
    n_starts : int
        Number of starts (the data-driven guess counts as one).
    seed : int
        Seed of the start perturbations.
    start_spread : float
        Standard deviation of the log-normal start perturbations.
    max_iter : int
        Iteration limit per start.
    ftol, xtol, gtol : float
        Convergence tolerances. ``ftol`` (relative cost decrease of an accepted
        step) is 1e-6: the cost itself is uncertain by about ``sqrt(2/N)``
        (0.6% for 55,000 residuals), so smaller decreases change nothing a
        user can see, while a flat valley would keep the solver crawling.
    jit : bool
        Compile the simulation steps to native code (cached on disk).
    max_step_travel : float [m]
        Resampling: largest stroke increment per step.
    min_rate_hz : float [Hz]
        Resampling: lowest rate.
    screen_iter : int
        Multi-start screening: every start runs this many evaluations, then only
        the best one goes on to convergence (0: run every start to the end).
    reweight : bool
        After the multi-start, weight each test by the RMS of its own residual
        (where that exceeds its sensor noise) and solve once more from the best
        point: with real data the model error, not the sensor noise, sets how
        well a test can be fitted, and noise weights would let the cleanest
        test dominate.
    initial_gap : {"fit", "centre"}
        mfd3 only: estimate where the shoes sit in the gap at the start of each
        test (a nuisance per test, in [0, 1] of ``d2``), or assume them centred.
        The first excursion of a test crosses an unknown part of the gap.
    initial_force : {"fit", "measured"}
        Estimate the force each test holds at its start (a nuisance per test,
        for models whose state depends on it), or take the first measured
        sample as it is. Fitting it keeps the noise of one sample out of the
        initial state; with the sample as it is, 17.5% of the z-scores of the
        synthetic calibration (white noise) fell beyond 1.96 instead of 4.4%.
    input_noise_draws : int
        Monte Carlo replicas of the stroke noise propagated through the fitted
        model for the covariance (0: treat the stroke as exact). Seeded by
        ``seed``.
    offsets : {"auto", "on", "off"}
        One force offset (load-cell zero) per test as extra unknowns. "auto"
        turns them on when the tests carry an actuation: the proportional laws
        then separate an offset from the friction levels. With one constant
        actuation an offset is confounded with the direction asymmetry, so
        "auto" leaves them off.
    """

    method: str = "gauss-newton"
    n_starts: int = 4
    seed: int = 0
    start_spread: float = 0.4
    max_iter: int = 200
    ftol: float = 1e-6
    xtol: float = 1e-8
    gtol: float = 1e-8
    jit: bool = True
    max_step_travel: float = 5e-4
    min_rate_hz: float = 50.0
    offsets: str = "auto"
    reweight: bool = True
    initial_gap: str = "fit"
    initial_force: str = "fit"
    input_noise_draws: int = 64
    screen_iter: int = 15


@dataclass
class ParameterEstimate:
    """One parameter after a fit.

    Attributes
    ----------
    name, unit : str
    value : float [SI]
    free : bool
        Fitted (True) or held fixed.
    stderr : float [SI]
        Standard error from the Gauss-Newton covariance (nan when fixed).
    ci95 : (float, float) [SI]
        95% interval ``value +/- 1.96 stderr``.
    at_bound : bool
    identifiable : bool
    """

    name: str
    unit: str
    value: float
    free: bool
    stderr: float = float("nan")
    ci95: tuple[float, float] = (float("nan"), float("nan"))
    at_bound: bool = False
    identifiable: bool = True


@dataclass
class FitResult:
    """Outcome of a joint fit.

    ``success`` is True only when the solver reported convergence; a fit that
    stopped at its iteration limit or failed is returned with ``success=False``
    and the reason in ``message``.
    """

    success: bool
    status: str
    message: str
    model: str
    parameters: ParameterSet
    cost: float
    estimates: dict[str, ParameterEstimate]
    free_names: list[str]
    correlation: np.ndarray
    tests: list[dict]
    diagnostics: list[dict]
    warnings: list[str]
    starts: list[dict]
    wall_s: float
    n_residuals: int
    extra: dict = field(default_factory=dict)

    def tests_json(self) -> list[dict]:
        """Per-test block in the shape printed by ``--json``."""
        keys = ("file", "rmse_N", "nrmse", "mae_N", "trac")
        return [{k: t[k] for k in keys} for t in self.tests]


class JointProblem:
    """The joint least-squares problem over a set of prepared tests.

    Built once: the sensitivity simulator (compiled) and the per-test inputs.
    Call :meth:`residual` and :meth:`jacobian` many times.

    Parameters
    ----------
    model : str
    tests : list of TestData
    values0 : dict
        Full parameter vector used for the fixed entries.
    free : list of str
        Names of the fitted parameters.
    scale : array
        Scale of each free parameter (``theta = scale * xi``).
    jit : bool
    offsets : bool
        Add one force offset per test (load-cell zero) as extra unknowns,
        after the model parameters in ``xi`` (scaled by each test's noise).
    gaps : bool
        Add the initial position of the shoes in the gap of each test (as a
        fraction of ``d2``, in [0, 1]) as extra unknowns, after the offsets.
    initial_forces : bool
        Add the force the device holds at the start of each test as extra
        unknowns, after the gaps (scaled by each test's noise, relative to the
        first measured sample). Taking the first sample as it is puts its noise
        into the initial state, and the start of a test (slow first motion) is
        where the low-velocity friction is seen: one noisy sample then moves the
        Stribeck parameters by standard errors.
    """

    def __init__(self, model: str, tests: list[TestData], values0: dict[str, float],
                 free: list[str], scale: np.ndarray, *, jit: bool = True,
                 simulator: SensitivitySimulator | None = None, offsets: bool = False,
                 gaps: bool = False, initial_forces: bool = False) -> None:
        self.model = model
        self.names = MODEL_PARAMS[model]
        self.tests = tests
        self.theta0 = np.array([values0[n] for n in self.names], float)
        self.free = list(free)
        self.idx = np.array([self.names.index(n) for n in self.free], int)
        self.scale = np.asarray(scale, float)
        self.sim = simulator or SensitivitySimulator(DeviceModel(model), jit=jit)
        # wash-out: without an estimated initial gap position, the part of a test
        # before its first reversal depends on an unknown state and is not fitted
        self.masks = []
        for td in tests:
            m = np.ones(td.drive.n - 1, bool)
            if not gaps and model == "mfd3":
                first = int(np.argmax(td.drive.flags)) if td.drive.flags.any() else 0
                m[: max(first - 1, 0)] = False
            self.masks.append(m)
        self.n_res = int(sum(m.sum() for m in self.masks))
        self.offsets = offsets
        self.offset_scale = np.array([td.noise for td in tests]) if offsets else np.zeros(0)
        self.n_gap = len(tests) if gaps else 0
        self.n_f0 = len(tests) if (initial_forces and self.sim.depends_on_f0) else 0
        k = self.idx.size
        n_off = self.offset_scale.size
        # layout of xi: model parameters, offsets, gap fractions, initial forces
        self.sl_off = slice(k, k + n_off)
        self.sl_gap = slice(k + n_off, k + n_off + self.n_gap)
        self.sl_f0 = slice(k + n_off + self.n_gap, k + n_off + self.n_gap + self.n_f0)
        self.f0_scale = np.array([td.noise for td in tests]) if self.n_f0 else np.zeros(0)
        self.n_free = k + n_off + self.n_gap + self.n_f0
        self._cache: tuple | None = None

    def nuisance_names(self) -> list[str]:
        """Names of the nuisance unknowns, in their order in ``xi``."""
        return ([f"offset[{td.name}]" for td in self.tests][: self.offset_scale.size]
                + [f"gap0[{td.name}]" for td in self.tests][: self.n_gap]
                + [f"f0[{td.name}]" for td in self.tests][: self.n_f0])

    def nuisance_scale(self) -> np.ndarray:
        """Physical size of one unit of each nuisance unknown ([N] or [1])."""
        return np.concatenate([self.offset_scale, np.ones(self.n_gap), self.f0_scale])

    def theta(self, xi: np.ndarray) -> np.ndarray:
        """Full parameter vector [SI] from scaled free variables."""
        th = self.theta0.copy()
        th[self.idx] = self.scale * np.asarray(xi, float)[: self.idx.size]
        return th

    def offset_values(self, xi: np.ndarray) -> np.ndarray:
        """Force offset of each test [N] (zeros without offsets)."""
        if not self.offsets:
            return np.zeros(len(self.tests))
        return self.offset_scale * np.asarray(xi, float)[self.sl_off]

    def gap_values(self, xi: np.ndarray) -> np.ndarray:
        """Initial gap fraction of each test (0.5, centred, when not estimated)."""
        if not self.n_gap:
            return np.full(len(self.tests), 0.5)
        return np.asarray(xi, float)[self.sl_gap]

    def initial_force_values(self, xi: np.ndarray) -> np.ndarray:
        """Force held at the start of each test [N] (the first sample when not estimated)."""
        first = np.array([float(td.measured[0]) for td in self.tests])
        if not self.n_f0:
            return first
        return first + self.f0_scale * np.asarray(xi, float)[self.sl_f0]

    def forces(self, theta: np.ndarray, gaps: np.ndarray | None = None,
               f0s: np.ndarray | None = None) -> list[np.ndarray]:
        """Model force [N] of each test at its resampled instants (first sample excluded)."""
        gaps = np.full(len(self.tests), 0.5) if gaps is None else gaps
        f0s = [float(td.measured[0]) for td in self.tests] if f0s is None else f0s
        return [self.sim.force(theta, td.drive, float(f0), float(g))
                for td, g, f0 in zip(self.tests, gaps, f0s, strict=True)]

    def forces_at(self, xi: np.ndarray) -> list[np.ndarray]:
        """Model force [N] of each test at the scaled point ``xi`` (nuisances included)."""
        return self.forces(self.theta(xi), self.gap_values(xi), self.initial_force_values(xi))

    def residual(self, xi: np.ndarray) -> np.ndarray:
        """Weighted residuals of all tests."""
        off = self.offset_values(xi)
        out = []
        forces = self.forces_at(xi)
        for td, m, f, o in zip(self.tests, self.masks, forces, off, strict=True):
            out.append(td.weight * (f - td.measured[1:] + o)[m])
        r = np.concatenate(out)
        if not np.all(np.isfinite(r)):
            return np.full(self.n_res, 1e10)
        return r

    def residual_and_jacobian(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted residuals and their exact Jacobian wrt the scaled free variables."""
        key = np.asarray(xi, float).tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1], self._cache[2]
        th = self.theta(xi)
        off = self.offset_values(xi)
        gaps = self.gap_values(xi)
        f0s = self.initial_force_values(xi)
        rs, js = [], []
        npar = len(self.names)
        for i, (td, m) in enumerate(zip(self.tests, self.masks, strict=True)):
            f, J = self.sim.force_and_jacobian(th, td.drive, float(f0s[i]), float(gaps[i]))
            rs.append(td.weight * (f - td.measured[1:] + off[i])[m])
            Ji = np.zeros((int(m.sum()), self.n_free))
            Ji[:, : self.idx.size] = td.weight * J[m][:, self.idx] * self.scale
            if self.offsets:
                Ji[:, self.sl_off.start + i] = td.weight * self.offset_scale[i]
            if self.n_gap:
                Ji[:, self.sl_gap.start + i] = td.weight * J[m][:, npar]
            if self.n_f0:
                Ji[:, self.sl_f0.start + i] = td.weight * J[m][:, npar + 1] * self.f0_scale[i]
            js.append(Ji)
        r, J = np.concatenate(rs), np.vstack(js)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J))):
            r = np.full(self.n_res, 1e10)
            J = np.zeros((self.n_res, self.n_free))
        self._cache = (key, r, J)
        return r, J

    def jacobian(self, xi: np.ndarray) -> np.ndarray:
        """Exact Jacobian of :meth:`residual`."""
        return self.residual_and_jacobian(xi)[1]

    def cost(self, xi: np.ndarray) -> float:
        """``0.5 sum r^2``."""
        r = self.residual(xi)
        return 0.5 * float(r @ r)


def default_free(model: str, with_actuation: bool) -> list[str]:
    """Parameters fitted by default: the thesis's laws with constants when no actuation."""
    names = list(MODEL_PARAMS[model])
    if with_actuation:
        return [n for n in names if n not in _ZERO_INTERCEPTS]
    return [n for n in names if n not in _GAINS]


def _bounds(names, values, base: ParameterSet | None):
    lo, hi = [], []
    for n in names:
        b = base.bound(n) if base is not None else (SPECS[n].lower, SPECS[n].upper)
        v = abs(values[n])
        ref = v if v > 0 else SPECS[n].scale
        lo.append(b[0])
        # an unbounded parameter gets a finite upper bound for scaling
        hi.append(_FIT_SPAN * ref if np.isinf(b[1]) else b[1])
    return np.array(lo), np.array(hi)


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


def _correlated_meat(r: np.ndarray, J: np.ndarray, segments: list[int], dts: list[float],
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
    the recorded stroke causes (see :func:`_input_noise_meat`, which accounts for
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


def _input_noise_meat(problem: JointProblem, xi: np.ndarray, J: np.ndarray, draws: int,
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
    """Monte Carlo core of :func:`_input_noise_meat`."""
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


def _uncertainty(problem: JointProblem, xi: np.ndarray, lo, hi, draws: int = 0, seed: int = 0):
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
    meat_in, input_var = _input_noise_meat(problem, xi, J, draws, seed, resid_var)
    meat, lags = _correlated_meat(noise, J, segs, dts, input_var=input_var)
    meat = meat + meat_in
    cov_xi = bread @ meat @ bread * (r.size / dof)
    D = np.diag(np.concatenate([problem.scale, problem.nuisance_scale()]))
    cov = D @ cov_xi @ D
    names = problem.free + problem.nuisance_names()
    null = [names[j] for j in range(J.shape[1])
            if np.any(np.abs(Vt[s <= tol][:, j]) > 0.3)] if np.any(s <= tol) else []
    return cov, null, lags


def _run_start(problem: JointProblem, xi0, lo, hi, opts: FitOptions,
               progress: Callable[[str], None] | None, label: str):
    t_last = [0.0]
    n_eval = [0]

    def fun(xi):
        n_eval[0] += 1
        r = problem.residual_and_jacobian(xi)[0]
        now = time.perf_counter()
        if progress and now - t_last[0] > 2.0:
            progress(f"  {label} evaluation {n_eval[0]}: cost {0.5 * float(r @ r):.6g}")
            t_last[0] = now
        return r

    if opts.method == "gauss-newton":
        def cb(nfev, cost):
            now = time.perf_counter()
            if progress and now - t_last[0] > 2.0:
                progress(f"  {label} evaluation {nfev}: cost {cost:.6g}")
                t_last[0] = now

        res = levenberg_marquardt(
            problem.residual_and_jacobian, xi0, lo, hi, fun=problem.residual,
            max_iter=opts.max_iter,
            ftol=opts.ftol, xtol=opts.xtol, gtol=opts.gtol, callback=cb,
        )
        return res.x, res.cost, res.success, res.message, res.nfev
    if opts.method == "trf":
        res = least_squares(
            fun, xi0, jac=problem.jacobian, bounds=(lo, hi), method="trf",
            x_scale="jac", ftol=opts.ftol, xtol=opts.xtol, gtol=opts.gtol,
            max_nfev=opts.max_iter,
        )
        out = (res.x, 0.5 * float(res.fun @ res.fun), res.status > 0, res.message,
               int(res.nfev))
    elif opts.method == "ipopt":
        out = _run_ipopt(problem, xi0, lo, hi, opts)
    else:
        raise InputError(f"unknown fit method {opts.method!r}; use gauss-newton, trf or ipopt")
    xs, cost, ok, msg, nfev = out
    if ok:
        # the same test of optimality for every solver: a claim of convergence
        # with much left to gain (IPOPT stopping on its scaled tolerances far
        # from the least-squares minimum) is not convergence
        r, J = problem.residual_and_jacobian(xs)
        dec = gauss_newton_decrement(r, J, xs, lo, hi)
        if dec > 10 * opts.ftol * max(cost, 1e-300):
            ok = False
            msg = (f"{msg}; but a Gauss-Newton step would still lower the cost by "
                   f"{100 * dec / cost:.3g}%: not at the least-squares minimum")
    return xs, cost, ok, msg, nfev


def _run_ipopt(problem: JointProblem, xi0, lo, hi, opts: FitOptions):
    """IPOPT on 0.5 |r|^2 with exact gradient J^T r and Gauss-Newton Hessian J^T J."""
    import casadi as ca

    n = xi0.size

    class _Cb(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.construct("gn_cost", {"enable_fd": False})

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(n, 1)

        def eval(self, arg):
            return [problem.cost(np.asarray(arg[0]).ravel())]

        def has_jacobian(self):
            return True

        def get_jacobian(self, name, inames, onames, opts_):
            outer = self

            class _Jac(ca.Callback):
                def __init__(self):
                    ca.Callback.__init__(self)
                    self.construct(name, {})

                def get_n_in(self):
                    return 2

                def get_n_out(self):
                    return 1

                def get_sparsity_in(self, i):
                    return ca.Sparsity.dense(n, 1) if i == 0 else ca.Sparsity.dense(1, 1)

                def get_sparsity_out(self, i):
                    return ca.Sparsity.dense(1, n)

                def eval(self, arg):
                    r, J = problem.residual_and_jacobian(np.asarray(arg[0]).ravel())
                    return [(J.T @ r).reshape(1, -1)]

            outer._jac = _Jac()
            return outer._jac

    cb = _Cb()
    x = ca.MX.sym("x", n)
    nlp = {"x": x, "f": cb(x)}
    solver = ca.nlpsol("fit", "ipopt", nlp, {
        "ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": opts.max_iter,
        "ipopt.hessian_approximation": "limited-memory", "ipopt.tol": 1e-8,
    })
    sol = solver(x0=xi0, lbx=lo, ubx=hi)
    st = solver.stats()
    xs = np.asarray(sol["x"]).ravel()
    return xs, problem.cost(xs), bool(st["success"]), st["return_status"], int(st["iter_count"])


def fit(
    tests: list[LabTest],
    model: str = "mfd3",
    *,
    init: ParameterSet | None = None,
    fixed: dict[str, float] | None = None,
    options: FitOptions | None = None,
    progress: Callable[[str], None] | None = None,
    name: str | None = None,
) -> FitResult:
    """Fit one device model jointly to several lab tests.

    Parameters
    ----------
    tests : list of LabTest
        Displacement-controlled tests (any rate, length and actuation).
    model : {"mfd3", "lugre", "coulomb"}
    init : ParameterSet, optional
        Initial guess (and bounds); by default read off the data.
    fixed : dict, optional
        Parameters held at given values [SI].
    options : FitOptions, optional
    progress : callable, optional
        Receives progress lines.
    name : str, optional
        Name of the resulting parameter set.

    Returns
    -------
    FitResult
    """
    if model not in MODEL_PARAMS:
        raise InputError(f"unknown model {model!r}; use one of {', '.join(MODEL_PARAMS)}")
    opts = options or FitOptions()
    fixed = dict(fixed or {})
    for k in fixed:
        if k not in MODEL_PARAMS[model]:
            raise InputError(
                f"--fix {k}: not a parameter of model {model}; "
                f"known: {', '.join(MODEL_PARAMS[model])}"
            )
    if init is not None and init.model != model:
        raise InputError(
            f"initial set {init.name!r} is for model {init.model}, not {model}; "
            "pass a set of the same model"
        )
    t_start = time.perf_counter()
    with_act = tests[0].actuation is not None if tests else False
    kinds = {t.actuation_kind for t in tests}
    act_kind = next(iter(kinds)) if len(kinds) == 1 else None
    actuations = [np.asarray(t.actuation, float) if t.actuation is not None
                  else np.zeros(t.n) for t in tests]
    if progress:
        progress(f"preparing {len(tests)} tests")
    data = prepare_tests(tests, actuations, max_step_travel=opts.max_step_travel,
                         min_rate_hz=opts.min_rate_hz)
    if progress:
        n = sum(td.drive.n for td in data)
        progress(f"  {n} samples after resampling; noise levels "
                 + ", ".join(f"{td.noise:.3g}" for td in data) + " N")
    values0 = initial_guess(data, model, with_act)
    if init is not None:
        values0.update(init.values)
    values0.update(fixed)
    free = [n for n in default_free(model, with_act) if n not in fixed]
    base = init
    lo_all, hi_all = _bounds(free, values0, base)
    for n, lo_, hi_ in zip(free, lo_all, hi_all, strict=True):
        if not (lo_ <= values0[n] <= hi_):
            raise InputError(
                f"initial value {n} = {values0[n]:g} {SPECS[n].unit} lies outside its bounds "
                f"[{lo_:g}, {hi_:g}]; change the initial guess or the bounds"
            )
    for k, v in fixed.items():
        b = base.bound(k) if base is not None else (SPECS[k].lower, SPECS[k].upper)
        if not (b[0] <= v <= b[1]):
            raise InputError(
                f"--fix {k}={v:g}: outside the bounds [{b[0]:g}, {b[1]:g}] {SPECS[k].unit}"
            )
    scale = np.array([abs(values0[n]) if values0[n] != 0 else SPECS[n].scale for n in free])
    if opts.offsets not in ("auto", "on", "off"):
        raise InputError(f"offsets={opts.offsets!r}: use auto, on or off")
    use_off = opts.offsets == "on" or (opts.offsets == "auto" and with_act)
    if opts.initial_gap not in ("fit", "centre"):
        raise InputError(f"initial_gap={opts.initial_gap!r}: use fit or centre")
    use_gap = model == "mfd3" and opts.initial_gap == "fit"
    if opts.initial_force not in ("fit", "measured"):
        raise InputError(f"initial_force={opts.initial_force!r}: use fit or measured")
    problem = JointProblem(model, data, values0, free, scale, jit=opts.jit, offsets=use_off,
                           gaps=use_gap, initial_forces=opts.initial_force == "fit")
    n_off = len(data) if use_off else 0
    n_gap = len(data) if use_gap else 0
    n_f0 = problem.n_f0
    # the held force at the start may lie anywhere within a few thousand noise levels
    # of the first sample (a load cell does not jump)
    lo = np.concatenate([lo_all / scale, np.full(n_off, -1e3), np.zeros(n_gap),
                         np.full(n_f0, -1e3)])
    hi = np.concatenate([hi_all / scale, np.full(n_off, 1e3), np.ones(n_gap),
                         np.full(n_f0, 1e3)])
    rng = np.random.default_rng(opts.seed)
    xi0 = np.concatenate([np.array([values0[n] for n in free]) / scale, np.zeros(n_off),
                          np.full(n_gap, 0.5), np.zeros(n_f0)])
    starts = [xi0]
    nf = len(free)
    for _ in range(opts.n_starts - 1):
        cand = xi0.copy()
        cand[:nf] = xi0[:nf] * np.exp(rng.normal(0.0, opts.start_spread, nf))
        starts.append(np.clip(cand, lo + 1e-9 * np.abs(lo), hi - 1e-9 * np.abs(hi)))
    runs = []
    best = None
    screen = opts.screen_iter if (opts.n_starts > 1 and opts.screen_iter > 0) else 0
    for k, x0 in enumerate(starts):
        label = f"start {k + 1}/{len(starts)}"
        if progress:
            progress(f"{label}: cost {problem.cost(x0):.6g}")
        run_opts = replace(opts, max_iter=screen) if screen else opts
        xs, c, ok, msg, nfev = _run_start(problem, x0, lo, hi, run_opts, progress, label)
        runs.append({"start": k + 1, "cost": c, "converged": bool(ok), "message": str(msg),
                     "evaluations": nfev, "screening": bool(screen)})
        if progress:
            state = "converged" if ok else ("screened" if screen else "NOT converged")
            progress(f"{label}: {state}, cost {c:.6g} ({nfev} evaluations)")
        if best is None or c < best[1]:
            best = (xs, c, ok, msg)

    def reweighted(problem, data, xs, tol):
        # feasible weighted least squares: each test by its own residual level
        # (never below its sensor noise); rebuilt only if a weight moves by > tol
        off = problem.offset_values(xs)
        fs = problem.forces_at(xs)
        rms = [float(np.sqrt(np.mean((f - td.measured[1:] + o)[m] ** 2)))
               for td, m, f, o in zip(data, problem.masks, fs, off, strict=True)]
        new_w = [1.0 / max(r_, td.noise) for r_, td in zip(rms, data, strict=True)]
        if max(abs(w / td.weight - 1.0) for w, td in zip(new_w, data, strict=True)) <= tol:
            return problem, data, False
        data = [replace(td, weight=w) for td, w in zip(data, new_w, strict=True)]
        problem = JointProblem(model, data, values0, free, scale, offsets=use_off,
                               gaps=use_gap, initial_forces=opts.initial_force == "fit",
                               simulator=problem.sim)
        if progress:
            progress("reweighting each test by its own residual level")
        return problem, data, True

    if screen and not best[2]:
        # continue the most promising start to convergence; with reweighting, in the
        # reweighted problem already: converging the noise-weighted cost first is
        # wasted when model error, not noise, sets the residual (real data)
        if opts.reweight:
            problem, data, _ = reweighted(problem, data, best[0], 0.5)
        if progress:
            progress("continuing the best start")
        xs, c, ok, msg, nfev = _run_start(problem, best[0], lo, hi, opts, progress, "best")
        runs.append({"start": "best", "cost": c, "converged": bool(ok), "message": str(msg),
                     "evaluations": nfev, "screening": False})
        best = (xs, c, ok, msg)
    xs, c, ok, msg = best
    if opts.reweight:
        problem, data, changed = reweighted(problem, data, xs, 0.2 if screen else 0.5)
        if changed:
            if progress:
                progress("refining with the new weights")
            xs, c, ok, msg, nfev = _run_start(problem, xs, lo, hi, opts, progress, "refine")
            runs.append({"start": "refine", "cost": c, "converged": bool(ok),
                         "message": str(msg), "evaluations": nfev})
    theta = problem.theta(xs)
    values = {n: float(v) for n, v in zip(problem.names, theta, strict=True)}
    # covariance, identifiability
    cov, null, lags = _uncertainty(problem, xs, lo, hi, opts.input_noise_draws, opts.seed)
    estimates, warn = {}, []
    se_all = np.sqrt(np.clip(np.diag(cov), 0, None))
    se = se_all[:nf]
    gaps = problem.gap_values(xs)
    corr = cov[:nf, :nf] / np.outer(np.where(se > 0, se, 1), np.where(se > 0, se, 1))
    offsets = problem.offset_values(xs)
    for n in problem.names:
        e = ParameterEstimate(n, SPECS[n].unit, values[n], n in free)
        if n in free:
            j = free.index(n)
            e.stderr = float(se[j])
            e.ci95 = (values[n] - 1.96 * e.stderr, values[n] + 1.96 * e.stderr)
            e.at_bound = bool(np.isclose(xs[j], lo[j], rtol=1e-6, atol=1e-12)
                              or np.isclose(xs[j], hi[j], rtol=1e-6, atol=1e-12))
            rel = e.stderr / abs(values[n]) if values[n] != 0 else np.inf
            if n in null or rel > 0.5 or not np.isfinite(rel):
                e.identifiable = False
                warn.append(
                    f"{n} is not identifiable from these data (relative standard error "
                    f"{100 * rel:.0f}%); fix it with --fix {n}=VALUE or add tests that excite it"
                )
            elif e.at_bound:
                warn.append(f"{n} ended at a bound ({values[n]:g} {SPECS[n].unit}); its interval "
                            "is not reliable, widen the bound or fix it")
        estimates[n] = e
    nominal = float(np.median([np.mean(a) for a in actuations])) if with_act else 0.0
    ps = ParameterSet(
        name=name or f"fit-{model}",
        model=model,
        values=values,
        actuation_kind=act_kind if (with_act and act_kind) else "none",
        actuation_max=float(max(np.max(a) for a in actuations)) if with_act else 0.0,
        actuation_nominal=nominal,
        provenance=Provenance(
            source=", ".join(td.name for td in data),
            method=(f"mfdopt joint fit ({opts.method}, single shooting, exact Jacobians, "
                    f"{opts.n_starts} starts, seed {opts.seed})"),
            date=date.today().isoformat(),
            representative=False,
            notes="" if with_act else
            "fitted at one constant actuation level: levels are constants (gains fixed at 0)",
        ),
        bounds={n: (float(lo_all[i]), float(hi_all[i])) for i, n in enumerate(free)},
        uncertainty={n: {"stderr": estimates[n].stderr, "ci95": list(estimates[n].ci95)}
                     for n in free},
    )
    f0s = problem.initial_force_values(xs)
    per_test, diags = evaluate_tests(problem, theta, values, offsets, gaps, f0s)
    if not ok:
        warn.insert(0, f"the fit did not converge: {msg}")
    return FitResult(
        success=bool(ok),
        status="converged" if ok else "not converged",
        message=str(msg),
        model=model,
        parameters=ps,
        cost=c,
        estimates=estimates,
        free_names=free,
        correlation=corr,
        tests=per_test,
        diagnostics=diags,
        warnings=warn,
        starts=runs,
        wall_s=time.perf_counter() - t_start,
        n_residuals=problem.n_res,
        extra={
            "residual_noise": lags,
            "offsets_N": {td.name: {"value": float(o), "stderr": float(e)}
                          for td, o, e in zip(data, offsets, se_all[nf:nf + n_off],
                                              strict=False)} if n_off else {},
            "initial_gap_fraction": {td.name: float(g) for td, g in zip(data, gaps,
                                                                        strict=True)},
            "initial_force_N": {td.name: float(f) for td, f in zip(data, f0s, strict=True)},
        },
    )


def reversal_zone_length(values: dict[str, float], model: str, level: float) -> float:
    """Travel after a reversal [m] over which the force is not yet sliding friction."""
    sigma0 = max(values.get("sigma0_0", 0.0), 1.0)
    if model == "mfd3":
        return level / sigma0 + values["d2"] + values["d3"] + 3.0 / values["gamma1"]
    return 2.0 * level / sigma0


def evaluate_tests(problem: JointProblem, theta: np.ndarray, values: dict[str, float],
                   offsets: np.ndarray | None = None, gaps: np.ndarray | None = None,
                   f0s: np.ndarray | None = None):
    """Per-test metrics at ``theta`` and where in the cycle the residual sits.

    Metrics compare the model with the measured force corrected by the fitted
    load-cell offset of each test (when offsets were fitted).
    """
    rows, diags = [], []
    offsets = np.zeros(len(problem.tests)) if offsets is None else offsets
    for td, f, o in zip(problem.tests, problem.forces(theta, gaps, f0s), offsets, strict=True):
        meas = td.measured[1:] - o
        m = fit_metrics(meas, f)
        rows.append({"file": td.name, **m.to_dict(), "samples": int(meas.size),
                     "stride": td.stride})
        d = td.drive
        # travel since the last reversal at each sample
        s = np.zeros(d.n)
        last = 0
        direction = d.initial_direction
        for k in range(d.n):
            if d.flags[k]:
                last, direction = k, d.directions[k]
            s[k] = direction * (d.displacement[k] - d.displacement[last])
        level = 0.5 * float(np.percentile(np.abs(meas), 90))
        zone = s[1:] < reversal_zone_length(values, problem.model, level)
        e = f - meas
        sse = float(e @ e)
        near = float(e[zone] @ e[zone])
        diags.append({
            "file": td.name,
            "rms_near_reversal_N": float(np.sqrt(np.mean(e[zone] ** 2))) if zone.any() else 0.0,
            "rms_sliding_N": float(np.sqrt(np.mean(e[~zone] ** 2))) if (~zone).any() else 0.0,
            "share_of_sse_near_reversal": near / sse if sse > 0 else 0.0,
            "share_of_samples_near_reversal": float(zone.mean()),
        })
    return rows, diags


__all__ = [
    "FitOptions",
    "FitResult",
    "JointProblem",
    "ParameterEstimate",
    "SolverError",
    "default_free",
    "fit",
]
