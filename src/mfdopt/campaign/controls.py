"""Control cases of a campaign: one registry from a name to how its run is built.

A campaign names its control cases by strings (``"passive-on"``,
``"smc:1"``). :func:`control_case` turns a name into a :class:`ControlCase`:
whether the case uses the building's devices, which other cases' results it
needs (same building, layout, hazard, seed and parameter draw), and a
function that returns the structure and controller to simulate.

A new controller plugs in with one call of :func:`register_control`, made at
import time of this module (workers of a Dask cluster import it afresh, so a
registration made only in the driver process would not reach them)::

    register_control("smc", lambda arg: ControlCase(f"smc:{arg}", True, (), make_smc(arg)))

Built-in cases (:mod:`mfdopt.simulate.scenarios`, :mod:`mfdopt.control.passive`):
``uncontrolled`` (bare building), ``passive-off``, ``passive-on`` and
``viscous`` (needs ``passive-on``: its peak strokes are the design stroke
amplitudes, :func:`mfdopt.simulate.scenarios.viscous_design_strokes`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from mfdopt.errors import InputError

__all__ = ["ControlCase", "control_case", "known_controls", "register_control"]

#: make(structure, needed, seed) -> (structure to run, controller or None);
#: ``needed`` maps each name of ``ControlCase.needs`` to the ResponsePeaks of that run
MakeFn = Callable[[Any, Mapping[str, Any], int], tuple[Any, Any]]


@dataclass(frozen=True)
class ControlCase:
    """How one control case of a campaign is run.

    Attributes
    ----------
    name : str
        Name as the spec gives it.
    uses_devices : bool
        False when the run ignores the layout and the device parameters (the
        uncontrolled building); such a run is shared by every layout and draw.
    needs : tuple of str
        Control cases whose results (peaks) this case needs, run first on the
        same building, layout, hazard, seed and draw.
    make : callable
        ``make(structure, needed, seed) -> (structure, controller)``:
        ``structure`` is the building with its devices, ``needed`` maps each
        name of ``needs`` to its :class:`~mfdopt.design.indices.ResponsePeaks`,
        ``seed`` is the run's seed (e.g. for sensor noise).
    """

    name: str
    uses_devices: bool
    needs: tuple[str, ...]
    make: MakeFn


_FACTORIES: dict[str, Callable[[str | None], ControlCase]] = {}


def register_control(prefix: str, factory: Callable[[str | None], ControlCase]) -> None:
    """Register a family of control cases.

    Parameters
    ----------
    prefix : str
        Name before the optional ``:ARG`` (``"smc"`` for ``"smc:1"``).
    factory : callable
        ``factory(arg) -> ControlCase``, ``arg`` being the text after the
        colon or None; raise :class:`~mfdopt.errors.InputError` for a bad one.
    """
    if not prefix or ":" in prefix:
        raise InputError(f"control prefix {prefix!r}: give a non-empty name without ':'")
    _FACTORIES[prefix] = factory


def known_controls() -> list[str]:
    """Registered prefixes, for messages."""
    return sorted(_FACTORIES)


def control_case(name: str) -> ControlCase:
    """The :class:`ControlCase` of a control name.

    Raises
    ------
    InputError
        Unknown prefix or a bad argument.
    """
    if not isinstance(name, str) or not name:
        raise InputError(f"control {name!r}: give a control name such as 'passive-on'")
    prefix, colon, arg = name.partition(":")
    if prefix not in _FACTORIES:
        raise InputError(f"unknown control {name!r}; use one of {', '.join(known_controls())}")
    return _FACTORIES[prefix](arg if colon else None)


# ---------------------------------------------------------------------------
# built-in passive cases
# ---------------------------------------------------------------------------


def _passive(case: str) -> Callable[[str | None], ControlCase]:
    def make(structure, needed, seed):
        from mfdopt.control.passive import passive_case

        if case != "viscous":
            return passive_case(case, structure)
        from mfdopt.simulate.scenarios import viscous_design_strokes

        # the peaks hold max |stroke| per device, which is what the design strokes take
        on = SimpleNamespace(stroke=np.atleast_2d(needed["passive-on"].peak_stroke))
        return passive_case("viscous", structure, viscous_design_strokes(on))

    def factory(arg: str | None) -> ControlCase:
        if arg is not None:
            raise InputError(f"control {case}:{arg}: {case} takes no argument; write {case!r}")
        needs = ("passive-on",) if case == "viscous" else ()
        return ControlCase(case, case != "uncontrolled", needs, make)

    return factory


for _case in ("uncontrolled", "passive-off", "passive-on", "viscous"):
    register_control(_case, _passive(_case))
