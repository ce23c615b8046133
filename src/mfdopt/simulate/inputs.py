"""The numbers of a closed-loop run that are inputs of the compiled engine, not constants.

:class:`EngineParameters` holds every number a sweep, a design iteration or a
gradient may change without a new graph or a new C compilation:

* ``theta``: the device parameters, one column per model device (model order,
  :data:`mfdopt.models.parameters.MODEL_PARAMS`) [SI];
* ``capacity``: a continuous capacity scale per model device [-]. The engine
  uses ``theta_eff = theta * s`` for the force levels and stiffnesses
  (:data:`CAPACITY_SCALED`: friction gains and levels, bristle stiffness and
  damping, viscous friction, stage-2/3 stiffnesses) and leaves the travels
  and rates unchanged (``vs``, ``d2``, ``d3``, ``gamma1``, ``gamma2``), as
  ``mfd-200kN`` is scaled from the prototype by force only. With that choice
  the bristle decay rate ``sigma0 |v| / g(v)`` is unchanged, so the device
  force for a given stroke history is exactly ``s`` times the unscaled one
  (up to the model's smoothing constants, which are absolute);
* ``actuation_max``: the largest command per model device [Pa or N];
* ``viscous_c``: the dashpot coefficient per block [N s/m] (structures of
  viscous blocks, :func:`mfdopt.simulate.structure.viscous_structure`);
* ``gains``: the controller's gains (third input of its law,
  :mod:`mfdopt.control.base`).

What stays compiled in defines the graph's shape: the building (masses,
stiffnesses, damping), the layout (stroke and location matrices), the device
models and their count, the step and the sensors.

A parameter is named by a string for gradients (:func:`parse_name`):
``"theta[j].NAME"``, ``"capacity[j]"``, ``"actuation_max[j]"``,
``"viscous_c[j]"``, ``"gains[i]"`` (``j`` 0-based model-device index, or
block index for ``viscous_c``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

import numpy as np

from mfdopt.errors import InputError
from mfdopt.models.parameters import DEVICE_MODEL_PARAMS
from mfdopt.simulate.structure import Structure

__all__ = ["CAPACITY_SCALED", "EngineParameters", "capacity_mask", "parse_name"]

#: parameters multiplied by the capacity scale (forces, stiffnesses, dampings); the
#: rest (travels ``d2``, ``d3``, Stribeck velocity ``vs``, Richards ``gamma1``,
#: ``gamma2``; for the MR damper the accumulator position ``x0``, the Bouc-Wen
#: shape ``gamma``, ``beta``, ``A``, ``n`` and the filter rate ``eta``) are unchanged
CAPACITY_SCALED = frozenset({
    "Cc_fwd", "Cc_bwd", "Cs_fwd", "Cs_bwd", "Fc0_fwd", "Fc0_bwd", "Fs0_fwd", "Fs0_bwd",
    "alpha_sigma0", "sigma0_0", "sigma1", "sigma2", "k2", "k3",
    "c0a", "c0b", "k0", "c1a", "c1b", "k1", "alpha_a", "alpha_b",
})


def capacity_mask(model: str) -> np.ndarray:
    """1 for the parameters of ``model`` that scale with capacity, 0 otherwise."""
    return np.array([1.0 if n in CAPACITY_SCALED else 0.0 for n in DEVICE_MODEL_PARAMS[model]])


@dataclass(frozen=True, eq=False)
class EngineParameters:
    """Inputs of the compiled engine for one run (see the module docstring).

    Attributes
    ----------
    theta : ndarray (np_max, n_model_devices) [SI]
        Parameter vector per model device (``structure.nonlinear`` order),
        model order, padded with 0 below a shorter model's size.
    capacity : ndarray (n_model_devices,) [-]
    actuation_max : ndarray (n_model_devices,) [Pa or N]
    viscous_c : ndarray (m,) [N s/m]
    gains : ndarray (n_gains,)
        Controller gains; empty for a law without gains.
    """

    theta: np.ndarray
    capacity: np.ndarray
    actuation_max: np.ndarray
    viscous_c: np.ndarray
    gains: np.ndarray

    @classmethod
    def nominal(cls, structure: Structure, gains=None) -> EngineParameters:
        """The structure's own numbers, capacity 1, the given gains (default none)."""
        st = structure
        mm = st.n_nonlinear
        npmax = max([g.theta.shape[0] for g in st.groups], default=0)
        th = np.zeros((npmax, mm))
        for g in st.groups:
            th[: g.theta.shape[0], g.index] = g.theta
        return cls(th, np.ones(mm), st.actuation_max.copy(), np.array(st.viscous_c),
                   np.zeros(0) if gains is None else np.asarray(gains, float).ravel())

    def with_value(self, name: str, value: float, structure: Structure) -> EngineParameters:
        """A copy with the parameter ``name`` (:func:`parse_name`) set to ``value``."""
        field, j, k = parse_name(name, structure, self)
        arr = np.array(getattr(self, field), dtype=float)
        if field == "theta":
            arr[k, j] = value
        else:
            arr[j] = value
        return replace(self, **{field: arr})

    def value(self, name: str, structure: Structure) -> float:
        """Current value of the parameter ``name``."""
        field, j, k = parse_name(name, structure, self)
        arr = getattr(self, field)
        return float(arr[k, j] if field == "theta" else arr[j])

    def check(self, structure: Structure) -> None:
        """Raise InputError when a size or a value does not fit ``structure``."""
        st = structure
        mm = st.n_nonlinear
        for name, a, size in (("capacity", self.capacity, mm),
                              ("actuation_max", self.actuation_max, mm),
                              ("viscous_c", self.viscous_c, st.m)):
            if np.asarray(a).size != size:
                raise InputError(f"engine parameters: {name} has {np.asarray(a).size} values "
                                 f"for {size}; give one per device")
            if not np.all(np.isfinite(a)) or np.any(np.asarray(a) < 0):
                raise InputError(f"engine parameters: {name} must be finite and >= 0")
        if np.any(np.asarray(self.viscous_c) > 0) and "viscous" not in st.kinds:
            raise InputError("engine parameters: viscous_c > 0 on a structure without viscous "
                             "blocks; build it with viscous_structure")
        if np.asarray(self.theta).shape[1:] != (mm,) and mm:
            raise InputError(f"engine parameters: theta must have {mm} columns")
        if not np.all(np.isfinite(self.theta)):
            raise InputError("engine parameters: theta has NaN or inf values")


