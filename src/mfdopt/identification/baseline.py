"""The thesis's identification method, as a baseline.

Cao (2016, section 2.5.1) fits each test separately by minimising
``J = ||F_model - F_measured||_2`` with Nelder-Mead (MATLAB ``fminsearch``)
from several initial guesses, then fits the pressure-dependent parameters
linearly over pressure. We reproduce that on the same model, the same
prepared data and the same compiled simulator as the joint fit:

1. per test, the actuation-dependent parameters are constants (levels
   ``Fc0_*``, ``Fs0_*``, ``sigma0_0``), the others free too; Nelder-Mead
   (scipy, bounded) on ``J^2`` from the data-driven guess plus ``n_starts - 1``
   perturbations, in variables scaled by the guess;
2. levels regressed through the origin on the actuation (``Fc = Cc p``),
   ``sigma0`` on ``alpha p + sigma0(0)``; the other parameters take the median
   over tests. Without actuation every parameter takes the median over tests.

The assembled set is then scored on the joint cost of
:mod:`mfdopt.identification.joint`, so both methods are compared on one
number.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from datetime import date

import numpy as np
from scipy.optimize import minimize

from mfdopt.identification.initial import initial_guess
from mfdopt.identification.joint import (
    FitOptions,
    FitResult,
    JointProblem,
    ParameterEstimate,
    default_free,
    evaluate_tests,
)
from mfdopt.identification.labdata import LabTest
from mfdopt.identification.prepare import prepare_tests
from mfdopt.models.friction import DeviceModel
from mfdopt.models.parameters import MODEL_PARAMS, SPECS, ParameterSet, Provenance
from mfdopt.simulate.sensitivity import SensitivitySimulator

_LEVELS = {"Fc0_fwd": "Cc_fwd", "Fc0_bwd": "Cc_bwd", "Fs0_fwd": "Cs_fwd", "Fs0_bwd": "Cs_bwd"}


def fit_nelder_mead_per_test(
    tests: list[LabTest],
    model: str = "mfd3",
    *,
    init: ParameterSet | None = None,
    fixed: dict[str, float] | None = None,
    n_starts: int = 3,
    seed: int = 0,
    max_fev: int = 3000,
    options: FitOptions | None = None,
    progress: Callable[[str], None] | None = None,
    name: str | None = None,
    simulator: SensitivitySimulator | None = None,
) -> FitResult:
    """Per-test Nelder-Mead fits, then a linear fit over actuation (see module docstring).

    Parameters
    ----------
    tests : list of LabTest
    model : str
    init : ParameterSet, optional
        Replaces the data-driven guess of each test.
    fixed : dict, optional
        Parameters held fixed [SI].
    n_starts : int
        Starts per test.
    seed : int
    max_fev : int
        Function evaluations per start.
    options : FitOptions, optional
        Data preparation options (shared with the joint fit).
    progress : callable, optional
    name : str, optional
    simulator : SensitivitySimulator, optional
        Reuse compiled Functions.
    """
    opts = options or FitOptions()
    fixed = dict(fixed or {})
    t0 = time.perf_counter()
    with_act = tests[0].actuation is not None
    acts = [np.asarray(t.actuation, float) if t.actuation is not None else np.zeros(t.n)
            for t in tests]
    data = prepare_tests(tests, acts, max_step_travel=opts.max_step_travel,
                         min_rate_hz=opts.min_rate_hz)
    sim = simulator or SensitivitySimulator(DeviceModel(model), jit=opts.jit)
    names = MODEL_PARAMS[model]
    rng = np.random.default_rng(seed)
    per_test, statuses = [], []
    for td in data:
        # per-test model: actuation-dependent parameters as constants, u = 0
        local = td.__class__(**{**td.__dict__, "drive": td.drive.__class__(
            **{**td.drive.__dict__, "actuation": np.zeros(td.drive.n)})})
        v0 = initial_guess([local], model, with_actuation=False)
        if init is not None:
            for n in names:
                if n in _LEVELS and with_act:
                    v0[n] = init.values[_LEVELS[n]] * float(np.mean(td.drive.actuation)) \
                        + init.values[n]
                elif n == "sigma0_0" and with_act:
                    v0[n] = init.values["alpha_sigma0"] * float(np.mean(td.drive.actuation)) \
                        + init.values["sigma0_0"]
                elif n not in _LEVELS.values() and n != "alpha_sigma0":
                    v0[n] = init.values[n]
        v0.update(fixed)
        free = [n for n in default_free(model, with_actuation=False) if n not in fixed]
        scale = np.array([abs(v0[n]) if v0[n] != 0 else SPECS[n].scale for n in free])
        prob = JointProblem(model, [local], v0, free, scale, simulator=sim)
        lo = np.array([SPECS[n].lower for n in free]) / scale
        hi = np.array([min(SPECS[n].upper, 1e3 * s) for n, s in zip(free, scale,
                                                                   strict=True)]) / scale
        best = None
        starts = [np.ones(len(free))] + [np.exp(rng.normal(0, 0.4, len(free)))
                                         for _ in range(n_starts - 1)]
        for k, x0 in enumerate(starts):
            x0 = np.clip(x0, lo, hi)
            res = minimize(prob.cost, x0, method="Nelder-Mead", bounds=list(zip(lo, hi,
                                                                               strict=True)),
                           options={"maxfev": max_fev, "xatol": 1e-6, "fatol": 1e-9,
                                    "adaptive": True})
            if best is None or res.fun < best.fun:
                best = res
            if progress:
                progress(f"  {td.name} start {k + 1}/{n_starts}: J^2/2 = {res.fun:.6g} "
                         f"({res.nfev} evaluations, {'converged' if res.success else 'stopped'})")
        statuses.append(bool(best.success))
        th = prob.theta(best.x)
        per_test.append({n: float(v) for n, v in zip(names, th, strict=True)})
    # assemble: linear fits over actuation, medians elsewhere
    u = np.array([float(np.mean(td.drive.actuation)) for td in data])
    values = {n: float(np.median([p[n] for p in per_test])) for n in names}
    if with_act and np.ptp(u) > 0:
        for lvl, gain in _LEVELS.items():
            if lvl in names:
                y = np.array([p[lvl] for p in per_test])
                values[gain] = float(np.dot(u, y) / np.dot(u, u))
                values[lvl] = 0.0
        if "sigma0_0" in names:
            y = np.array([p["sigma0_0"] for p in per_test])
            a, b = np.polyfit(u, y, 1)
            values["alpha_sigma0"], values["sigma0_0"] = max(float(a), 0.0), max(float(b), 1e2)
    values.update(fixed)
    ps = ParameterSet(
        name=name or f"nm-{model}", model=model, values=values,
        actuation_kind=(tests[0].actuation_kind or "none") if with_act else "none",
        actuation_max=float(max(np.max(a) for a in acts)) if with_act else 0.0,
        actuation_nominal=float(np.median(u)) if with_act else 0.0,
        provenance=Provenance(source=", ".join(td.name for td in data),
                              method="per-test Nelder-Mead then linear fit over actuation "
                                     "(thesis method, baseline)",
                              date=date.today().isoformat()),
    )
    # score on the joint problem (all tests, noise weights, no offsets)
    free = default_free(model, with_act)
    theta = np.array([values[n] for n in names])
    joint = JointProblem(model, data, values, free,
                         np.array([abs(values[n]) or SPECS[n].scale for n in free]),
                         simulator=sim)
    xi = np.array([values[n] for n in free]) / joint.scale
    cost = joint.cost(xi)
    rows, diags = evaluate_tests(joint, theta, values)
    ok = all(statuses)
    return FitResult(
        success=ok, status="converged" if ok else "not converged",
        message="all per-test Nelder-Mead runs converged" if ok else
        "some per-test Nelder-Mead runs stopped at their evaluation limit",
        model=model, parameters=ps, cost=cost,
        estimates={n: ParameterEstimate(n, SPECS[n].unit, values[n], n in free) for n in names},
        free_names=free, correlation=np.zeros((0, 0)), tests=rows, diagnostics=diags,
        warnings=[] if ok else ["some per-test Nelder-Mead runs hit their evaluation limit"],
        starts=[], wall_s=time.perf_counter() - t0, n_residuals=joint.n_res,
        extra={"per_test": per_test},
    )
