"""Device parameter sets drawn from a fit's uncertainty.

A campaign's ``params_draws = {fit = "params.json", n = 10, seed = 0}``
draws ``n`` parameter sets from a multivariate normal distribution centred
on the fitted values of the set that ``mfdopt fit`` wrote.

Covariance
----------
``uncertainty["covariance"] = {"names": [...], "matrix": [[...], ...]}`` in
the parameter-set JSON [SI units squared], if present, is used as it is.
``mfdopt fit`` does not store it yet: it writes only
``uncertainty[name] = {"stderr": ..., "ci95": [...]}`` for each free
parameter (:func:`mfdopt.identification.joint.fit`, which holds the full
covariance ``cov`` and the correlation matrix). Without the matrix the
parameters are drawn independently from their standard errors, and an
:class:`~mfdopt.errors.InputWarning` says so (correlations ignored).

Draws outside a parameter's bounds (:meth:`ParameterSet.bound`) are
rejected and redrawn, so every set is valid; parameters without an
uncertainty keep their fitted value.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from mfdopt.errors import InputError, InputWarning
from mfdopt.models.parameters import ParameterSet, load_parameter_set

__all__ = ["MAX_DRAWS", "covariance_of", "draw_parameter_sets"]

#: most draws one spec may ask for
MAX_DRAWS = 10000

#: tries per accepted draw before the bounds are declared too tight
_MAX_TRIES = 1000


def covariance_of(ps: ParameterSet, where: str) -> tuple[list[str], np.ndarray, bool]:
    """Names and covariance [SI^2] of the uncertain parameters of a set.

    Returns
    -------
    names : list of str
    cov : ndarray (k, k)
    full : bool
        True when the set stored the full matrix, False for the diagonal of
        the standard errors.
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


def draw_parameter_sets(fit: str | Path, n: int, seed: int) -> list[ParameterSet]:
    """``n`` parameter sets drawn from a fit's uncertainty (see the module docstring).

    Parameters
    ----------
    fit : str or Path
        Parameter-set JSON written by ``mfdopt fit``.
    n : int
        Number of draws.
    seed : int
        Seed of the random generator; the same (file, n, seed) gives the same sets.

    Returns
    -------
    list of ParameterSet
        Named ``"{name}-draw{i}"``.
    """
    where = str(fit)
    ps = load_parameter_set(fit)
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
