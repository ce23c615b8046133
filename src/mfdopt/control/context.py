"""What a controller is told about the plant when a run starts.

A controller designed from a model (clipped-optimal, sliding mode) needs the
structure's state space, where the devices act and what the sensors measure; a
data-driven one (MDC, VMDC, ISDC) needs only the sensor labels, the control
period and the device limits. Both receive the same :class:`ControllerContext`
at reset, built once per run by :func:`controller_context` from the structure
and the sensors the engine uses, so that a controller never reaches into the
engine's internals.

Sign conventions are the engine's (:mod:`mfdopt.simulate.structure`): the
state is ``s = [x; xd]`` (floor displacements and velocities relative to the
ground), ``sdot = A s + B (p + Lam_model F)`` with ``F`` the model-device
forces, strokes ``S_model @ x``; measurements
``y = Cy s + DyF F + Dyp p + Dyg ag`` (:func:`mfdopt.simulate.sensors.measurement_matrices`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mfdopt.simulate.sensors import Sensors, measurement_matrices
from mfdopt.simulate.structure import Structure

__all__ = ["ControllerContext", "controller_context"]


@dataclass(frozen=True, eq=False)
class ControllerContext:
    """Plant data handed to a controller at reset.

    Attributes
    ----------
    A : ndarray (2n, 2n) [1/s, 1/s^2]
        State matrix of the structure (building damping and dashpots included).
    B : ndarray (2n, n) [1/kg]
        Input matrix of the floor forces.
    E_ground : ndarray (2n,) [-]
        Input vector of the ground acceleration: ``sdot += E_ground ag``.
    Lam : ndarray (n, n_devices) [-]
        Floor forces of unit model-device forces (brace magnification included).
    S : ndarray (n_devices, n) [-]
        Device strokes of unit floor displacements.
    Cy, DyF, Dyp, Dyg : ndarray
        Measurement matrices, see the module docstring.
    sensor_labels : tuple of str
        Label of each measured channel, in channel order (e.g. ``"accel:3"``).
    dt_control : float [s]
        Control period.
    actuation_min, actuation_max : ndarray (n_devices,) [Pa or N]
        Command limits of each model device.
    rate_limit : ndarray (n_devices,) [Pa/s or N/s]
        Largest rate of change of each device's actuation (inf: none).
    params : tuple of ParameterSet
        Parameter set of each model device.
    heights : ndarray (n,) [m]
        Story heights (drift ratios).
    masses : ndarray (n,) [kg]
        Floor masses.
    """

    A: np.ndarray
    B: np.ndarray
    E_ground: np.ndarray
    Lam: np.ndarray
    S: np.ndarray
    Cy: np.ndarray
    DyF: np.ndarray
    Dyp: np.ndarray
    Dyg: np.ndarray
    sensor_labels: tuple[str, ...]
    dt_control: float
    actuation_min: np.ndarray
    actuation_max: np.ndarray
    rate_limit: np.ndarray
    params: tuple = field(repr=False)
    heights: np.ndarray = field(repr=False)
    masses: np.ndarray = field(repr=False)

    @property
    def n_floors(self) -> int:
        """Number of floors."""
        return int(self.A.shape[0] // 2)

    @property
    def n_devices(self) -> int:
        """Number of commanded (model) devices."""
        return int(self.S.shape[0])

    @property
    def n_measurements(self) -> int:
        """Number of measured channels."""
        return len(self.sensor_labels)


def controller_context(
    structure: Structure,
    sensors: Sensors,
    dt_control: float,
    rate_limit: float | np.ndarray = math.inf,
) -> ControllerContext:
    """Context of one run, from the engine's structure and sensors.

    Parameters
    ----------
    structure : Structure
    sensors : Sensors
        The channels the controller receives, in this order.
    dt_control : float [s]
        Control period.
    rate_limit : float or array (n_devices,) [Pa/s or N/s]
        Actuation rate limit of each device.

    Returns
    -------
    ControllerContext
    """
    st = structure
    n = st.n
    Cy, DyF, Dyp, Dyg = measurement_matrices(st, sensors)
    nl = np.asarray(st.nonlinear, dtype=int)
    e_ground = st.B @ (-(st.building.M @ st.iota))
    k = nl.size
    return ControllerContext(
        A=np.array(st.A, dtype=float),
        B=np.array(st.B, dtype=float),
        E_ground=np.asarray(e_ground, dtype=float).ravel(),
        Lam=np.array(st.lam_nl, dtype=float).reshape(n, k),
        S=np.array(st.S[nl], dtype=float).reshape(k, n),
        Cy=Cy,
        DyF=DyF,
        Dyp=Dyp,
        Dyg=Dyg,
        sensor_labels=tuple(sensors.labels(n, st.m)),
        dt_control=float(dt_control),
        actuation_min=np.zeros(k),
        actuation_max=np.array(st.actuation_max, dtype=float).reshape(k),
        rate_limit=np.broadcast_to(np.asarray(rate_limit, dtype=float), (k,)).copy(),
        params=tuple(st.params[j] for j in nl),
        heights=np.array(st.building.heights, dtype=float),
        masses=np.array(st.building.masses, dtype=float),
    )
