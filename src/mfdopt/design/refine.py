"""Stage 3 of the design: sizes refined on time histories (CasADi NLP, IPOPT, exact gradients).

The stage is split by concern:

* :mod:`mfdopt.design.refine_problem`: the problem, :class:`RefineProblem`
  (constraint rows per hazard, limit and channel, their optional log-sum-exp
  aggregation, values and Jacobians from the engine, cached per point);
* :mod:`mfdopt.design.refine_solve`: the solve, :func:`refine_sizes` (IPOPT
  through a :class:`casadi.Callback`, its quasi-Newton memory, continuation
  on the KS sharpness, the bias updates of the aggregates' limits, the
  pre-check at the largest sizes, the statuses of :class:`RefineResult`);
* this module: the public names of both, and the rounding of continuous
  device counts to whole devices (:func:`whole_devices`, :func:`round_counts`).

Rounding (used by :func:`mfdopt.design.pipeline.run_design`)
------------------------------------------------------------
The pipeline sizes every allowed story by ``x_i`` catalogue devices
(continuous, ``0 <= x_i <= max_per_story``, ``sum x_i <= budget``).
:func:`whole_devices` makes whole devices of it, ``k_i = ceil(x_i - tol)``:

* rounding up keeps each story's capacity at least the NLP's (less ``tol``
  devices), and drifts and strokes fall as the capacity grows;
  ``x_i <= max_per_story`` gives ``k_i <= max_per_story``;
* friction: the story holds ``k_i`` devices (capacity ``k_i``);
  viscous: ``k_i`` devices share the story's coefficient ``c0 x_i``
  (each ``c0 x_i / k_i``, at most ``(1 + tol) c0``); a story below ``tol``
  devices is left empty;
* the budget: the NLP keeps ``sum x_i <= budget``, but rounding up can add
  up to ``1 - tol`` device per story. Over the budget, a friction device is
  taken from the story rounded up the most (``k_i - x_i`` largest: the
  least capacity below the NLP's point), one at a time; viscous devices are
  merged (fewer devices, same coefficient, while one device stays within
  ``max_scale c0``). The pipeline re-evaluates the smooth peaks at the
  rounded design and uses it only when it meets every limit and the budget;
  stage 4 verifies it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mfdopt.design.refine_problem import FRICTION_FLOOR, MEASURE_OF, Binding, RefineProblem
from mfdopt.design.refine_solve import (
    RefineOptions,
    RefineResult,
    _classify,  # noqa: F401  (tests of the statuses)
    meets_limits,
    refine_sizes,
)

__all__ = ["FRICTION_FLOOR", "MEASURE_OF", "Binding", "RefineOptions", "RefineProblem",
           "RefineResult", "WholeDevices", "meets_limits", "refine_sizes", "round_counts",
           "whole_devices"]

def round_counts(counts: np.ndarray, x: np.ndarray, tolerance: float = 0.05) -> np.ndarray:
    """Whole catalogue devices per block from refined scales: ``ceil(count x - tolerance)``.

    Parameters
    ----------
    counts : array of int (m,)
        Devices per block of the refined structure.
    x : array (m,) [-]
        Refined capacity scale of one device per block.
    tolerance : float [devices]
        A block within ``tolerance`` above a whole number is rounded down (its
        small deficit is left to the verification).

    Returns
    -------
    ndarray of int (m,)
        May hold zeros (the block is dropped).
    """
    k = np.asarray(counts, dtype=float) * np.asarray(x, dtype=float)
    return np.maximum(np.ceil(k - tolerance), 0).astype(int)


@dataclass(frozen=True, eq=False)
class WholeDevices:
    """Whole devices per story from continuous ones (:func:`whole_devices`).

    Attributes
    ----------
    counts : ndarray of int (m,)
        Devices per story (0: empty).
    devices : ndarray (m,) [devices]
        The story's capacity in catalogue devices after rounding: ``counts``
        (friction) or the continuous value where ``counts > 0`` (viscous).
    budget_reduced : int
        Devices taken (friction) or merged away (viscous) to meet the budget.
    over_budget : bool
        ``counts.sum()`` still exceeds the budget.
    """

    counts: np.ndarray
    devices: np.ndarray
    budget_reduced: int
    over_budget: bool


def whole_devices(devices: np.ndarray, *, tolerance: float = 0.05,
                  max_count: int | None = None, budget: int | None = None,
                  viscous: bool = False, max_scale: float = 4.0) -> WholeDevices:
    """Round continuous devices per story to whole ones (module docstring).

    Parameters
    ----------
    devices : array (m,) [devices]
        Continuous capacity per story, in catalogue devices.
    tolerance : float [devices]
        ``ceil(x - tolerance)``.
    max_count : int, optional
        Most devices per story.
    budget : int, optional
        Most devices in total.
    viscous : bool
        Dashpots (the coefficient stays continuous) instead of friction devices.
    max_scale : float [-]
        Viscous: most coefficient of one device over the catalogue one when
        devices are merged for the budget.

    Returns
    -------
    WholeDevices
    """
    x = np.maximum(np.asarray(devices, dtype=float).ravel(), 0.0)
    k = np.maximum(np.ceil(x - tolerance), 0).astype(int)
    if max_count is not None:
        k = np.minimum(k, int(max_count))
    reduced = 0
    while budget is not None and int(k.sum()) > budget:
        if viscous:  # merge: one device fewer where the others stay within max_scale c0
            ok = (k > 1) & (x / np.maximum(k - 1, 1) <= max_scale * (1 + 1e-12))
            if not np.any(ok):
                break
            j = int(np.argmin(np.where(ok, x / np.maximum(k - 1, 1), np.inf)))
        else:  # the story rounded up the most gives up a device
            j = int(np.argmax(np.where(k > 0, k - x, -np.inf)))
        k[j] -= 1
        reduced += 1
    cap = np.where(k > 0, x, 0.0) if viscous else k.astype(float)
    return WholeDevices(k, cap, reduced, budget is not None and int(k.sum()) > budget)
