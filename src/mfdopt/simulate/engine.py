"""Closed-loop simulation engine: one fixed-step integrator for building plus devices.

The engine advances the state space of :mod:`mfdopt.simulate.structure` with
the device blocks of :mod:`mfdopt.simulate.device` in the loop and a
controller at its own rate. Everything numeric inside one control period is a
single CasADi Function built once per configuration and cached (key: the
structure's numbers, the step, the control period, the command limits, the
sensors and, for a symbolic controller, the controller law), then reused by
every run.

Integration scheme
------------------
Time step ``h`` [s] (the *sub-step*); ``N`` sub-steps make one control period
``dt_control = N h``.

1. **Building: exact discretisation.** Over a sub-step the floor forces
   ``g = p + Lambda_nl F`` are taken linear in time (first-order hold), and the
   linear building is advanced exactly:
   ``s[k+1] = Phi s[k] + G0 g[k] + G1 g[k+1]`` with ``Phi = expm(A h)`` and
   ``G0``, ``G1`` from one matrix exponential of the augmented system (Van
   Loan). No building mode, however stiff, limits ``h``: the discrete map is
   exact for any ``h``. The external part ``G0 p[k] + G1 p[k+1]`` is
   precomputed for the whole run with one matrix product.
2. **Devices: predictor-corrector coupling (P(EC)^c).** *Predict* the state
   with the device forces held at ``F[k]``; *evaluate* every device's step in
   velocity mode (:func:`mfdopt.simulate.device.build_step`: the step detects
   a stroke reversal against the latched direction, splits the step at the
   zero crossing and latches there) from the stroke and stroke velocity at
   ``k`` and the predicted ones at ``k+1``; *correct* the building with the
   trapezoid of ``F[k]`` and the new force. ``correctors`` > 1 repeats E and
   C; ``final_eval`` adds one more evaluation at the corrected state (PECE).
   The device state and force of the last evaluation are kept. Only the
   strokes enter the device step, so the predictor and corrector work on
   the ``m`` strokes through precomputed ``m x m`` matrices, not on the
   whole state.
3. **Stiff device dynamics.** The bristle equation (rates of 10^3-10^5 1/s)
   is integrated inside the device step with the exponential step of
   :mod:`mfdopt.simulate.device`, exact for constant velocity and stable for
   any step; the stage-2/3 springs and the anchor-pin blends are algebraic
   in the stroke; the building is exact. None of them limits the step. What
   the step must resolve is the vibration the stiff device branches cause in
   the building (stick, stage 3 on the anchor pin): a frequency of the order
   of ``omega_dev`` (:meth:`Structure.device_stiffness_rate`, 52 rad/s for
   the tall building, 119 rad/s for the laboratory model of the tests). The
   coupling stays bounded even at ``h * omega_dev`` = 3 (the friction caps
   the force), but the acceleration history is only right for
   ``h * omega_dev`` of about 0.1, the default
   (:data:`ACCURACY_STEP`): peak drift and peak acceleration then match the
   Radau reference within 0.4% (tests/test_engine.py; 10 ms steps on the
   tall building keep the peak drift within 2% but not the acceleration
   history). The default step therefore follows the devices, not the
   bristle and not the building.
4. **Commands.** Each sub-step clips the held command to
   ``[0, actuation_max]`` and moves the applied actuation towards it by at
   most ``rate_limit * h`` [Pa/s * s]; the device step uses the actuation at
   the end of the sub-step.
5. **Controller.** At the start of each control period the sensors
   (:mod:`mfdopt.simulate.sensors`) are read from the state, the device
   forces and the loads, with noise and dropout drawn up front; the
   controller returns one command per model device, held over the period
   (sample and hold). A *symbolic* controller (an object with
   ``build_law(n_devices, n_measurements, dt_control) -> (law, state0)`` where
   ``law(y, c) -> (commands, c_next)`` is a CasADi Function) is compiled into
   the loop: chunks of many control periods run as one ``mapaccum`` call. A
   Python controller (``reset(n_devices, dt_control)``,
   ``command(t, y) -> commands``) is called once per period between calls of
   the compiled period Function. Controller state (e.g. a history window of
   past measurements) lives in the controller, never in the engine.
6. **Compilation.** Large configurations are compiled to C once and cached
   on disk (``$MFDOPT_CACHE`` or ``~/.cache/mfdopt``) when a C compiler is
   found (``EngineOptions.jit``); otherwise CasADi's virtual machine runs the
   same Functions. Chunks are called through CasADi ``FunctionBuffer``s on
   the engine's own numpy arrays (no element-wise conversion).

Divergence: after each chunk the recorded states are checked; a non-finite
value or a story drift ratio above ``EngineOptions.drift_ratio_limit`` stops
the run with a :class:`~mfdopt.errors.SolverError` naming the time and the
likely cause.

The scipy reference of the same model, :func:`reference_response`, uses the
model's own CasADi expressions in the right-hand side and handles reversals
as events; it is what the accuracy test and ``bench/simulation.py`` compare
against.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.linalg

from mfdopt.errors import InputError, SolverError
from mfdopt.models.building import modal_analysis
from mfdopt.models.friction import DeviceModel
from mfdopt.simulate.device import build_initial_state, build_step
from mfdopt.simulate.sensors import Sensors, measurement_matrices
from mfdopt.simulate.structure import Structure

__all__ = [
    "Engine",
    "EngineOptions",
    "Excitation",
    "SimulationResult",
    "discretize",
    "reference_response",
    "simulate",
]


# ---------------------------------------------------------------------------
# inputs and options
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Excitation:
    """Loads of one hazard, sampled in time (linear between samples).

    Attributes
    ----------
    time : ndarray (nt,) [s]
        Strictly increasing sample times, starting at 0.
    floor_forces : ndarray (nt, n) [N], optional
        External force on each floor (wind, blast).
    ground_accel : ndarray (nt,) [m/s^2], optional
        Ground acceleration (earthquake).
    name : str
        Label for reports.
    """

    time: np.ndarray
    floor_forces: np.ndarray | None = None
    ground_accel: np.ndarray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        t = np.asarray(self.time, dtype=float).ravel()
        if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError(
                f"excitation {self.name!r}: time must hold >= 2 finite, increasing samples [s]"
            )
        if abs(t[0]) > 1e-12:
            raise InputError(f"excitation {self.name!r}: time must start at 0 s, not {t[0]:g} s")
        object.__setattr__(self, "time", t)
        if self.floor_forces is None and self.ground_accel is None:
            raise InputError(f"excitation {self.name!r}: give floor_forces or ground_accel")
        if self.floor_forces is not None:
            f = np.asarray(self.floor_forces, dtype=float)
            if f.ndim != 2 or f.shape[0] != t.size:
                raise InputError(
                    f"excitation {self.name!r}: floor_forces must be (nt, n) with nt = {t.size}"
                )
            if not np.all(np.isfinite(f)):
                raise InputError(f"excitation {self.name!r}: floor_forces has NaN or inf values")
            object.__setattr__(self, "floor_forces", f)
        if self.ground_accel is not None:
            a = np.asarray(self.ground_accel, dtype=float).ravel()
            if a.size != t.size:
                raise InputError(
                    f"excitation {self.name!r}: ground_accel has {a.size} samples, time {t.size}"
                )
            if not np.all(np.isfinite(a)):
                raise InputError(f"excitation {self.name!r}: ground_accel has NaN or inf values")
            object.__setattr__(self, "ground_accel", a)

    @classmethod
    def ground(cls, dt: float, accel, name: str = "ground motion") -> Excitation:
        """Ground acceleration [m/s^2] sampled every ``dt`` [s]."""
        a = np.asarray(accel, dtype=float).ravel()
        return cls(np.arange(a.size) * float(dt), ground_accel=a, name=name)

    @classmethod
    def forces(cls, dt: float, forces, name: str = "floor forces") -> Excitation:
        """Floor forces (nt, n) [N] sampled every ``dt`` [s]."""
        f = np.asarray(forces, dtype=float)
        return cls(np.arange(f.shape[0]) * float(dt), floor_forces=f, name=name)

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        return float(self.time[-1])

    @property
    def dt(self) -> float:
        """Smallest sample interval [s]."""
        return float(np.min(np.diff(self.time)))

    def sample(self, t: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Floor forces (len(t), n) [N] and ground acceleration [m/s^2] at ``t``; 0 past the end."""
        t = np.asarray(t, dtype=float)
        ff = np.zeros((t.size, n))
        if self.floor_forces is not None:
            if self.floor_forces.shape[1] != n:
                raise InputError(
                    f"excitation {self.name!r}: floor_forces has {self.floor_forces.shape[1]} "
                    f"columns for a {n}-story building"
                )
            for i in range(n):
                ff[:, i] = np.interp(t, self.time, self.floor_forces[:, i], right=0.0)
        ag = np.zeros(t.size)
        if self.ground_accel is not None:
            ag = np.interp(t, self.time, self.ground_accel, right=0.0)
        return ff, ag


