"""Parametric bootstrap intervals for a joint fit.

The sandwich covariance of :func:`mfdopt.identification.joint.fit` is a
linearisation: its intervals are as good as the model is linear in its
parameters over their spread and as the noise model behind its middle term.
The bootstrap here keeps the noise model and drops the linearisation
[OURS, after Efron & Tibshirani 1993, ch. 6 and 13]:

1. **Replica data.** Each test is re-simulated with the fitted parameters
   along its own smoothed stroke (the model's input in the fit), starting
   from the fitted initial gap and held force, and shifted by the fitted
   load-cell offset. The sensor model of the covariance is then drawn on
   it: white force noise and a first-order (AR(1)) drift at the variances
   the fit estimated for that test (``FitResult.extra["residual_noise"]``,
   the correlation time pooled over the tests), and white noise on the
   recorded stroke at the level the fit's preparation estimated from it
   (:func:`mfdopt.identification.prepare.prepare_tests`), added to the
   recorded stroke: the refit smooths it into the fit's input plus the
   smoothed fresh noise, as the fit smoothed the true stroke plus the
   sensor's noise (the recorded realisation is common to all replicas and
   adds no spread). A fit whose covariance treats the stroke as exact
   (``input_noise_draws=0``) gets replicas with the recorded stroke as it
   is. The model is the
   simulator's own (:class:`mfdopt.simulate.sensitivity.SensitivitySimulator`);
   nothing of it is re-derived here.
2. **Refits.** Every replica is fitted by the ordinary
   :func:`~mfdopt.identification.joint.fit`, warm-started at the fitted
   parameters with one start and a small iteration limit, without the Monte
   Carlo term of its own covariance (not used). Replica ``k`` draws its
   noise from ``default_rng([seed, k])``, so the result does not depend on
   how many worker processes share the replicas.
3. **Intervals** per parameter from the replica estimates ``theta*``:

   * ``"normal"`` (default): ``theta_hat - bias +/- 1.96 std(theta*)``;
   * ``"basic"``: ``[2 theta_hat - q97.5, 2 theta_hat - q2.5]``. The
     replicas are drawn around ``theta_hat``, so a bias of the estimator
     (the stroke noise biases the friction levels through the nonlinear
     model) shows up as ``mean(theta*) - theta_hat``; the basic interval
     subtracts it, the percentile interval adds it a second time;
   * ``"percentile"``: ``[q2.5, q97.5]`` of ``theta*``.

   The default is decided by the calibration
   (``identification/calibrate_intervals.py --coverage``, all three from the
   same replicas; 20 seeds of the synthetic campaign, 20 replicas each):
   pooled coverage 92.1% for ``normal``, 86.1% for ``basic`` and 81.1% for
   ``percentile`` (the sandwich: 95.7%). Sample quantiles of 20 draws at 2.5%
   and 97.5% tend to fall inside the distribution's own, which shortens the
   quantile intervals; a standard deviation from 20 draws is steadier.

A replica whose refit fails (an exception, non-finite estimates, a solver
failure) is counted in ``failures`` with its message and left out of the
quantiles; ``success`` is False when more than ``max_failure_fraction`` of
the replicas failed. A refit stopped at its iteration limit is kept and
counted in ``not_converged`` (see ``BootstrapOptions.keep_iteration_limit``).
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.signal import lfilter

from mfdopt.errors import InputError, SolverError
from mfdopt.identification.joint import FitOptions, FitResult, fit
from mfdopt.identification.labdata import LabTest
from mfdopt.identification.prepare import prepare_tests
from mfdopt.identification.signals import drive_from_samples
from mfdopt.models.friction import DeviceModel
from mfdopt.simulate.sensitivity import SensitivitySimulator

METHODS = ("basic", "percentile", "normal")


@dataclass(frozen=True)
class BootstrapOptions:
    """Options of :func:`bootstrap_intervals`.

    Attributes
    ----------
    replicas : int
        Number of synthetic data sets ``B``.
    workers : int
        Worker processes (1: in this process). Results do not depend on it.
    seed : int
        Seed of the replica noise (replica ``k`` uses ``default_rng([seed, k])``).
    method : {"basic", "percentile", "normal"}
        Interval construction (module docstring).
    max_iter : int
        Evaluation limit of each warm-started refit. A converged refit stops
        earlier; a limit that cuts refits short may narrow the intervals
        (the synthetic calibration, run at 10 for its CPU budget, shows how
        much).
    level : float
        Coverage of the intervals (0.95).
    max_failure_fraction : float
        Largest share of failed replicas for ``success``.
    fix_unidentifiable : bool
        Hold the parameters the fit flagged as not identifiable at their
        fitted values in the refits: a flat direction makes a warm-started
        refit crawl to its iteration limit, and such parameters get no
        bootstrap interval anyway (their coupling to the others is then left
        out; the calibration shows what that costs).
    keep_iteration_limit : bool
        Keep a refit that stopped at its iteration limit (counted in
        ``not_converged``, not in ``failures``). Warm-started refits reach the
        cost of their minimum within a few evaluations and may then crawl along
        a valley with relative decreases of 1e-8 per step, which the solver's
        stopping test does not accept as convergence; dropping them would
        drop the replicas with the flattest cost, and bias the intervals
        narrow. With False they are failures.
    """

    replicas: int = 50
    workers: int = 1
    seed: int = 0
    method: str = "normal"
    max_iter: int = 100
    level: float = 0.95
    max_failure_fraction: float = 0.1
    fix_unidentifiable: bool = True
    keep_iteration_limit: bool = True


@dataclass
class BootstrapResult:
    """Bootstrap intervals of the free parameters of a fit.

    Attributes
    ----------
    success : bool
    status : str
        ``"ok"``, ``"too many failures"`` or ``"failed"``.
    message : str
    method : str
    level : float
    intervals : dict of str to (float, float) [SI]
        Interval of each free parameter by ``method``.
    all_intervals : dict of str to dict
        ``{method: {name: (lo, hi)}}`` for every method, from the same replicas.
    estimates : dict of str to array [SI]
        Replica estimates of each free parameter (successful replicas, in order).
    value : dict of str to float [SI]
        The fitted values the replicas were drawn around.
    std : dict of str to float [SI]
        Standard deviation of the replica estimates.
    bias : dict of str to float [SI]
        ``mean(theta*) - theta_hat``.
    replicas : int
        Replicas attempted.
    failures : int
        Replicas whose refit failed (left out of the intervals).
    failure_messages : list of str
    not_converged : int
        Replicas kept although their refit stopped at the iteration limit.
    not_converged_messages : list of str
    wall_s : float [s]
    """

    success: bool
    status: str
    message: str
    method: str
    level: float
    intervals: dict[str, tuple[float, float]]
    all_intervals: dict[str, dict[str, tuple[float, float]]]
    estimates: dict[str, np.ndarray]
    value: dict[str, float]
    std: dict[str, float]
    bias: dict[str, float]
    replicas: int
    failures: int
    failure_messages: list[str] = field(default_factory=list)
    not_converged: int = 0
    not_converged_messages: list[str] = field(default_factory=list)
    wall_s: float = 0.0


@dataclass(frozen=True)
class _TestNoise:
    """Sensor model of one test in physical units."""

    white_var: float  # [N^2]
    ar1_var: float  # [N^2]
    ar1_rho: float  # per original sample
    stroke_rms: float  # [m]
    velocity_rms: float | None  # [m/s]


def _noise_in_newton(entry: dict, c0_newton: float) -> tuple[float, float]:
    """White and AR(1) variances [N^2] from the fit's weighted noise model.

    The fit reports the variances of its weighted residuals; their sum is the
    weighted mean square ``c0`` (the white part is floored at 10% of
    ``c0 - ar1`` when the stroke noise explains the rest). The ratio of ``c0``
    to the same mean square in newtons gives the weight back.
    """
    w, d, vin = entry["white_var"], entry["ar1_var"], entry.get("input_var", 0.0)
    c0_w = 10.0 * w + d if vin > 9.0 * w else w + d + vin
    if c0_w <= 0:
        return 0.0, 0.0
    s = c0_newton / c0_w
    return w * s, d * s


class _Replicator:
    """Clean replica tests and the sensor model, shared by the workers."""

    def __init__(self, fit_result: FitResult, tests: list[LabTest], fit_options: FitOptions):
        names = [t.path or f"test{i}" for i, t in enumerate(tests)]
        actuations = [np.asarray(t.actuation, float) if t.actuation is not None
                      else np.zeros(t.n) for t in tests]
        data = prepare_tests(tests, actuations, max_step_travel=fit_options.max_step_travel,
                             min_rate_hz=fit_options.min_rate_hz)
        noise = fit_result.extra.get("residual_noise")
        if not noise or len(noise) != len(tests):
            raise InputError(
                "bootstrap: the fit result carries no noise model for these tests "
                f"({0 if not noise else len(noise)} entries for {len(tests)} tests); "
                "pass the tests the fit was made from"
            )
        theta = np.asarray(fit_result.parameters.vector(), float)
        sim = SensitivitySimulator(DeviceModel(fit_result.model), jit=fit_options.jit)
        gaps = fit_result.extra.get("initial_gap_fraction", {})
        f0s = fit_result.extra.get("initial_force_N", {})
        offs = fit_result.extra.get("offsets_N", {})
        self.clean: list[LabTest] = []
        self.noise: list[_TestNoise] = []
        for t, td, u, ent, nm in zip(tests, data, actuations, noise, names, strict=True):
            full = drive_from_samples(t.time, t.displacement, t.velocity, u)
            gap = float(gaps.get(td.name, 0.5))
            f0 = float(f0s.get(td.name, t.force[0]))
            off = float(offs.get(td.name, {}).get("value", 0.0))
            f = np.concatenate([[f0], sim.force(theta, full, f0, gap)])
            if f.size != t.n or not np.all(np.isfinite(f)):
                raise SolverError(f"bootstrap: simulating {nm} with the fitted parameters failed")
            # the fit's residual is model + offset - measured
            meas = f + off
            c0 = float(np.mean((f[1:] - np.asarray(t.force)[1:]) ** 2))
            wv, dv = _noise_in_newton(ent, c0)
            tau = float(ent.get("tau_s", 0.0))
            dt = float(np.median(np.diff(t.time)))
            rho = float(np.exp(-dt / tau)) if tau > 0 and dv > 0 else 0.0
            # the replica's stroke is the recorded one (plus fresh noise in draw):
            # the refit smooths it into exactly the drive the fit saw; a stroke
            # smoothed here would be smoothed twice, and the loss of amplitude of
            # the second pass biased the replicas (0.8 standard errors of a
            # friction level in tests/test_bootstrap.py)
            self.clean.append(replace(t, force=meas))
            # a fit that treats the stroke as exact in its covariance gets replicas
            # with an exact stroke: the same sensor model on both sides
            exact = fit_options.input_noise_draws <= 1
            self.noise.append(_TestNoise(wv, dv if rho > 0 else 0.0, rho,
                                         0.0 if exact else td.stroke_noise,
                                         None if exact else td.velocity_noise))

    def draw(self, rng: np.random.Generator) -> list[LabTest]:
        """One replica of the tests with the sensor model drawn on them."""
        out = []
        for t, nz in zip(self.clean, self.noise, strict=True):
            n = t.n
            f = np.array(t.force) + rng.normal(0.0, np.sqrt(nz.white_var), n)
            if nz.ar1_var > 0:
                e = rng.normal(0.0, np.sqrt(nz.ar1_var * (1 - nz.ar1_rho**2)), n)
                # stationary start: the drift is already running when the test starts
                zi = [nz.ar1_rho * rng.normal(0.0, np.sqrt(nz.ar1_var))]
                f += lfilter([1.0], [1.0, -nz.ar1_rho], e, zi=zi)[0]
            x = np.array(t.displacement) + rng.normal(0.0, nz.stroke_rms, n)
            v = None
            if t.velocity is not None:
                v = np.array(t.velocity) + rng.normal(0.0, nz.velocity_rms or 0.0, n)
            out.append(replace(t, displacement=x, force=f, velocity=v))
        return out


# state of a worker process (set once by the initializer, not per task)
_STATE: dict = {}


def _init_worker(replicator, fit_result, fit_options, fixed, opts) -> None:
    _STATE.update(rep=replicator, fit=fit_result, fopt=fit_options, fixed=fixed, opts=opts)


def _one_replica(k: int) -> tuple[int, dict | None, str]:
    """Refit replica ``k``: its free-parameter estimates (None if failed) and a note.

    The note is empty for a converged refit, else it says why it is not.
    """
    rep, res, fopt, fixed, opts = (_STATE[n] for n in ("rep", "fit", "fopt", "fixed", "opts"))
    rng = np.random.default_rng([opts.seed, k])
    tests = rep.draw(rng)
    # max_iter of the bootstrap bounds the residual evaluations of each refit
    ropt = replace(fopt, n_starts=1, max_evaluations=opts.max_iter, input_noise_draws=0)
    try:
        r = fit(tests, res.model, init=res.parameters, fixed=fixed, options=ropt)
    except (InputError, SolverError, np.linalg.LinAlgError) as exc:
        return k, None, f"replica {k}: {type(exc).__name__}: {exc}"
    vals = {n: r.estimates[n].value for n in res.free_names}
    if not all(np.isfinite(v) for v in vals.values()):
        return k, None, f"replica {k}: non-finite estimates"
    if not r.success:
        limit = r.status in ("max_iterations", "max_evaluations")
        note = f"replica {k}: {r.status}: {r.message}"
        return k, (vals if (limit and opts.keep_iteration_limit) else None), note
    return k, vals, ""


def _intervals(value: float, draws: np.ndarray, level: float) -> dict[str, tuple[float, float]]:
    from scipy.stats import norm

    a = 0.5 * (1 - level)
    lo, hi = np.quantile(draws, [a, 1 - a])
    bias = float(np.mean(draws)) - value
    half = float(norm.ppf(1 - a)) * float(np.std(draws, ddof=1))
    return {"basic": (2 * value - hi, 2 * value - lo), "percentile": (lo, hi),
            "normal": (value - bias - half, value - bias + half)}


def bootstrap_intervals(
    fit_result: FitResult,
    tests: list[LabTest],
    options: BootstrapOptions | None = None,
    *,
    fit_options: FitOptions | None = None,
    fixed: dict[str, float] | None = None,
) -> BootstrapResult:
    """Parametric bootstrap intervals of the free parameters of ``fit_result``.

    Parameters
    ----------
    fit_result : FitResult
        A joint fit of ``tests``.
    tests : list of LabTest
        The tests it was fitted to, in the same order.
    options : BootstrapOptions, optional
    fit_options : FitOptions, optional
        Options the fit was made with (resampling, offsets, nuisances); the
        replica refits use them with one start and ``options.max_iter``.
    fixed : dict, optional
        Parameters held fixed in the fit [SI]; by default every parameter the
        fit did not free is held at its value.

    Returns
    -------
    BootstrapResult
    """
    opts = options or BootstrapOptions()
    if opts.method not in METHODS:
        raise InputError(f"bootstrap method {opts.method!r}: use one of {', '.join(METHODS)}")
    if opts.replicas < 2:
        raise InputError(f"bootstrap replicas = {opts.replicas}: use at least 2 (50 or more)")
    if opts.workers < 1:
        raise InputError(f"bootstrap workers = {opts.workers}: use 1 or more")
    if not 0 < opts.level < 1:
        raise InputError(f"bootstrap level = {opts.level}: use a coverage in (0, 1), e.g. 0.95")
    t0 = time.perf_counter()
    fopt = fit_options or FitOptions()
    if fixed is None:
        fixed = {n: e.value for n, e in fit_result.estimates.items() if not e.free}
    if opts.fix_unidentifiable:
        fixed = {**fixed, **{n: e.value for n, e in fit_result.estimates.items()
                             if e.free and not e.identifiable}}
    replicator = _Replicator(fit_result, tests, fopt)
    args = (replicator, fit_result, fopt, fixed, opts)
    ks = list(range(opts.replicas))
    if opts.workers == 1:
        _init_worker(*args)
        outs = [_one_replica(k) for k in ks]
    else:
        with ProcessPoolExecutor(max_workers=opts.workers, initializer=_init_worker,
                                 initargs=args) as pool:
            outs = list(pool.map(_one_replica, ks))
    outs.sort(key=lambda o: o[0])
    good = [o[1] for o in outs if o[1] is not None]
    fails = [o[2] for o in outs if o[1] is None]
    unconv = [o[2] for o in outs if o[1] is not None and o[2]]
    names = [n for n in fit_result.free_names if n not in fixed]
    value = {n: fit_result.estimates[n].value for n in names}
    est = {n: np.array([g[n] for g in good]) for n in names}
    all_iv: dict[str, dict[str, tuple[float, float]]] = {m: {} for m in METHODS}
    std, bias = {}, {}
    if len(good) >= 2:
        for n in names:
            iv = _intervals(value[n], est[n], opts.level)
            for m in METHODS:
                all_iv[m][n] = tuple(float(v) for v in iv[m])
            std[n] = float(np.std(est[n], ddof=1))
            bias[n] = float(np.mean(est[n]) - value[n])
    n_fail = len(fails)
    if len(good) < 2:
        status, ok = "failed", False
        msg = f"only {len(good)} of {opts.replicas} replicas refitted; no intervals"
    elif n_fail > opts.max_failure_fraction * opts.replicas:
        status, ok = "too many failures", False
        msg = (f"{n_fail} of {opts.replicas} replica refits failed (more than "
               f"{100 * opts.max_failure_fraction:.0f}%): the intervals may be too narrow")
    else:
        status, ok = "ok", True
        msg = f"{len(good)} of {opts.replicas} replicas refitted ({n_fail} failed)"
    if unconv:
        msg += f"; {len(unconv)} kept at their iteration limit"
    return BootstrapResult(
        success=ok, status=status, message=msg, method=opts.method, level=opts.level,
        intervals=dict(all_iv[opts.method]), all_intervals=all_iv, estimates=est, value=value,
        std=std, bias=bias, replicas=opts.replicas, failures=n_fail, failure_messages=fails,
        not_converged=len(unconv), not_converged_messages=unconv,
        wall_s=time.perf_counter() - t0,
    )


__all__ = ["METHODS", "BootstrapOptions", "BootstrapResult", "bootstrap_intervals"]
