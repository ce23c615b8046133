"""Passive control cases: uncontrolled, passive-off, passive-on and the viscous damper.

=============  ===========================================================
case           what runs
=============  ===========================================================
uncontrolled   the bare building: no devices at all
passive-off    every device held at zero actuation (minimum pressure)
passive-on     every device held at its maximum actuation
viscous        every device replaced by its equivalent linear dashpot
               ``c_eq = 4 F / (pi omega1 X)`` (see
               :func:`mfdopt.simulate.structure.equivalent_viscous_coefficients`)
=============  ===========================================================

The constant commands are a :class:`PassiveController`, a symbolic law, so the
engine compiles the whole loop. The viscous case is a structure (dashpots in
the damping matrix) run on the same engine with no controller.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mfdopt.control.base import SymbolicController
from mfdopt.errors import InputError
from mfdopt.simulate.structure import Structure, build_structure, viscous_structure

__all__ = ["CASES", "PassiveController", "passive_case"]

#: names of the passive control cases
CASES = ("uncontrolled", "passive-off", "passive-on", "viscous")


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

    def build_law(self, n_devices: int, n_measurements: int, dt_control: float):
        """``law(y, c) -> (actuation, c)`` with an empty state."""
        a = self.actuation
        if a.size == 1:
            a = np.full(n_devices, float(a[0]))
        if a.size != n_devices:
            raise InputError(
                f"{self.name}: {a.size} actuation values for {n_devices} devices; give one or "
                f"{n_devices}"
            )
        y = ca.SX.sym("y", n_measurements)
        c = ca.SX.sym("c", 0)
        law = ca.Function("law_passive", [y, c], [ca.DM(a), c], ["y", "c"], ["u", "c_next"])
        return law, np.zeros(0)


def passive_case(
    case: str, structure: Structure, stroke_amplitude: np.ndarray | float | None = None
) -> tuple[Structure, PassiveController | None]:
    """Structure and controller of one passive case.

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
    if case == "uncontrolled":
        return build_structure(structure.building, None), None
    if structure.m == 0:
        raise InputError(f"control case {case!r} needs dampers; the building has no layout")
    if case == "passive-off":
        return structure, PassiveController(np.zeros(structure.n_nonlinear), "passive-off")
    if case == "passive-on":
        return structure, PassiveController(structure.actuation_max, "passive-on")
    if case == "viscous":
        if stroke_amplitude is None:
            raise InputError("the viscous case needs a design stroke amplitude [m]")
        return viscous_structure(structure, stroke_amplitude), None
    raise InputError(f"unknown control case {case!r}; use one of {', '.join(CASES)}")