@dataclass(frozen=True)
class EngineOptions:
    """Options of the closed-loop engine.

    Parameters
    ----------
    dt : float [s], optional
        Integration sub-step. Default: the smallest of 10 ms, ``T1 / 50`` and
        ``ACCURACY_STEP / omega_dev`` (see the module docstring), rounded down
        so that a whole number of sub-steps fills the control period. Loads
        sampled finer than the step are integrated exactly over their samples.
    dt_control : float [s], optional
        Controller period, a whole multiple of ``dt`` (rounded to the nearest).
        Default: 10 ms, or ``dt`` if that is larger.
    correctors : int
        Corrector passes of the device coupling (1 = P-E-C).
    final_eval : bool
        Evaluate the devices once more at the corrected state (PECE): about
        4 times smaller acceleration-history error at the same step, for twice
        the device work (P-E-C at half the step costs the same).
    rate_limit : float [Pa/s]
        Largest rate of change of the applied actuation; ``inf`` for none.
    drift_ratio_limit : float [-]
        A story drift ratio above this counts as divergence.
    jit : bool or "auto"
        Compile the sub-step to C (needs a C compiler): "auto" does it for
        large runs when a compiler is found.
    chunk : int, optional
        Control periods per compiled call (progress and divergence checks
        happen between calls). Default: blocks of 100, the rest by 10 and 1.
    progress : bool
        Print a percent line on stderr.
    """

    dt: float | None = None
    dt_control: float | None = None
    correctors: int = 1
    final_eval: bool = False
    rate_limit: float = math.inf
    drift_ratio_limit: float = 0.5
    jit: bool | str = "auto"
    chunk: int | None = None
    progress: bool = False

    def __post_init__(self) -> None:
        if self.dt is not None and not (np.isfinite(self.dt) and self.dt > 0):
            raise InputError(f"engine dt = {self.dt!r} s must be > 0")
        if self.dt_control is not None and not (
            np.isfinite(self.dt_control) and self.dt_control > 0
        ):
            raise InputError(f"engine dt_control = {self.dt_control!r} s must be > 0")
        if not (isinstance(self.correctors, int) and 1 <= self.correctors <= 5):
            raise InputError(f"engine correctors = {self.correctors!r} must be an integer 1..5")
        if not self.rate_limit > 0:
            raise InputError(f"engine rate_limit = {self.rate_limit!r} Pa/s must be > 0")
        if not self.drift_ratio_limit > 0:
            raise InputError("engine drift_ratio_limit must be > 0")
        if self.jit not in (True, False, "auto"):
            raise InputError("engine jit must be True, False or 'auto'")


# ---------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time histories of one closed-loop run (row = sample, ``time[0] = 0``).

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
        Applied actuation (after saturation and rate limit); 0 for dashpots.
    command_time : ndarray (J,) [s]
        Times of the controller calls.
    commands : ndarray (J, m_nl) [Pa or N]
        Commands as the controller returned them (before the limits).
    measurements : ndarray (J, ny)
        What the controller received at each call.
    ground_accel : ndarray (K+1,) [m/s^2]
    floor_forces : ndarray (K+1, n) [N]
        External floor forces (without the ground term).
    structure : Structure
    dt, dt_control : float [s]
    controller : str
        Controller name.
    compiled_loop : bool
        True when the controller law was compiled into the loop.
    compiled_c : bool
        True when the sub-step ran as compiled C (else the CasADi VM).
    wall_s : float [s]
        Wall time of the run (building the Functions included).
    status, message : str
    success : bool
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


# ---------------------------------------------------------------------------
# discretisation and compiled Functions
# ---------------------------------------------------------------------------


