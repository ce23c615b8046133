"""Device parameter sets drawn from a fit's uncertainty, for a campaign grid.

A campaign's ``params_draws = {fit = "params.json", n = 10, seed = 0}``
draws ``n`` parameter sets from a multivariate normal distribution centred
on the fitted values of the set that ``mfdopt fit`` wrote. The drawing itself
(covariance or standard errors, bounds, seeding) is
:mod:`mfdopt.models.parameter_draws`, shared with the design's robustness
check; this module reads the file.
"""

from __future__ import annotations

from pathlib import Path

from mfdopt.models.parameter_draws import MAX_DRAWS, covariance_of
from mfdopt.models.parameter_draws import draw_parameter_sets as _draw
from mfdopt.models.parameters import ParameterSet, load_parameter_set

__all__ = ["MAX_DRAWS", "covariance_of", "draw_parameter_sets"]


def draw_parameter_sets(fit: str | Path, n: int, seed: int) -> list[ParameterSet]:
    """``n`` parameter sets drawn from the uncertainty of a fit file.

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
    return _draw(load_parameter_set(fit), n, seed, where=str(fit))
