"""Semi-active controllers of ``mfdopt simulate --control``: the command-line side.

The controller cases themselves (the ``--control`` forms, their default
sensors, designing a controller for a structure, sensors and control period)
live in :mod:`mfdopt.control.cases`, shared with the campaign registry
(:mod:`mfdopt.campaign.controls`); they are re-exported here. This module adds
what the command line needs on top: ``--sensors`` parsing
(:func:`parse_sensors`) and the controller history as time-table columns
(:func:`history_columns`).
"""

from __future__ import annotations

import numpy as np

from mfdopt.control.cases import (
    SEMIACTIVE_KINDS,
    default_delay_controller,
    default_sensors,
    is_semiactive,
    semiactive_controller,
)
from mfdopt.errors import InputError

__all__ = ["SEMIACTIVE_KINDS", "default_delay_controller", "default_sensors", "history_columns",
           "is_semiactive", "parse_sensors", "semiactive_controller"]


def parse_sensors(text: str | None, spec: str):
    """:class:`~mfdopt.simulate.sensors.Sensors` of ``--sensors a,b,...`` (or the default)."""
    from mfdopt.simulate.sensors import Sensors

    if text is None:
        return Sensors(default_sensors(spec))
    chans = tuple(c.strip() for c in text.split(",") if c.strip())
    if not chans:
        raise InputError(f"--sensors {text!r}: give channels such as accel:all,stroke:all")
    return Sensors(chans)


def history_columns(result) -> dict[str, np.ndarray]:
    """Controller history as extra columns of the time table, NaN between control times.

    Names: ``ctrl_tau_s``, ``ctrl_d``, ``ctrl_force{j}_N`` (desired device
    forces), ``ctrl_command{j}``, ``ctrl_gain{i}``, ``ctrl_sliding{j}_m_s``
    (SMC's sliding variables), ``ctrl_applied{j}`` (the actuation the device
    had when the delay-feedback law ran) and ``ctrl_{name}{j}`` for any other internal
    output of a symbolic law (1-based), the value of period ``k`` on the
    sample at its start time. Every controller has ``force`` and ``command``
    (clipped-optimal and SMC through their law's internal outputs, MDC, VMDC
    and ISDC through their history). Empty when the result has no
    ``controller_history``.
    """
    h = result.controller_history
    if not h or "t" not in h or np.asarray(h["t"]).size == 0:
        return {}
    t = np.asarray(result.time, float)
    rows = np.clip(np.searchsorted(t, np.asarray(h["t"], float) - 1e-9 * max(result.dt, 1e-12)),
                   0, t.size - 1)
    out: dict[str, np.ndarray] = {}

    def put(name, values):
        col = np.full(t.size, np.nan)
        col[rows] = values
        out[name] = col

    for key, name in (("tau", "ctrl_tau_s"), ("d", "ctrl_d")):
        if key in h:
            put(name, np.asarray(h[key], float))
    named = {"force": "ctrl_force{}_N", "command": "ctrl_command{}", "gains": "ctrl_gain{}",
             "sliding": "ctrl_sliding{}_m_s", "applied": "ctrl_applied{}"}
    for key in h:
        if key in ("t", "tau", "d"):
            continue
        name = named.get(key, f"ctrl_{key}{{}}")
        a = np.asarray(h[key], float).reshape(rows.size, -1)
        for j in range(a.shape[1]):
            put(name.format(j + 1), a[:, j])
    return out