def discretize(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """Exact first-order-hold discretisation of ``sdot = A s + B g``.

    Parameters
    ----------
    A : ndarray (N, N)
    B : ndarray (N, q)
    h : float [s]

    Returns
    -------
    Phi, G0, G1 : ndarray
        ``s[k+1] = Phi s[k] + G0 g[k] + G1 g[k+1]`` for ``g`` linear over the step.
    """
    N, q = B.shape
    Z = np.zeros((N + 2 * q, N + 2 * q))
    Z[:N, :N] = A * h
    Z[:N, N : N + q] = B * h
    Z[N : N + q, N + q :] = np.eye(q)
    E = scipy.linalg.expm(Z)
    Phi = E[:N, :N]
    E12 = E[:N, N : N + q]
    E13 = E[:N, N + q :]
    return Phi, E12 - E13, E13


_CACHE: dict[tuple, object] = {}

#: default step is ``ACCURACY_STEP / omega_dev``: 0.1 keeps peak drifts and
#: accelerations within about 0.5% of the scipy reference (tests/test_engine.py)
ACCURACY_STEP = 0.1

#: jit="auto" compiles a configuration when instructions x steps exceed this (~1 s of VM)
JIT_THRESHOLD = 3e8


def _cache_dir() -> Path:
    base = os.environ.get("MFDOPT_CACHE")
    d = Path(base) if base else Path.home() / ".cache" / "mfdopt"
    return d / f"casadi-{ca.__version__}"


def _compiler() -> str | None:
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def compile_function(f: ca.Function, flags: tuple[str, ...] = ("-O1",)) -> ca.Function:
    """C-compiled copy of a CasADi Function, cached on disk by content.

    Parameters
    ----------
    f : casadi.Function
        Any codegen-able Function.
    flags : tuple of str
        Compiler flags (-O1: as fast as -O2/-O3 on these straight-line
        Functions, and several times quicker to compile).

    Returns
    -------
    casadi.Function
        ``casadi.external`` of the shared library; ``f`` itself when no
        compiler is available or compilation fails (the VM then runs it).
    """
    cc = _compiler()
    if cc is None:
        return f
    key = hashlib.sha1((f.serialize() + " ".join(flags)).encode()).hexdigest()[:20]
    d = _cache_dir()
    name = f"{f.name()}_{key}"
    so = d / f"{name}.so"
    try:
        if not so.exists():
            d.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=d) as tmp:
                cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
                cg.add(f)
                cg.generate(tmp + os.sep)
                tmp_so = Path(tmp) / f"{name}.so"
                src = str(Path(tmp) / f"{name}.c")
                subprocess.run(
                    [cc, *flags, "-shared", "-fPIC", "-o", str(tmp_so), src, "-lm"],
                    check=True, capture_output=True, timeout=600,
                )
                os.replace(tmp_so, so)
        return ca.external(f.name(), str(so))
    except (OSError, subprocess.SubprocessError, RuntimeError):
        return f


def _group_steps(structure: Structure) -> list[tuple[ca.Function, ca.Function, DeviceModel]]:
    out = []
    for g in structure.groups:
        key = ("step", g.model)
        if key not in _CACHE:
            model = DeviceModel(g.model)
            _CACHE[key] = (build_step(model, "velocity"), build_initial_state(model), model)
        out.append(_CACHE[key])
    return out


@dataclass(frozen=True, eq=False)
class _Config:
    """Compiled Functions of one configuration."""

    h: float
    n_sub: int
    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    substep: ca.Function
    period: ca.Function
    measure0: ca.Function
    n_x: int
    n_rec: int
    ny: int
    n_nl: int
    jit: bool


def _substep_function(st: Structure, h: float, correctors: int, rate_limit: float,
                      final_eval: bool = True):
    """``sub(X, e, cmd) -> (X_next, rec)`` for one sub-step (SX, common subexpressions merged)."""
    n, mm = st.n, st.n_nonlinear
    N = 2 * n
    A, B = st.A, st.B
    Phi, G0, G1 = discretize(A, B, h)
    steps = _group_steps(st)
    ns = [s[2].nz + s[2].nlatch for s in steps]
    nd = sum(ns[gi] * g.index.size for gi, g in enumerate(st.groups))
    s = ca.SX.sym("s", N)
    D = ca.SX.sym("D", nd)
    F = ca.SX.sym("F", mm)
    u = ca.SX.sym("u", mm)
    e = ca.SX.sym("e", N)
    cmd = ca.SX.sym("cmd", mm)
    X = ca.vertcat(s, D, F, u)

    def mat(a):
        return ca.DM(ca.sparsify(ca.DM(a)))

    if mm == 0:
        s1 = ca.mtimes(mat(Phi), s) + e
        Xn = s1
        rec = s1
    else:
        Lam = st.lam_nl
        Snl = st.S[st.nonlinear]
        umax = ca.DM(st.actuation_max)
        cmd_c = ca.fmin(ca.fmax(cmd, 0), umax)
        if math.isinf(rate_limit):
            u1 = cmd_c
        else:
            du = rate_limit * h
            u1 = u + ca.fmin(ca.fmax(cmd_c - u, -du), du)
        base = ca.mtimes(mat(Phi), s) + e + ca.mtimes(mat(G0 @ Lam), F)
        G1L = G1 @ Lam
        Sx = mat(Snl)
        x0 = ca.mtimes(Sx, s[:n])
        v0 = ca.mtimes(Sx, s[n:])
        xb = ca.mtimes(Sx, base[:n])
        vb = ca.mtimes(Sx, base[n:])
        Kx = mat(Snl @ G1L[:n])
        Kv = mat(Snl @ G1L[n:])

        def evaluate(x1, v1):
            d_next = []
            f_next = [None] * mm
            off = 0
            for gi, g in enumerate(st.groups):
                step = steps[gi][0]
                k = ns[gi]
                for c, j in enumerate(g.index):
                    dj = D[off : off + k]
                    off += k
                    inp = ca.vertcat(x0[j], x1[j], v0[j], v1[j], u1[j], 0, 0, 0, h)
                    dn, out = step(dj, inp, ca.DM(g.theta[:, c]))
                    d_next.append(dn)
                    f_next[j] = out[0]
            return ca.vertcat(*d_next), ca.vertcat(*f_next)

        # P(EC)^c E: predict with the forces held, evaluate and correct c times,
        # then evaluate once more at the final state so that the device state (its
        # latched direction above all) is the one of the building's own strokes
        fk = F
        for _ in range(correctors):
            Dn, fk = evaluate(xb + ca.mtimes(Kx, fk), vb + ca.mtimes(Kv, fk))
        s1 = base + ca.mtimes(mat(G1L), fk)
        if final_eval:
            Dn, fk = evaluate(ca.mtimes(Sx, s1[:n]), ca.mtimes(Sx, s1[n:]))
        Xn = ca.vertcat(s1, Dn, fk, u1)
        rec = ca.vertcat(s1, fk, u1)
    outs = ca.cse(ca.vertcat(Xn, rec))
    nx = X.size1()
    sub = ca.Function("mfdopt_substep", [X, e, cmd], [outs[:nx], outs[nx:]],
                      ["X", "e", "cmd"], ["X_next", "rec"])
    return sub, Phi, G0, G1, nd


