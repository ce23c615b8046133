"""Inputs of a symbolic control law for C export: roles, gains, initial values.

Part of :mod:`mfdopt.control.export` (which re-exports these names). A law's
inputs are taken by name and given a role (:func:`input_roles`): ``state``
(an input ``X`` with an output ``X_next``), ``constant`` (the gains input
``g``) or ``row`` (read from each line by the harness). :func:`gain_location`
finds the gains (the ``g`` input or the tail of the state),
:func:`describe_inputs` labels every entry, and :func:`evaluate_law` runs the
law over rows in Python exactly as the C harness does. Python controllers
(no ``build_law``) raise :class:`NotExportable` in one line.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mfdopt.errors import InputError

__all__ = [
    "GainLocation",
    "LawInput",
    "NotExportable",
    "describe_inputs",
    "evaluate_law",
    "gain_location",
    "input_roles",
    "printed_outputs",
    "python_controller_error",
    "symbolic_law",
]

#: why a Python controller cannot be exported (by controller name)
_WHY = {
    "mdc": "its delay-vector history and realiser are NumPy code",
    "vmdc": "its delay tau is re-chosen online from the mutual information of a sliding window",
    "isdc": (
        "its delay, dimension and gains adapt online by mutual information, false nearest "
        "neighbours on a k-d tree and an eigenvalue stability check"
    ),
}

#: what the named inputs mean [unit]
_KNOWN = {
    "y": ("measurements, in sensor channel order", ""),
    "t": ("time of the control period", "s"),
    "u_applied": ("actuation the devices really got (after clipping and rate limit)", "Pa or N"),
    "c": ("controller state", ""),
    "g": ("gains", ""),
}


class NotExportable(InputError):
    """The controller has no symbolic law to generate."""


def python_controller_error(name: str) -> NotExportable:
    """The one-line error for a Python controller ``name`` (``mdc``, ``vmdc``, ``isdc``, ...)."""
    kind = str(name).partition(":")[0].strip().lower()
    why = _WHY.get(kind, "its update is Python code")
    return NotExportable(
        f"control {name} cannot be exported to C: {kind} is a Python controller, not a "
        f"symbolic CasADi law ({why}); export clipped-optimal, smc:N or a passive case"
    )


@dataclass(frozen=True)
class GainLocation:
    """Where the gains enter the law.

    Attributes
    ----------
    input : int
        Index of the law input holding them.
    offset, size : int
        Their slice of that input.
    """

    input: int
    offset: int
    size: int


@dataclass(frozen=True)
class LawInput:
    """One input of an exported law.

    Attributes
    ----------
    name : str
    size : int
    role : {"row", "state", "constant"}
    next_output : int or None
        Output that feeds a ``state`` input at the next period.
    initial : ndarray or None
        First value of a ``state`` or ``constant`` input.
    labels : tuple of str
        One label per entry (sensor labels for ``y``).
    units : tuple of str
        One unit per entry ("" unknown or mixed).
    description : str
    """

    name: str
    size: int
    role: str
    next_output: int | None = None
    initial: np.ndarray | None = None
    labels: tuple = ()
    units: tuple = ()
    description: str = ""


def symbolic_law(controller, n_devices: int, n_measurements: int, dt_control: float):
    """The CasADi law of a symbolic controller and its initial state.

    Parameters
    ----------
    controller : SymbolicController
    n_devices, n_measurements : int
    dt_control : float [s]

    Returns
    -------
    law : casadi.Function
    c0 : ndarray

    Raises
    ------
    NotExportable
        A Python controller (no ``build_law``), with the reason in one line.
    """
    name = str(getattr(controller, "name", type(controller).__name__))
    if not callable(getattr(controller, "build_law", None)):
        raise python_controller_error(name)
    law, c0 = controller.build_law(int(n_devices), int(n_measurements), float(dt_control))
    for i in range(law.n_in()):
        if not law.sparsity_in(i).is_dense() or law.size2_in(i) != 1:
            raise NotExportable(
                f"law {law.name()}: input {law.name_in(i)!r} is not a dense column vector"
            )
    return law, np.asarray(c0, dtype=float).ravel()


def input_roles(law: ca.Function) -> list[tuple[str, int | None]]:
    """Role of each input (module docstring) and the output feeding a state input."""
    outs = {law.name_out(j): j for j in range(law.n_out())}
    roles = []
    for i in range(law.n_in()):
        nm = law.name_in(i)
        if f"{nm}_next" in outs:
            roles.append(("state", outs[f"{nm}_next"]))
        elif nm == "g":
            roles.append(("constant", None))
        else:
            roles.append(("row", None))
    return roles


def gain_location(law: ca.Function, c0: np.ndarray, controller) -> GainLocation | None:
    """Where the controller's gains enter ``law``: the ``g`` input, or the tail of the state.

    The tail is accepted only when ``c0`` ends with the design's gains
    (``controller.design.gains``) and the law passes that tail through
    unchanged (checked on one evaluation with random inputs).
    """
    names = [law.name_in(i) for i in range(law.n_in())]
    if "g" in names:
        i = names.index("g")
        return GainLocation(i, 0, int(law.numel_in(i))) if law.numel_in(i) else None
    design = getattr(controller, "design", None)
    g = np.asarray(getattr(design, "gains", np.zeros(0)), dtype=float).ravel()
    roles = input_roles(law)
    for i, (role, nxt) in enumerate(roles):
        n = int(law.numel_in(i))
        if role != "state" or g.size == 0 or g.size > n or n != c0.size:
            continue
        if not np.array_equal(c0[n - g.size :], g):
            continue
        rng = np.random.default_rng(0)
        args = [rng.standard_normal(int(law.numel_in(k))) for k in range(law.n_in())]
        args[i] = c0.copy()
        out = law.call(args)
        if np.array_equal(np.asarray(out[nxt]).ravel()[n - g.size :], g):
            return GainLocation(i, n - g.size, int(g.size))
    return None


def evaluate_law(
    law: ca.Function, inputs: list[LawInput], rows: np.ndarray, gains=None
) -> np.ndarray:
    """The law run over ``rows`` in Python, as the harness runs it in C.

    Parameters
    ----------
    law : casadi.Function
    inputs : list of LawInput
        From :func:`describe_inputs` (roles and initial values).
    rows : ndarray (K, n_row)
        The ``row`` inputs of each period, concatenated in input order.
    gains : array, optional
        Replace the gains (as ``harness --gains``): the entries labelled
        ``gain_1 ..`` by :func:`describe_inputs`.

    Returns
    -------
    ndarray (K, n_printed)
        The printed outputs (those not feeding a state), concatenated.
    """
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    vals = [None if x.role == "row" else np.array(x.initial, float) for x in inputs]
    if gains is not None:
        loc = _gain_loc(inputs)
        vals[loc.input][loc.offset : loc.offset + loc.size] = np.asarray(gains, float).ravel()
    printed = printed_outputs(law, inputs)
    out = []
    for r in rows:
        k = 0
        for i, x in enumerate(inputs):
            if x.role == "row":
                vals[i] = r[k : k + x.size]
                k += x.size
        res = law.call([ca.DM(v) for v in vals])
        out.append(np.concatenate([np.asarray(res[j]).ravel() for j in printed]))
        for i, x in enumerate(inputs):
            if x.role == "state":
                vals[i] = np.asarray(res[x.next_output]).ravel()
    return np.asarray(out)


def printed_outputs(law: ca.Function, inputs: list[LawInput]) -> list[int]:
    """Indices of the outputs the harness prints: those that do not feed a state input."""
    fed = {x.next_output for x in inputs if x.role == "state"}
    return [j for j in range(law.n_out()) if j not in fed]


def _gain_loc(inputs: list[LawInput]) -> GainLocation:
    for i, x in enumerate(inputs):
        for k, lab in enumerate(x.labels):
            if lab == "gain_1":
                size = sum(1 for q in x.labels if q.startswith("gain_"))
                return GainLocation(i, k, size)
    raise InputError("this law has no gains to replace")


def describe_inputs(
    law: ca.Function,
    c0: np.ndarray,
    gains: np.ndarray,
    gain_loc: GainLocation | None,
    sensor_labels,
    sensor_units,
    actuation_unit: str = "Pa",
) -> list[LawInput]:
    """:class:`LawInput` of every input of ``law`` (roles, initial values, labels, units).

    Parameters
    ----------
    law : casadi.Function
    c0 : ndarray
        Initial value of the state input (from ``build_law``).
    gains : array
        Values of a ``g`` input (the controller's ``gains()``; may be empty).
    gain_loc : GainLocation or None
        From :func:`gain_location`; its entries are labelled ``gain_1 ..``.
    sensor_labels, sensor_units : sequence of str
        One per measured channel, in channel order (the ``y`` input).
    actuation_unit : str
        Unit of ``u_applied`` and of the commands.

    Returns
    -------
    list of LawInput
    """
    out = []
    roles = input_roles(law)
    for i, (role, nxt) in enumerate(roles):
        nm, n = law.name_in(i), int(law.numel_in(i))
        desc, unit = _KNOWN.get(nm, ("", ""))
        labels = [f"{nm}_{k + 1}" for k in range(n)]
        units = [unit] * n
        init = None
        if nm == "y":
            if len(sensor_labels) != n:
                raise InputError(f"law input y has {n} entries for {len(sensor_labels)} sensors")
            labels, units = list(sensor_labels), list(sensor_units)
        elif nm == "u_applied":
            units = [actuation_unit] * n
            labels = [f"u_applied_{k + 1}" for k in range(n)]
        if role == "state":
            if c0.size != n:
                raise InputError(f"law input {nm}: {n} entries, initial state has {c0.size}")
            init = c0.copy()
        elif role == "constant":
            init = np.asarray(gains, float).ravel()
            if init.size != n:
                raise InputError(f"law input {nm}: {n} entries, {init.size} gains")
        if gain_loc is not None and gain_loc.input == i:
            for k in range(gain_loc.size):
                labels[gain_loc.offset + k] = f"gain_{k + 1}"
            if role == "state":
                desc = (
                    f"controller state: {gain_loc.offset} internal entries (observer state), "
                    f"then the {gain_loc.size} gains, passed through unchanged"
                )
        out.append(LawInput(nm, n, role, nxt, init, tuple(labels), tuple(units), desc))
    return out
