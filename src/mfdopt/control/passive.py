"""Passive control cases as controllers: constant commands on the closed-loop engine.

The cases themselves (uncontrolled, passive-off, passive-on, viscous) and the
structure each one runs are defined once, in
:mod:`mfdopt.simulate.scenarios` (:func:`~mfdopt.simulate.scenarios.passive_case_structure`).
This module turns their constant commands into a :class:`PassiveController`, a
symbolic law, so the engine compiles the whole loop; the uncontrolled and
viscous cases run with no controller.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mfdopt.control.base import SymbolicController
from mfdopt.errors import InputError
from mfdopt.simulate.scenarios import PASSIVE_CASES, passive_case_structure
from mfdopt.simulate.structure import Structure

__all__ = ["CASES", "PassiveController", "passive_case"]

#: names of the passive control cases (:data:`mfdopt.simulate.scenarios.PASSIVE_CASES`)
CASES = PASSIVE_CASES


class PassiveController(SymbolicController):
    """Constant commands, one per device.

    Parameters
    ----------
    actuation : float or array (n_devices,) [Pa or N]
        Held command of each device.
    name : str
        Label, e.g. ``"passive-on"``.
    """

    passive = True

    def __init__(self, actuation, name: str = "passive") -> None:
        super().__init__()
        a = np.atleast_1d(np.asarray(actuation, dtype=float))
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise InputError(f"{name}: actuation must be finite and >= 0 [Pa]")
        self.actuation = a
        self.name = name

    def _full(self, n_devices: int) -> np.ndarray:
        a = self.actuation
        if a.size == 1:
            a = np.full(n_devices, float(a[0]))
        if a.size != n_devices:
            raise InputError(
                f"{self.name}: {a.size} actuation values for {n_devices} devices; give one or "
                f"{n_devices}"
            )
        return a

    def gains(self) -> np.ndarray:
        """The held commands (the law's gains: a sweep over them compiles once)."""
        return self._full(self._n_devices) if self._n_devices else self.actuation

    def build_law(self, n_devices: int, n_measurements: int, dt_control: float):
        """``law(y, c, g) -> (g, c)`` with an empty state; ``g`` the actuation per device."""
        self._full(n_devices)
        y = ca.SX.sym("y", n_measurements)
        c = ca.SX.sym("c", 0)
        g = ca.SX.sym("g", n_devices)
        law = ca.Function("law_passive", [y, c, g], [g, c], ["y", "c", "g"], ["u", "c_next"])
        return law, np.zeros(0)


def passive_case(
    case: str, structure: Structure, stroke_amplitude: np.ndarray | float | None = None
) -> tuple[Structure, PassiveController | None]:
    """Structure and controller of one passive case.

    A thin wrapper of :func:`mfdopt.simulate.scenarios.passive_case_structure`
    that wraps its constant command in a :class:`PassiveController`.

    Parameters
    ----------
    case : {"uncontrolled", "passive-off", "passive-on", "viscous"}
    structure : Structure
        Building with its model devices.
    stroke_amplitude : float or array (m,) [m], optional
        Design stroke amplitude of the viscous case (e.g. peak strokes of the
        passive-on run under the same hazard); required for "viscous".

    Returns
    -------
    structure : Structure
        The structure to simulate (bare building, the same, or with dashpots).
    controller : PassiveController or None
    """
    st, actuation = passive_case_structure(case, structure, stroke_amplitude)
    return st, None if actuation is None else PassiveController(actuation, case)
