"""Goodness-of-fit metrics between a measured and a predicted force history."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class FitMetrics:
    """Error measures of one test.

    Attributes
    ----------
    rmse_N : float [N]
        Root-mean-square error.
    nrmse : float [-]
        RMSE over the measured force range (max - min).
    mae_N : float [N]
        Mean absolute error.
    trac : float [-]
        Time response assurance criterion,
        ``(m . p)^2 / ((m . m)(p . p))``: 1 for identical shapes.
    peak_error_N : float [N]
        Largest absolute error.
    """

    rmse_N: float
    nrmse: float
    mae_N: float
    trac: float
    peak_error_N: float

    def to_dict(self) -> dict:
        """Plain-float dictionary."""
        return {k: float(v) for k, v in asdict(self).items()}


def fit_metrics(measured: np.ndarray, predicted: np.ndarray) -> FitMetrics:
    """Compute :class:`FitMetrics` of ``predicted`` against ``measured`` [N]."""
    m = np.asarray(measured, float)
    p = np.asarray(predicted, float)
    e = p - m
    rmse = float(np.sqrt(np.mean(e**2)))
    rng = float(np.ptp(m))
    den = float(np.dot(m, m) * np.dot(p, p))
    trac = float(np.dot(m, p) ** 2 / den) if den > 0 else 0.0
    return FitMetrics(
        rmse_N=rmse,
        nrmse=rmse / rng if rng > 0 else float("inf"),
        mae_N=float(np.mean(np.abs(e))),
        trac=trac,
        peak_error_N=float(np.max(np.abs(e))),
    )
