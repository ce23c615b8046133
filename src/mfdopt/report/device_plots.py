"""Hysteresis plots of device tests: force-displacement, force-velocity, force-time.

The layout follows the thesis's Figs. 2.21-2.25: one row per test, the
force-displacement loop and the force-velocity loop side by side, here with
the force history added. Measured data are drawn in grey, the model in colour.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mfdopt.report.figures import save_png  # noqa: E402


@dataclass(frozen=True)
class LoopData:
    """One test to draw.

    Attributes
    ----------
    label : str
    time : array [s]
    displacement : array [m]
    velocity : array [m/s]
    model_force : array [N]
    measured_force : array [N] or None
    """

    label: str
    time: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray
    model_force: np.ndarray
    measured_force: np.ndarray | None = None


def plot_hysteresis(
    tests: Sequence[LoopData], path: str | os.PathLike, *, title: str | None = None
) -> None:
    """Draw force-displacement, force-velocity and force-time panels per test.

    Parameters
    ----------
    tests : sequence of LoopData
        One row per test.
    path : path
        PNG file to write.
    title : str, optional
        Figure title.
    """
    n = len(tests)
    fig, axes = plt.subplots(n, 3, figsize=(13, 3.1 * n), squeeze=False)
    for row, t in zip(axes, tests, strict=True):
        kn = 1e-3
        if t.measured_force is not None:
            kw = dict(color="0.55", lw=0.6, label="measured")
            row[0].plot(t.displacement * 1e3, t.measured_force * kn, **kw)
            row[1].plot(t.velocity * 1e3, t.measured_force * kn, **kw)
            row[2].plot(t.time, t.measured_force * kn, **kw)
        kw = dict(color="tab:red", lw=0.9, label="model")
        row[0].plot(t.displacement * 1e3, t.model_force * kn, **kw)
        row[1].plot(t.velocity * 1e3, t.model_force * kn, **kw)
        row[2].plot(t.time, t.model_force * kn, **kw)
        row[0].set_xlabel("displacement [mm]")
        row[1].set_xlabel("velocity [mm/s]")
        row[2].set_xlabel("time [s]")
        for ax in row:
            ax.set_ylabel("force [kN]")
            ax.grid(True, lw=0.3)
        row[0].set_title(t.label, loc="left", fontsize=9)
    axes[0, 2].legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_png(fig, path, dpi=110)
