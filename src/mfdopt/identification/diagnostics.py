"""Where in the cycle a fit's residual sits: near reversals or in sliding."""

from __future__ import annotations

import numpy as np

from mfdopt.identification.metrics import fit_metrics
from mfdopt.identification.problem import JointProblem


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



__all__ = ["evaluate_tests", "reversal_zone_length"]
