"""Device parameter sets drawn from the uncertainty an identification stored with a set.

Pure functions on :class:`~mfdopt.models.parameters.ParameterSet` data, shared
by the campaigns (``params_draws``, :mod:`mfdopt.campaign.draws`) and the
robustness check of a design (:mod:`mfdopt.design.robust`).

Covariance
----------
``uncertainty["covariance"] = {"names": [...], "matrix": [[...], ...]}`` [SI
units squared], as ``mfdopt fit`` writes it (the joint covariance of the free
parameters, :func:`mfdopt.identification.joint.fit`), is used as it is. A set
with only ``uncertainty[name] = {"stderr": ...}`` per parameter (files written
before the covariance was stored) gives the diagonal of the squared standard
errors; :func:`draw_parameter_sets` then warns (correlations ignored).

Draws come from the multivariate normal centred on the set's values. A draw
outside a parameter's bounds (:meth:`ParameterSet.bound`) is rejected and
drawn again, so every set is valid; parameters without an uncertainty keep
their value.

Transfer to another device
--------------------------
A fit is often of a laboratory device while the design uses a scaled one
(``mfd-200kN`` is the prototype scaled by force). :func:`transfer_draws`
carries the *relative* deviation of each drawn parameter over to the target
set: ``x_target * x_draw / x_fit``. For the fitted set itself this is the
draw. A parameter fitted at exactly 0 has no relative deviation and keeps the
target's value (the caller is told which).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np

from mfdopt.errors import InputError, InputWarning
from mfdopt.models.parameters import ParameterSet

__all__ = ["MAX_DRAWS", "covariance_of", "draw_parameter_sets", "transfer_draws"]

#: most draws one request may ask for
MAX_DRAWS = 10000

#: tries per accepted draw before the bounds are declared too tight
_MAX_TRIES = 1000


def covariance_of(ps: ParameterSet, where: str) -> tuple[list[str], np.ndarray, bool]:
    """Names and covariance [SI^2] of the uncertain parameters of a set.

    Parameters
    ----------
    ps : ParameterSet
    where : str
        Names the set in error messages (e.g. its file).

    Returns
    -------
    names : list of str
    cov : ndarray (k, k) [SI^2]
    full : bool
        True when the set stored the full matrix, False for the diagonal of
        the standard errors.

    Raises
    ------
    InputError
        A malformed covariance, or a set without any uncertainty.
    """
    unc = ps.uncertainty or {}
    if "covariance" in unc:
        c = unc["covariance"]
        try:
            names = [str(n) for n in c["names"]]
            cov = np.array(c["matrix"], dtype=float)
        except (KeyError, TypeError, ValueError):
            raise InputError(
                f"{where}: uncertainty.covariance must be {{\"names\": [...], \"matrix\": "
                "[[...]]}; fix or regenerate the file"
            ) from None
        k = len(names)
        unknown = [n for n in names if n not in ps.values]
        if unknown:
            raise InputError(f"{where}: uncertainty.covariance names unknown parameter(s) "
                             f"{', '.join(unknown)}")
        if cov.shape != (k, k) or not np.all(np.isfinite(cov)) or not np.allclose(cov, cov.T):
            raise InputError(f"{where}: uncertainty.covariance matrix must be a finite symmetric "
                             f"{k} x {k} matrix")
        if k and np.linalg.eigvalsh(cov).min() < -1e-9 * max(1.0, float(np.abs(cov).max())):
            raise InputError(f"{where}: uncertainty.covariance is not positive semidefinite")
        return names, cov, True
    names, se = [], []
    for n, v in unc.items():
        s = v.get("stderr") if isinstance(v, dict) else None
        if isinstance(s, int | float) and math.isfinite(s) and s > 0 and n in ps.values:
            names.append(n)
            se.append(float(s))
    if not names:
        raise InputError(
            f"{where}: the parameter set holds no standard errors or covariance to draw from; "
            "use a set written by 'mfdopt fit'"
        )
    return names, np.diag(np.square(se)), False


def draw_parameter_sets(ps: ParameterSet, n: int, seed: int, *,
                        where: str | None = None) -> list[ParameterSet]:
    """``n`` parameter sets drawn from the uncertainty of ``ps`` (see the module docstring).

    Parameters
    ----------
    ps : ParameterSet
        A set with ``uncertainty`` (written by ``mfdopt fit``).
    n : int
        Number of draws, 1..:data:`MAX_DRAWS`.
    seed : int
        Seed of the random generator; the same (set, n, seed) gives the same sets.
    where : str, optional
        Names the set in messages (default its name).

    Returns
    -------
    list of ParameterSet
        Named ``"{name}-draw{i}"``.

    Raises
    ------
    InputError
        No uncertainty, a bad ``n``, or bounds too tight for the spread.
    """
    where = ps.name if where is None else where
    if not (isinstance(n, int) and 1 <= n <= MAX_DRAWS):
        raise InputError(f"{where}: {n!r} draws; give an integer 1..{MAX_DRAWS}")
    names, cov, full = covariance_of(ps, where)
    if not full:
        warnings.warn(
            f"{where}: no covariance matrix in the parameter set; drawing {', '.join(names)} "
            "independently from their standard errors (correlations ignored)",
            InputWarning,
            stacklevel=2,
        )
    rng = np.random.default_rng(seed)
    mean = np.array([ps.values[k] for k in names], dtype=float)
    lo = np.array([ps.bound(k)[0] for k in names])
    hi = np.array([ps.bound(k)[1] for k in names])
    out: list[ParameterSet] = []
    for i in range(n):
        for _ in range(_MAX_TRIES):
            x = rng.multivariate_normal(mean, cov, method="eigh")
            if np.all((x >= lo) & (x <= hi)):
                break
        else:
            raise InputError(
                f"{where}: {_MAX_TRIES} draws in a row fell outside the parameter bounds; the "
                "uncertainty is too wide for the bounds (check the fit)"
            )
        vals = {**ps.values, **{k: float(v) for k, v in zip(names, x, strict=True)}}
        out.append(replace(ps, name=f"{ps.name}-draw{i}", values=vals))
    return out


def transfer_draws(fitted: ParameterSet, draws: list[ParameterSet],
                   target: ParameterSet) -> tuple[list[ParameterSet], list[str]]:
    """Carry the relative deviations of ``draws`` from ``fitted`` over to ``target``.

    Parameters
    ----------
    fitted : ParameterSet
        The set the draws are centred on.
    draws : list of ParameterSet
        From :func:`draw_parameter_sets` on ``fitted``.
    target : ParameterSet
        The device to perturb (same model).

    Returns
    -------
    sets : list of ParameterSet
        ``target`` with ``x_target * x_draw / x_fit`` for every parameter the
        draws change, named ``"{target}-draw{i}"``.
    kept : list of str
        Drawn parameters fitted at exactly 0: no relative deviation, the
        target keeps its value.

    Raises
    ------
    InputError
        The models differ.
    """
    if fitted.model != target.model:
        raise InputError(f"parameter set {fitted.name!r} is a {fitted.model} fit; the device "
                         f"{target.name!r} is {target.model}: give a fit of the same model")
    changed = sorted({k for d in draws for k in d.values if d.values[k] != fitted.values[k]})
    kept = [k for k in changed if fitted.values[k] == 0.0]
    ratio_keys = [k for k in changed if fitted.values[k] != 0.0]
    out = []
    for i, d in enumerate(draws):
        vals = dict(target.values)
        for k in ratio_keys:
            vals[k] = float(target.values[k] * d.values[k] / fitted.values[k])
        out.append(replace(target, name=f"{target.name}-draw{i}", values=vals))
    return out, kept