def _measure_function(st: Structure, sensors: Sensors, nd: int):
    """``meas(X, p, ag, y_last, noise, drop) -> y`` (SX)."""
    Cy, DyF, Dyp, Dyg = measurement_matrices(st, sensors)
    ny = Cy.shape[0]
    n, mm = st.n, st.n_nonlinear
    X = ca.SX.sym("X", 2 * n + nd + 2 * mm)
    p = ca.SX.sym("p", n)
    ag = ca.SX.sym("ag")
    y_last = ca.SX.sym("y_last", ny)
    noise = ca.SX.sym("noise", ny)
    drop = ca.SX.sym("drop", ny)
    s = X[: 2 * n]
    F = X[2 * n + nd : 2 * n + nd + mm]
    y = ca.mtimes(ca.DM(Cy), s) + ca.mtimes(ca.DM(Dyp), p) + ca.DM(Dyg) * ag
    if mm:
        y = y + ca.mtimes(ca.DM(DyF), F)
    y = drop * y_last + (1 - drop) * (y + noise)
    f = ca.Function("mfdopt_measure", [X, p, ag, y_last, noise, drop], [y])
    return f, ny


def _config(st: Structure, h: float, n_sub: int, opts: EngineOptions, sensors: Sensors,
            n_steps: int) -> _Config:
    key = ("config", st.key, round(h, 15), n_sub, opts.correctors, opts.final_eval,
           opts.rate_limit,
           sensors.channels, bool(opts.jit) if opts.jit != "auto" else "auto")
    cached = _CACHE.get(key)
    if cached is not None:
        # "auto": a configuration first run briefly in the VM is compiled when a long run
        # comes (the VM costs about 3 ns per instruction and step)
        if cached.jit or opts.jit != "auto" or _compiler() is None:
            return cached
        if cached.substep.n_instructions() * n_steps <= JIT_THRESHOLD:
            return cached
    sub, Phi, G0, G1, nd = _substep_function(st, h, opts.correctors, opts.rate_limit,
                                             opts.final_eval)
    use_jit = opts.jit is True or (
        opts.jit == "auto" and sub.n_instructions() * n_steps > JIT_THRESHOLD
        and _compiler() is not None
    )
    if use_jit:
        sub = compile_function(sub)
    meas, ny = _measure_function(st, sensors, nd)
    nx = sub.size1_in(0)
    n_rec = sub.size1_out(1)
    # one control period: N sub-steps with the command held, then the sensors
    acc = sub.mapaccum("mfdopt_period_acc", n_sub)
    X = ca.MX.sym("X", nx)
    E = ca.MX.sym("E", 2 * st.n, n_sub)
    cmd = ca.MX.sym("cmd", st.n_nonlinear)
    p_end = ca.MX.sym("p_end", st.n)
    ag_end = ca.MX.sym("ag_end")
    y_last = ca.MX.sym("y_last", ny)
    noise = ca.MX.sym("noise", ny)
    drop = ca.MX.sym("drop", ny)
    Xs, R = acc(X, E, ca.repmat(cmd, 1, n_sub))
    X_end = Xs[:, -1]
    y = meas(X_end, p_end, ag_end, y_last, noise, drop)
    period = ca.Function(
        "mfdopt_period",
        [X, E, cmd, p_end, ag_end, y_last, noise, drop],
        [X_end, y, R],
        ["X", "E", "cmd", "p_end", "ag_end", "y_last", "noise", "drop"],
        ["X_end", "y", "rec"],
    )
    cfg = _Config(h, n_sub, Phi, G0, G1, sub, period, meas, nx, n_rec, ny, st.n_nonlinear, use_jit)
    _CACHE[key] = cfg
    return cfg


