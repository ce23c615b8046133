"""Command schedules on disk: the clairvoyant bound's history, replayed as a control case.

File format (CSV, one row per control period): ``time_s`` (start of the
period [s], uniform steps) and one column per model device, ``device1`` ..
``deviceM``, in the device's actuation unit (friction: pressure [Pa]; MR:
voltage [V]), in the order of the layout's model devices. Written by
:func:`write_schedule` (temporary file, then renamed), read by
:func:`read_schedule` with one-line errors naming the file, row or column.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mfdopt.errors import InputError, InputFileNotFound
from mfdopt.fileio import write_text_atomic
from mfdopt.simulate.open_loop import ScheduleController

__all__ = ["read_schedule", "schedule_controller", "write_schedule"]


def write_schedule(path: str | Path, time: np.ndarray, commands: np.ndarray) -> Path:
    """Write a schedule (module docstring).

    Parameters
    ----------
    path : str or path
        ``.csv`` file.
    time : array (P,) [s]
    commands : array (m, P) [Pa or V]

    Returns
    -------
    Path
    """
    p = Path(path)
    if p.suffix.lower() != ".csv":
        raise InputError(f"schedule file {p}: give a .csv name")
    U = np.asarray(commands, dtype=float)
    t = np.asarray(time, dtype=float).ravel()
    if U.ndim != 2 or U.shape[1] != t.size:
        raise InputError(f"schedule: {U.shape} commands for {t.size} times; give (devices, "
                         "periods)")
    head = "time_s," + ",".join(f"device{j + 1}" for j in range(U.shape[0]))
    rows = [head] + [",".join([f"{t[k]:.9g}"] + [f"{u:.9g}" for u in U[:, k]])
                     for k in range(t.size)]
    write_text_atomic("\n".join(rows) + "\n", p)
    return p


def read_schedule(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a schedule: ``(time [s] (P,), commands (m, P) [Pa or V])``."""
    p = Path(path).expanduser()
    if not p.is_file():
        raise InputFileNotFound(f"schedule file {p} not found; write one with `mfdopt control "
                                "bound --out FILE.csv`")
    lines = [ln for ln in p.read_text(encoding="utf-8").splitlines() if ln.strip()]
    if len(lines) < 2:
        raise InputError(f"{p}: no rows; a schedule has a header and one row per control period")
    head = [c.strip() for c in lines[0].split(",")]
    want = ["time_s"] + [f"device{j + 1}" for j in range(len(head) - 1)]
    if len(head) < 2 or head != want:
        raise InputError(f"{p}: header {','.join(head)!r}; expected {','.join(want)!r}")
    data = np.empty((len(lines) - 1, len(head)))
    for i, ln in enumerate(lines[1:], start=2):
        parts = ln.split(",")
        try:
            vals = [float(v) for v in parts]
        except ValueError:
            vals = []
        if len(vals) != len(head) or not all(math.isfinite(v) for v in vals):
            raise InputError(f"{p}: row {i} is not {len(head)} finite numbers")
        data[i - 2] = vals
    if np.any(data[:, 1:] < 0):
        i = int(np.argmax(np.any(data[:, 1:] < 0, axis=1))) + 2
        raise InputError(f"{p}: row {i} has a negative command; commands are >= 0")
    return data[:, 0], data[:, 1:].T


def schedule_controller(path: str | Path, structure, dt_control: float) -> ScheduleController:
    """A :class:`ScheduleController` for ``structure`` from a schedule file.

    Parameters
    ----------
    path : str or path
    structure : Structure
        Its model devices must match the file's columns.
    dt_control : float [s]
        The run's control period; the file's time step must equal it.
    """
    t, U = read_schedule(path)
    mm = structure.n_nonlinear
    if U.shape[0] != mm:
        raise InputError(f"{path}: {U.shape[0]} device columns; the layout has {mm} commanded "
                         "devices")
    if t.size > 1:
        dt = float(np.median(np.diff(t)))
        if not math.isclose(dt, dt_control, rel_tol=1e-6):
            raise InputError(f"{path}: time step {dt:.6g} s; the run's control period is "
                             f"{dt_control:.6g} s; use the control rate the schedule was made at")
    return ScheduleController(U)
