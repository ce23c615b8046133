"""Time histories of one closed-loop run (:class:`SimulationResult`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mfdopt.simulate.inputs import EngineParameters
from mfdopt.simulate.measures import ResponseMeasures
from mfdopt.simulate.structure import Structure

__all__ = ["STATUSES", "SimulationResult"]

#: what ``SimulationResult.status`` can be
STATUSES = {
    "ok": "the run reached its end",
    "diverged": "a story drift ratio exceeded EngineOptions.drift_ratio_limit",
    "nonfinite": "the state became NaN or infinite",
    "controller_error": "the controller returned a non-finite command",
}


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time histories of one closed-loop run (row = sample, ``time[0] = 0``).

    ``n`` floors, ``m`` device blocks (model devices and dashpots), ``K + 1``
    samples and ``J`` controller calls. A run that failed (``success`` False)
    holds the history up to the failure: every sample before it, and the
    first sample over the drift-ratio limit for ``status == "diverged"``
    (never a non-finite sample).

    Attributes
    ----------
    time : ndarray (K+1,) [s]
    displacement, velocity : ndarray (K+1, n) [m], [m/s]
        Floor motion relative to the ground.
    drift : ndarray (K+1, n) [m]
        Story drifts.
    acceleration : ndarray (K+1, n) [m/s^2]
        Absolute floor accelerations.
    device_force : ndarray (K+1, m) [N]
        Force of one device of each block (model devices and dashpots).
    stroke, stroke_rate : ndarray (K+1, m) [m], [m/s]
    actuation : ndarray (K+1, m) [Pa or N]
        Actuation the devices saw over the step ending at each sample (after
        saturation, rate limit, computation delay and actuator lag); 0 for
        dashpots.
    command_time : ndarray (J,) [s]
        Times of the controller calls.
    commands : ndarray (J, n_model_devices) [Pa or N]
        Commands as the controller returned them at each call (before the
        limits and the computation delay), one column per model device
        (``structure.nonlinear`` order).
    measurements : ndarray (J, n_channels)
        What the controller received at each call (units of the sensor channels).
    ground_accel : ndarray (K+1,) [m/s^2]
    floor_forces : ndarray (K+1, n) [N]
        External floor forces (without the ground term).
    structure : Structure
    dt : float [s]
        Integration sub-step.
    dt_control : float [s]
        Controller period.
    controller : str
        Controller name.
    compiled_loop : bool
        True when the controller law was compiled into the loop.
    compiled_c : bool
        True when the sub-step ran as compiled C (else the CasADi VM).
    wall_s : float [s]
        Wall time of the run (building the Functions included).
    status : str
        One of :data:`STATUSES`: "ok", "diverged", "nonfinite", "controller_error".
    message : str
        What happened; for a failure the time, story or device, the excitation
        and the likely cause.
    success : bool
        ``status == "ok"``.
    measures : ResponseMeasures or None
        Smooth and true maxima, RMS values and dissipated energies accumulated
        in the loop (:mod:`mfdopt.simulate.measures`); None when
        ``EngineOptions(measures=False)``. For a failed run they cover the
        samples up to the end of the last compiled call.
    parameters : EngineParameters or None
        The engine inputs of the run (:mod:`mfdopt.simulate.inputs`).
    controller_history : dict of str to ndarray, or None
        What the controller recorded per control period: its own
        ``history_arrays()`` (MDC, VMDC, ISDC: ``t`` [s], ``force`` [N],
        ``command``, ``applied``, ``tau`` [s], ``d``, ``gains``), or a symbolic
        law's internal outputs by name with ``t`` and ``command``
        (clipped-optimal: ``force`` [N]; SMC: ``force`` [N], ``sliding``
        [m/s]; see :mod:`mfdopt.simulate.loop_law`); None otherwise.
    """

    time: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray
    drift: np.ndarray
    acceleration: np.ndarray
    device_force: np.ndarray
    stroke: np.ndarray
    stroke_rate: np.ndarray
    actuation: np.ndarray
    command_time: np.ndarray
    commands: np.ndarray
    measurements: np.ndarray
    ground_accel: np.ndarray
    floor_forces: np.ndarray
    structure: Structure = field(repr=False)
    dt: float = 0.0
    dt_control: float = 0.0
    controller: str = ""
    compiled_loop: bool = False
    compiled_c: bool = False
    wall_s: float = 0.0
    status: str = "ok"
    message: str = ""
    success: bool = True
    measures: ResponseMeasures | None = None
    parameters: EngineParameters | None = field(default=None, repr=False)
    controller_history: dict[str, np.ndarray] | None = field(default=None, repr=False)

    @property
    def drift_ratio(self) -> np.ndarray:
        """Story drift over story height [-], (K+1, n)."""
        return self.drift / self.structure.building.heights[None, :]

    def columns(self) -> dict[str, np.ndarray]:
        """Flat named columns (SI units in the names) for tables and files."""
        out: dict[str, np.ndarray] = {"time_s": self.time}
        n, m = self.structure.n, self.structure.m
        for i in range(n):
            out[f"x{i + 1}_m"] = self.displacement[:, i]
        for i in range(n):
            out[f"drift{i + 1}_m"] = self.drift[:, i]
        for i in range(n):
            out[f"acc{i + 1}_m_s2"] = self.acceleration[:, i]
        for j in range(m):
            out[f"force{j + 1}_N"] = self.device_force[:, j]
        for j in range(m):
            out[f"stroke{j + 1}_m"] = self.stroke[:, j]
        for j in range(m):
            out[f"command{j + 1}_Pa"] = self.actuation[:, j]
        out["ground_accel_m_s2"] = self.ground_accel
        return out