def _law_chunk(cfg: _Config, law: ca.Function, law_key: str, nc: int,
               n_periods: int) -> ca.Function:
    """``n_periods`` control periods with the symbolic law in the loop, one Function."""
    key = ("chunk", id(cfg), law_key, n_periods)
    if key in _CACHE:
        return _CACHE[key]
    nx, ny, mm = cfg.n_x, cfg.ny, cfg.n_nl
    n2 = cfg.Phi.shape[0]
    X = ca.MX.sym("X", nx)
    y = ca.MX.sym("y", ny)
    c = ca.MX.sym("c", nc)
    E = ca.MX.sym("E", n2, cfg.n_sub)
    p_end = ca.MX.sym("p_end", n2 // 2)
    ag_end = ca.MX.sym("ag_end")
    noise = ca.MX.sym("noise", ny)
    drop = ca.MX.sym("drop", ny)
    cmd, c1 = law(y, c)
    if cmd.size1() != mm:
        raise InputError(f"controller law returns {cmd.size1()} commands for {mm} devices")
    X1, y1, rec = cfg.period(X, E, cmd, p_end, ag_end, y, noise, drop)
    step = ca.Function(
        "mfdopt_ctrl_step",
        [X, y, c, E, p_end, ag_end, noise, drop],
        [X1, y1, c1, rec, cmd],
    )
    acc = step.mapaccum("mfdopt_ctrl_acc", n_periods, 3)
    Ej = ca.MX.sym("E", n2, cfg.n_sub * n_periods)
    Pj = ca.MX.sym("P", n2 // 2, n_periods)
    Aj = ca.MX.sym("AG", 1, n_periods)
    Nj = ca.MX.sym("N", ny, n_periods)
    Dj = ca.MX.sym("D", ny, n_periods)
    Xs, ys, cs, R, U = acc(X, y, c, Ej, Pj, Aj, Nj, Dj)
    # only the final state leaves the Function: converting every period's state to
    # numpy would cost more than computing it
    f = ca.Function(
        "mfdopt_ctrl_chunk",
        [X, y, c, Ej, Pj, Aj, Nj, Dj],
        [Xs[:, -1], ys, cs[:, -1], R, U],
    )
    _CACHE[key] = f
    return f


_BUFFERS: dict[int, tuple] = {}


def _flat(a: np.ndarray) -> np.ndarray:
    """1-D column-major view (or copy) of an array, as CasADi buffers read it."""
    return np.asarray(a, dtype=float).reshape(-1, order="F")


def _call(f: ca.Function, ins: list, outs: list) -> None:
    """Evaluate ``f`` on caller-owned arrays through a reusable FunctionBuffer.

    Numpy <-> DM conversion costs about 50 ns per double, more than the
    compiled step itself for long chunks; the buffer reads and writes the
    arrays in place. ``outs`` must be 1-D views into the destination arrays.
    """
    key = id(f)
    if key not in _BUFFERS:
        dense = all(f.nnz_in(i) == f.numel_in(i) for i in range(f.n_in())) and all(
            f.nnz_out(i) == f.numel_out(i) for i in range(f.n_out())
        )
        _BUFFERS[key] = (f, *f.buffer()) if dense else (f, None, None)
    _, fb, ev = _BUFFERS[key]
    if fb is None:
        res = f(*[np.reshape(a, f.size_in(i), order="F") for i, a in enumerate(ins)])
        res = res if isinstance(res, (list, tuple)) else [res]
        for o, r in zip(outs, res, strict=True):
            o[:] = _flat(np.asarray(ca.densify(r)))
        return
    # CasADi buffers need contiguous memory: copy strided inputs, and write
    # strided outputs through a contiguous scratch array copied back after
    keep = []
    for i, a in enumerate(ins):
        if a.size:
            c = np.ascontiguousarray(a, dtype=float)
            keep.append(c)
            fb.set_arg(i, memoryview(c))
    back = []
    for i, a in enumerate(outs):
        if a.size:
            c = a if a.flags.c_contiguous else np.empty(a.shape)
            if c is not a:
                back.append((a, c))
            fb.set_res(i, memoryview(c))
    ev()
    for a, c in back:
        a[...] = c
    if fb.ret() != 0:
        raise SolverError(f"evaluation of {f.name()} failed (return code {fb.ret()})")


def _chunk_sizes(n_ctrl: int, chunk: int | None) -> list[int]:
    """Control periods per compiled call: blocks of 100, the rest by 10 and by 1.

    Fixed sizes mean the chunk Functions are reused across run lengths; powers
    of ten match the base-10 tower CasADi builds for ``mapaccum`` (a block of
    512 evaluates about 1.5 times slower than one of 100).
    """
    if chunk is not None:
        sizes = [chunk] * (n_ctrl // chunk)
        if n_ctrl % chunk:
            sizes.append(n_ctrl % chunk)
        return sizes
    sizes = [100] * (n_ctrl // 100)
    rest = n_ctrl % 100
    return sizes + [10] * (rest // 10) + [1] * (rest % 10)


# ---------------------------------------------------------------------------
# the engine
# ---------------------------------------------------------------------------


def _is_symbolic(controller) -> bool:
    return controller is not None and callable(getattr(controller, "build_law", None))


class Engine:
    """Closed-loop simulator of one structure; Functions are built once and cached.

    Parameters
    ----------
    structure : Structure
        Building and devices (:func:`mfdopt.simulate.structure.build_structure`).
    options : EngineOptions, optional
    sensors : Sensors, optional
        Measured channels; default the full state ``[x; xd]``.
    """

    def __init__(
        self,
        structure: Structure,
        options: EngineOptions | None = None,
        sensors: Sensors | None = None,
    ) -> None:
        self.structure = structure
        self.options = options or EngineOptions()
        self.sensors = sensors or Sensors()
        self._modal = modal_analysis(structure.building)

    # -- step selection ------------------------------------------------------
    def step_sizes(self) -> tuple[float, int]:
        """Sub-step ``h`` [s] and sub-steps per control period ``N``.

        Default ``h``: the smallest of 10 ms, ``T1 / 50`` and
        ``0.1 / omega_dev`` (see the module docstring), shrunk so that a whole
        number of sub-steps fills the control period.
        """
        o = self.options
        T1 = float(self._modal.periods[0])
        if o.dt is not None:
            h = float(o.dt)
        else:
            cands = [0.01, T1 / 50.0]
            w = self.structure.device_stiffness_rate()
            if w > 0:
                cands.append(ACCURACY_STEP / w)
            h = min(cands)
        dtc = o.dt_control if o.dt_control is not None else max(0.01, h)
        if o.dt is None:
            n_sub = max(1, int(math.ceil(dtc / h - 1e-9)))
            h = dtc / n_sub
        else:
            n_sub = max(1, int(round(dtc / h)))
        return h, n_sub

    def load_increments(self, excitation: Excitation, h: float, K: int, G0, G1, Phi):
        """Floor loads on the step grid and their exact contribution to each step.

        Returns ``(p, ff, ag, E)``: ``p`` (K+1, n) [N] external floor forces
        (ground term included), ``ff`` (K+1, n) [N], ``ag`` (K+1,) [m/s^2] at
        the step times and ``E`` (2n, K) with ``E[:, k] = G0 p[k] + G1 p[k+1]``.
        When the excitation is sampled finer than ``h`` (a blast pulse) the
        contribution of each step is integrated exactly over the finer samples
        (first-order hold between them), so short pulses keep their impulse.
        """
        st = self.structure
        n = st.n
        t = np.arange(K + 1) * h
        ff, ag = excitation.sample(t, n)
        p = st.floor_load(ff, ag, K + 1)
        r = int(math.ceil(h / excitation.dt - 1e-9))
        if r <= 1:
            return p, ff, ag, G0 @ p[:-1].T + G1 @ p[1:].T
        hf = h / r
        Phi_f, G0_f, G1_f = discretize(st.A, st.B, hf)
        E = np.zeros((2 * n, K))
        tf0 = t[:-1]
        ff_prev, ag_prev = excitation.sample(tf0, n)
        p_prev = st.floor_load(ff_prev, ag_prev, K)
        for i in range(1, r + 1):
            ff_i, ag_i = excitation.sample(tf0 + i * hf, n)
            p_i = st.floor_load(ff_i, ag_i, K)
            E = Phi_f @ E + G0_f @ p_prev.T + G1_f @ p_i.T
            p_prev = p_i
        return p, ff, ag, E

    # -- run -----------------------------------------------------------------
    def run(
        self,
        excitation: Excitation,
        controller=None,
        *,
        duration: float | None = None,
        initial_state: np.ndarray | None = None,
    ) -> SimulationResult:
        """Simulate the structure under ``excitation`` with ``controller`` in the loop.

        Parameters
        ----------
        excitation : Excitation
        controller : object, optional
            A Python controller (``reset``, ``command``) or a symbolic one
            (``build_law``), see :mod:`mfdopt.control.base`. None: every device
            at zero actuation.
        duration : float [s], optional
            Length of the run; default the excitation's. Loads are zero past
            their last sample (free vibration). Rounded up to whole control
            periods.
        initial_state : array (2n,), optional
            Initial ``[x; xd]`` [m, m/s]; default at rest.

        Returns
        -------
        SimulationResult

        Raises
        ------
        SolverError
            The state became non-finite or a drift ratio exceeded the limit.
        """
        t_wall = _time.perf_counter()
        st = self.structure
        o = self.options
        h, n_sub = self.step_sizes()
        dtc = h * n_sub
        T = excitation.duration if duration is None else float(duration)
        if not (np.isfinite(T) and T > 0):
            raise InputError(f"simulation duration = {T!r} s must be > 0")
        n_ctrl = max(1, int(math.ceil(T / dtc - 1e-9)))
        K = n_ctrl * n_sub
        cfg = _config(st, h, n_sub, o, self.sensors, K)
        n, mm = st.n, st.n_nonlinear
        t = np.arange(K + 1) * h
        p, ff, ag, E = self.load_increments(excitation, h, K, cfg.G0, cfg.G1, cfg.Phi)
        # initial state: at rest (or given), device forces 0, direction +1
        s0 = np.zeros(2 * n)
        if initial_state is not None:
            s0 = np.asarray(initial_state, dtype=float).ravel()
            if s0.size != 2 * n:
                raise InputError(f"initial_state has {s0.size} values; give 2n = {2 * n}")
        ny = cfg.ny
        noise, drop = self.sensors.draws(ny, n_ctrl + 1)
        if controller is not None:
            controller.reset(mm, dtc)
        symbolic = _is_symbolic(controller)
        # first command decides the initial actuation
        X0_dev = []
        steps = _group_steps(st)
        for gi, g in enumerate(st.groups):
            init = steps[gi][1]
            for c in range(g.index.size):
                X0_dev.append(np.asarray(init(0.0, 0.0, 1.0, 0.0, g.theta[:, c])).ravel())
        X = np.concatenate([s0, *X0_dev, np.zeros(mm), np.zeros(mm)])
        y = np.asarray(
            cfg.measure0(X, p[0], ag[0], np.zeros(ny), noise[:, 0], drop[:, 0])
        ).ravel()
        rec = np.empty((cfg.n_rec, K), order="F")
        E = np.asfortranarray(E)
        cmds = np.zeros((n_ctrl, mm))
        meas = np.zeros((n_ctrl, ny))
        umax = st.actuation_max
        progress = _Progress(o.progress, n_ctrl)

        inv_h = 1.0 / st.building.heights

        def check(k0: int, k1: int) -> None:
            # cheap screen first (a sum is NaN/inf if any entry is); locate only on a hit
            seg = rec[:, k0:k1]
            x = seg[:n]
            finite = bool(np.isfinite(np.sum(seg)))
            dr = np.abs(np.diff(x, axis=0, prepend=0.0)) * inv_h[:, None] if finite else None
            if finite and float(dr.max(initial=0.0)) <= o.drift_ratio_limit:
                return
            bad = ~np.all(np.isfinite(seg), axis=0)
            if dr is None:
                dr = np.abs(np.diff(np.nan_to_num(x), axis=0, prepend=0.0)) * inv_h[:, None]
            hit = bad | np.any(dr > o.drift_ratio_limit, axis=0)
            k = k0 + int(np.argmax(hit))
            self._diverged(float((k + 1) * h), bool(bad[k - k0]), h, controller)

        if symbolic:
            law, c0 = controller.build_law(mm, ny, dtc)
            law_key = hashlib.sha1(law.serialize().encode()).hexdigest()
            c = np.asarray(c0, dtype=float).ravel()
            j = 0
            for J in _chunk_sizes(n_ctrl, o.chunk):
                f = _law_chunk(cfg, law, law_key, c.size, J)
                k0, k1 = j * n_sub, (j + J) * n_sub
                idx_end = np.arange(j + 1, j + J + 1) * n_sub
                X1, c1 = np.empty(X.size), np.empty(c.size)
                ys, U = np.empty((ny, J), order="F"), np.empty((mm, J), order="F")
                _call(f, [X, y, c, _flat(E[:, k0:k1]), _flat(p[idx_end].T), ag[idx_end].copy(),
                          _flat(noise[:, j + 1 : j + J + 1]), _flat(drop[:, j + 1 : j + J + 1])],
                      [X1, _flat(ys), c1, _flat(rec[:, k0:k1]), _flat(U)])
                X, c = X1, c1
                meas[j] = y
                if J > 1:
                    meas[j + 1 : j + J] = ys[:, :-1].T
                cmds[j : j + J] = U.T
                y = ys[:, -1]
                check(k0, k1)
                j += J
                progress.update(j)
        else:
            period = cfg.period
            for j in range(n_ctrl):
                tj = j * dtc
                if controller is None:
                    cmd = np.zeros(mm)
                else:
                    cmd = np.asarray(controller.command(tj, y.copy()), dtype=float).ravel()
                    if cmd.size != mm:
                        raise InputError(
                            f"controller returned {cmd.size} commands for {mm} devices"
                        )
                    if not np.all(np.isfinite(cmd)):
                        raise SolverError(
                            f"controller returned a non-finite command at t = {tj:.4g} s; "
                            "check its gains and inputs"
                        )
                meas[j] = y
                cmds[j] = cmd
                k0, k1 = j * n_sub, (j + 1) * n_sub
                X1, y1 = np.empty(X.size), np.empty(ny)
                _call(period, [X, _flat(E[:, k0:k1]), cmd, p[k1].copy(), np.array([ag[k1]]),
                               y, noise[:, j + 1].copy(), drop[:, j + 1].copy()],
                      [X1, y1, _flat(rec[:, k0:k1])])
                X, y = X1, y1
                if not np.all(np.isfinite(X)):
                    # name the divergence before the controller sees a NaN measurement
                    check(k0, k1)
                if (j + 1) % max(1, n_ctrl // 20) == 0 or j == n_ctrl - 1:
                    check(max(0, k1 - max(1, n_ctrl // 20) * n_sub), k1)
                    progress.update(j + 1)
        progress.done()
        # initial samples: at rest or given; force 0; actuation = first command clipped
        u0 = np.clip(cmds[0], 0.0, umax) if mm else np.zeros(0)
        first = np.concatenate([s0, np.zeros(mm), u0 if math.isinf(o.rate_limit) else
                                np.zeros(mm)])
        full = np.concatenate([first[:, None], rec], axis=1)
        x = full[:n].T
        xd = full[n : 2 * n].T
        f_nl = full[2 * n : 2 * n + mm].T
        u_nl = full[2 * n + mm :].T
        stroke = x @ st.S.T
        stroke_rate = xd @ st.S.T
        force = st.device_forces(f_nl, stroke_rate)
        acc = st.absolute_acceleration(x, xd, p, f_nl, ag)
        act = np.zeros((K + 1, st.m))
        if mm:
            act[:, st.nonlinear] = u_nl
        name = getattr(controller, "name", type(controller).__name__ if controller else "none")
        return SimulationResult(
            time=t,
            displacement=x,
            velocity=xd,
            drift=x @ st.drift_matrix.T,
            acceleration=acc,
            device_force=force,
            stroke=stroke,
            stroke_rate=stroke_rate,
            actuation=act,
            command_time=np.arange(n_ctrl) * dtc,
            commands=cmds,
            measurements=meas,
            ground_accel=ag,
            floor_forces=ff,
            structure=st,
            dt=h,
            dt_control=dtc,
            controller=str(name),
            compiled_loop=symbolic,
            compiled_c=cfg.jit,
            wall_s=_time.perf_counter() - t_wall,
            status="ok",
            message=f"{K} steps of {h:.4g} s, {n_ctrl} control periods",
            success=True,
        )

    def _diverged(self, t: float, nonfinite: bool, h: float, controller) -> None:
        w = self.structure.device_stiffness_rate()
        what = "became non-finite" if nonfinite else (
            f"exceeded a drift ratio of {self.options.drift_ratio_limit:g}"
        )
        if w * h > 1.0:
            cause = (
                f"step too large for the device stiffness (dt * omega_dev = {w * h:.3g} > 1); "
                f"use dt <= {0.5 / w:.3g} s"
            )
        elif controller is not None and not getattr(controller, "passive", False):
            cause = "likely an unstable controller gain; reduce the gains or check the sensors"
        else:
            cause = (
                f"dt * omega_dev = {w * h:.3g}; check the excitation amplitude and the building "
                "matrices, or reduce dt"
            )
        raise SolverError(f"simulation diverged at t = {t:.4g} s: the state {what}; {cause}")


class _Progress:
    def __init__(self, on: bool, total: int) -> None:
        self.on, self.total, self.last = on, total, -1

    def update(self, k: int) -> None:
        if not self.on:
            return
        pct = int(100 * k / self.total)
        if pct != self.last:
            self.last = pct
            print(f"\rsimulating: {pct:3d}%", end="", file=sys.stderr, flush=True)

    def done(self) -> None:
        if self.on:
            print("", file=sys.stderr, flush=True)


def simulate(
    structure: Structure,
    excitation: Excitation,
    controller=None,
    *,
    options: EngineOptions | None = None,
    sensors: Sensors | None = None,
    duration: float | None = None,
) -> SimulationResult:
    """One closed-loop run: ``Engine(structure, options, sensors).run(...)``.

    Parameters
    ----------
    structure : Structure
    excitation : Excitation
    controller : object, optional
        See :meth:`Engine.run`.
    options : EngineOptions, optional
    sensors : Sensors, optional
    duration : float [s], optional
    """
    return Engine(structure, options, sensors).run(excitation, controller, duration=duration)


# ---------------------------------------------------------------------------
# scipy reference of the same model
# ---------------------------------------------------------------------------


def _reference_functions(st: Structure, actuation: np.ndarray):
    """RHS, Jacobian, force and reversal Functions of the whole model (CasADi, SX)."""
    n, mm = st.n, st.n_nonlinear
    models = {g.model: DeviceModel(g.model) for g in st.groups}
    nz = [0] * mm
    nl = [0] * mm
    theta = [None] * mm
    mdl = [None] * mm
    for g in st.groups:
        for c, j in enumerate(g.index):
            mdl[j] = models[g.model]
            theta[j] = ca.DM(g.theta[:, c])
            nz[j] = mdl[j].nz
            nl[j] = mdl[j].nlatch
    s = ca.SX.sym("s", 2 * n)
    z = ca.SX.sym("z", sum(nz))
    latch = ca.SX.sym("latch", sum(nl))
    p = ca.SX.sym("p", n)
    Snl = ca.DM(st.S[st.nonlinear])
    xd_ = ca.mtimes(Snl, s[:n])
    vd_ = ca.mtimes(Snl, s[n:])
    F, zdot = [], []
    oz = ol = 0
    for j in range(mm):
        zj = z[oz : oz + nz[j]]
        lj = latch[ol : ol + nl[j]]
        oz += nz[j]
        ol += nl[j]
        u = float(actuation[j])
        F.append(mdl[j].force(zj, xd_[j], vd_[j], lj, theta[j], u))
        zdot.append(mdl[j].zdot(zj, vd_[j], theta[j], u))
    Fv = ca.vertcat(*F) if mm else ca.SX(0, 1)
    g = p + (ca.mtimes(ca.DM(st.lam_nl), Fv) if mm else 0)
    sdot = ca.mtimes(ca.DM(st.A), s) + ca.mtimes(ca.DM(st.B), g)
    y = ca.vertcat(s, z)
    ydot = ca.vertcat(sdot, *zdot) if mm else sdot
    rhs = ca.Function("ref_rhs", [y, latch, p], [ydot])
    jac = ca.Function("ref_jac", [y, latch, p], [ca.jacobian(ydot, y)])
    force = ca.Function("ref_force", [y, latch], [Fv])
    # reversal of device j: its latch after the reversal (others unchanged)
    nd = ca.SX.sym("new_dir")
    revs = []
    oz = ol = 0
    for j in range(mm):
        zj = z[oz : oz + nz[j]]
        lj = latch[ol : ol + nl[j]]
        new = mdl[j].on_reversal(zj, xd_[j], vd_[j], lj, theta[j], float(actuation[j]), nd)
        revs.append((ol, nl[j], ca.Function(f"ref_rev{j}", [y, latch, nd], [new])))
        oz += nz[j]
        ol += nl[j]
    d_idx = [mdl[j].latch_names.index("d_r") for j in range(mm)]
    lat_off = np.cumsum([0] + nl[:-1]).astype(int) if mm else np.zeros(0, int)
    init = []
    for j in range(mm):
        f_init = build_initial_state(mdl[j])
        init.append(np.asarray(f_init(0.0, 0.0, 1.0, float(actuation[j]), theta[j])).ravel())
    return rhs, jac, force, revs, d_idx, lat_off, nz, init


def reference_response(
    structure: Structure,
    load: Callable[[float], np.ndarray],
    times: np.ndarray,
    actuation: np.ndarray | float = 0.0,
    *,
    method: str = "Radau",
    rtol: float = 1e-9,
    atol: float | None = None,
    initial_state: np.ndarray | None = None,
    max_step: float = np.inf,
) -> dict[str, np.ndarray]:
    """Tight ``solve_ivp`` integration of the same model (constant actuation).

    The right-hand side is built from the model's own expressions
    (``DeviceModel.zdot``, ``force``, ``on_reversal``) and the structure's
    ``A``, ``B``; the Jacobian comes from CasADi. A reversal of device ``j``
    is a terminal event on its stroke velocity (crossing against the latched
    direction); the latch is updated there with ``on_reversal`` and the
    integration restarts.

    Parameters
    ----------
    structure : Structure
    load : callable
        ``load(t) -> p`` floor forces [N] at time ``t`` [s], ground term included.
    times : array [s]
        Output times, starting at 0.
    actuation : float or array (m_nl,) [Pa or N]
        Constant actuation of the model devices.
    method : str
        ``solve_ivp`` method ("Radau", "LSODA", "BDF").
    rtol, atol : float
        Tolerances; ``atol`` default ``1e-12`` times the scale of the state.
    initial_state : array (2n,), optional
        Initial ``[x; xd]``.
    max_step : float [s]
        Largest solver step (e.g. the load's sample interval).

    Returns
    -------
    dict
        ``time``, ``x`` (nt, n) [m], ``xd`` (nt, n) [m/s], ``f_nl`` (nt, m_nl) [N],
        ``n_events``, ``nfev``.
    """
    from scipy.integrate import solve_ivp

    st = structure
    n, mm = st.n, st.n_nonlinear
    act = np.broadcast_to(np.asarray(actuation, dtype=float), (mm,)).copy()
    rhs, jac, force, revs, d_idx, lat_off, nz, init = _reference_functions(st, act)
    times = np.asarray(times, dtype=float)
    s0 = np.zeros(2 * n) if initial_state is None else np.asarray(initial_state, float).ravel()
    z0 = np.concatenate([v[:nz[j]] for j, v in enumerate(init)]) if mm else np.zeros(0)
    latch = np.concatenate([v[nz[j]:] for j, v in enumerate(init)]) if mm else np.zeros(0)
    y = np.concatenate([s0, z0])
    Snl = st.S[st.nonlinear]
    if atol is None:
        atol = 1e-12
    out_y = np.zeros((times.size, y.size))
    out_f = np.zeros((times.size, mm))
    t0, tend = float(times[0]), float(times[-1])
    k = 0
    n_events = 0
    nfev = 0

    def f_rhs(t, yy):
        return np.asarray(rhs(yy, latch, load(t))).ravel()

    def f_jac(t, yy):
        return np.asarray(jac(yy, latch, load(t)))

    t = t0
    while True:
        events = []
        for j in range(mm):
            dj = float(latch[lat_off[j] + d_idx[j]])

            def ev(tt, yy, j=j, dj=dj):
                return dj * float(Snl[j] @ yy[n : 2 * n])

            ev.terminal = True
            ev.direction = -1
            events.append(ev)
        sol = solve_ivp(f_rhs, (t, tend), y, method=method, rtol=rtol, atol=atol,
                        jac=f_jac if method != "LSODA" else f_jac, events=events or None,
                        dense_output=True, max_step=max_step)
        nfev += sol.nfev
        if sol.status < 0:
            raise SolverError(f"reference integration failed at t = {sol.t[-1]:.4g} s: "
                              f"{sol.message}")
        t_stop = tend
        hit = None
        if sol.status == 1:
            for j, te in enumerate(sol.t_events):
                if te.size and te[0] <= t_stop:
                    t_stop, hit = float(te[0]), j
        while k < times.size and times[k] <= t_stop + 1e-13:
            yk = sol.sol(times[k]) if times[k] > t else y
            out_y[k] = yk
            if mm:
                out_f[k] = np.asarray(force(yk, latch)).ravel()
            k += 1
        if hit is None or k >= times.size:
            break
        y = sol.sol(t_stop)
        ol, nl_j, fr = revs[hit][0], revs[hit][1], revs[hit][2]
        dj = float(latch[lat_off[hit] + d_idx[hit]])
        latch = latch.copy()
        latch[ol : ol + nl_j] = np.asarray(fr(y, latch, -dj)).ravel()
        n_events += 1
        t = t_stop
    return {
        "time": times,
        "x": out_y[:, :n],
        "xd": out_y[:, n : 2 * n],
        "f_nl": out_f,
        "n_events": n_events,
        "nfev": nfev,
    }
