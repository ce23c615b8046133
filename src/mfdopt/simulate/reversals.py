"""Reversal points of a measured or generated displacement history.

A reversal is a turning point of the displacement: the stroke changes direction.
Measured signals carry noise, so a turning point only counts when the motion
afterwards travels back by more than ``threshold`` [m] (a hysteresis, or
"rainflow-style" peak picking). This makes the result independent of the
sampling rate and immune to noise smaller than the threshold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Reversals:
    """Turning points of a displacement history.

    Attributes
    ----------
    index : array of int
        Sample index of each turning point (the extremum sample).
    direction : array of int
        Direction of motion *after* each turning point: +1 or -1.
    initial_direction : int
        Direction of motion from the first sample to the first turning point.
    """

    index: np.ndarray
    direction: np.ndarray
    initial_direction: int

    @property
    def count(self) -> int:
        """Number of turning points."""
        return int(self.index.size)


def find_reversals(displacement: np.ndarray, threshold: float) -> Reversals:
    """Find turning points of ``displacement`` with a travel hysteresis.

    Parameters
    ----------
    displacement : array [m]
        Sampled stroke.
    threshold : float [m]
        Minimum travel back from an extremum for it to count as a reversal.
        Must be positive.

    Returns
    -------
    Reversals
        Indices of the extrema and the direction after each one.
    """
    x = np.asarray(displacement, dtype=float)
    if not threshold > 0:
        raise ValueError("threshold must be positive")
    idx: list[int] = []
    dirs: list[int] = []
    # direction is unknown until the motion leaves the starting band
    direction = 0
    ext_i = 0
    lo_i = hi_i = 0
    initial = 0
    for i in range(1, x.size):
        xi = x[i]
        if direction == 0:
            if xi > x[hi_i]:
                hi_i = i
            if xi < x[lo_i]:
                lo_i = i
            if x[hi_i] - x[lo_i] > threshold:
                # first excursion decides the initial direction
                direction = 1 if hi_i > lo_i else -1
                ext_i = hi_i if direction == 1 else lo_i
                initial = direction
            continue
        if direction == 1:
            if xi >= x[ext_i]:
                ext_i = i
            elif x[ext_i] - xi > threshold:
                idx.append(ext_i)
                dirs.append(-1)
                direction = -1
                ext_i = i
        else:
            if xi <= x[ext_i]:
                ext_i = i
            elif xi - x[ext_i] > threshold:
                idx.append(ext_i)
                dirs.append(1)
                direction = 1
                ext_i = i
    return Reversals(np.asarray(idx, dtype=int), np.asarray(dirs, dtype=int), initial or 1)