_NAME = re.compile(r"^(theta|capacity|actuation_max|viscous_c|gains)\[(\d+)\](?:\.(\w+))?$")


def parse_name(name: str, structure: Structure, params: EngineParameters
               ) -> tuple[str, int, int]:
    """``(field, column, row)`` of a parameter name (see the module docstring).

    Raises
    ------
    InputError
        An unknown form, index or device-parameter name.
    """
    m = _NAME.match(name.strip())
    if m is None:
        raise InputError(f"parameter name {name!r}: use theta[j].NAME, capacity[j], "
                         "actuation_max[j], viscous_c[j] or gains[i]")
    field, j, sub = m.group(1), int(m.group(2)), m.group(3)
    size = {"theta": structure.n_nonlinear, "capacity": structure.n_nonlinear,
            "actuation_max": structure.n_nonlinear, "viscous_c": structure.m,
            "gains": np.asarray(params.gains).size}[field]
    if j >= size:
        raise InputError(f"parameter name {name!r}: index {j} out of range (size {size})")
    if field != "theta":
        if sub is not None:
            raise InputError(f"parameter name {name!r}: only theta takes a .NAME")
        return field, j, 0
    blk = int(structure.nonlinear[j])
    model = structure.params[blk].model
    names = DEVICE_MODEL_PARAMS[model]
    if sub not in names:
        raise InputError(f"parameter name {name!r}: {sub!r} is not a {model} parameter; "
                         f"use one of {', '.join(names)}")
    return field, j, names.index(sub)
