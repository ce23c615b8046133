"""Controller interface of the closed-loop engine.

A controller turns the measurements of one control period into one command
per model device [Pa for the MFD]. The engine (:mod:`mfdopt.simulate.engine`)
holds each command over the period (sample and hold) and applies the device
limits itself (saturation to ``[0, actuation_max]`` and the rate limit), so a
controller may return any finite value.

Two kinds, both duck-typed by the engine (simulate never imports control):

* :class:`Controller` (protocol): a Python object with
  ``reset(n_devices, dt_control)`` and ``command(t, measurements)``; the
  engine calls ``command`` once per control period between calls of the
  compiled period Function.
* :class:`SymbolicController`: also provides
  ``build_law(n_devices, n_measurements, dt_control) -> (law, state0)`` with
  a CasADi Function ``law(y, c) -> (commands, c_next)``; the engine compiles
  it into the loop (many periods per call). Its ``command`` evaluates the same
  law numerically, so it works in either mode.

  Named inputs: a law whose inputs are named from
  :data:`~mfdopt.simulate.loop_law.LAW_INPUTS` (``y``, ``c``, ``g``, ``t``
  [s], ``u_applied`` [Pa, N or V]) gets them by name: the time at the start of
  the period and the actuation each device really has (after clipping, rate
  limit, computation delay and actuator lag). Outputs after ``c_next`` are
  internals the engine records (``force``, ``sliding``, ...). A Python
  controller gets the applied actuation when its ``command`` takes the
  keyword ``u_applied``.

  Gains as inputs: ``law`` may take a third input, the gains ``g``,
  ``law(y, c, g) -> (commands, c_next)``, with the controller's values given
  by ``gains()``. The engine then compiles the law once for any gain values
  (a gain sweep is one compilation) and can differentiate a response with
  respect to them (:mod:`mfdopt.simulate.gradients`). Two-input laws keep
  working (no gains).

Measurements arrive in the order of the engine's
:class:`mfdopt.simulate.sensors.Sensors` channels. A controller that needs a
history (ISDC's delay vectors, an observer's state) keeps it in its own state:
``c`` for a symbolic law (see :func:`shift_window`), or a
:class:`MeasurementHistory` for a Python controller. An SMC controller reads
the full or estimated state from the measurements, computes the required
forces and maps them to pressures with a clipped-optimal rule; none of that
needs engine changes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np

from mfdopt.errors import InputError
from mfdopt.simulate.loop_law import LAW_INPUTS, law_with_gains, normal_law  # the engine's own

__all__ = ["LAW_INPUTS", "Controller", "MeasurementHistory", "SymbolicController",
           "law_with_gains", "normal_law", "shift_window"]


@runtime_checkable
class Controller(Protocol):
    """What the engine needs from a controller.

    Attributes
    ----------
    name : str
        Label for results.
    passive : bool
        True when the commands do not depend on the measurements (used only
        to word divergence messages).
    """

    name: str
    passive: bool

    def reset(self, n_devices: int, dt_control: float) -> None:
        """Prepare a run with ``n_devices`` model devices and period ``dt_control`` [s]."""

    def command(self, t: float, measurements: np.ndarray) -> np.ndarray:
        """Commands (n_devices,) [Pa or N] at time ``t`` [s] from the measurements.

        May also take the keyword ``u_applied`` (n_devices,) [Pa, N or V]:
        the actuation the devices have at ``t``.
        """


class SymbolicController(ABC):
    """A controller written as a CasADi law, so the whole loop can be compiled.

    Subclasses implement :meth:`build_law`. The numeric :meth:`command` uses
    the same Function, so results do not depend on the engine's mode.
    """

    name = "symbolic"
    passive = False

    def __init__(self) -> None:
        self._n_devices = 0
        self._dt = 0.0
        self._law: ca.Function | None = None
        self._state: np.ndarray | None = None

    @abstractmethod
    def build_law(
        self, n_devices: int, n_measurements: int, dt_control: float
    ) -> tuple[ca.Function, np.ndarray]:
        """The law ``law(y, c) -> (commands, c_next)`` and its initial state ``c0``.

        Parameters
        ----------
        n_devices : int
            Number of commands to return.
        n_measurements : int
            Size of ``y``.
        dt_control : float [s]
            Control period.
        """

    def gains(self) -> np.ndarray:
        """Values of the third input of the law (empty for a two-input law)."""
        return np.zeros(0)

    def reset(self, n_devices: int, dt_control: float) -> None:
        """Forget the law and its state; they are rebuilt for the next measurement size."""
        self._n_devices = int(n_devices)
        self._dt = float(dt_control)
        self._law = None
        self._state = None

    def command(self, t: float, measurements: np.ndarray,
                u_applied: np.ndarray | None = None) -> np.ndarray:
        """Evaluate the law numerically and advance its state.

        Parameters
        ----------
        t : float [s]
            Time (the law's ``t`` input, if it has one).
        measurements : array (n_measurements,)
        u_applied : array (n_devices,) [Pa, N or V], optional
            Actuation the devices have at ``t`` (default 0); the law's
            ``u_applied`` input, if it has one.
        """
        y = np.asarray(measurements, dtype=float).ravel()
        if self._law is None:
            law, c0 = self.build_law(self._n_devices, y.size, self._dt)
            self._law = normal_law(law, self._n_devices)[0]
            self._state = np.asarray(c0, dtype=float).ravel()
        ua = np.zeros(self._n_devices) if u_applied is None else np.asarray(u_applied, float)
        u, c, _ = self._law(y, self._state, self.gains(), float(t), ua)
        self._state = np.asarray(c).ravel()
        return np.asarray(u).ravel()


def shift_window(c, y, depth: int):
    """Shift register of past measurements for a symbolic law.

    Parameters
    ----------
    c : casadi SX/MX (depth * ny,)
        Window, newest sample first.
    y : casadi SX/MX (ny,)
        New measurement.
    depth : int
        Number of samples kept.

    Returns
    -------
    casadi SX/MX (depth * ny,)
        ``[y; c[: (depth - 1) * ny]]``.
    """
    ny = y.size1()
    return ca.vertcat(y, c[: (depth - 1) * ny])


class MeasurementHistory:
    """Ring buffer of the last ``depth`` measurements for Python controllers.

    Parameters
    ----------
    depth : int
        Samples kept, >= 1.
    """

    def __init__(self, depth: int) -> None:
        if int(depth) < 1:
            raise InputError(f"history depth = {depth!r} must be >= 1")
        self.depth = int(depth)
        self._buf: np.ndarray | None = None
        self._count = 0

    def push(self, y: np.ndarray) -> None:
        """Add the newest sample."""
        y = np.asarray(y, dtype=float).ravel()
        if self._buf is None:
            self._buf = np.zeros((self.depth, y.size))
        self._buf = np.roll(self._buf, 1, axis=0)
        self._buf[0] = y
        self._count = min(self._count + 1, self.depth)

    def window(self) -> np.ndarray:
        """Samples held, newest first, shape (count, ny)."""
        if self._buf is None:
            return np.zeros((0, 0))
        return self._buf[: self._count].copy()

    def __len__(self) -> int:
        return self._count
