"""Loads of one hazard and their exact contribution to the engine's steps.

An :class:`Excitation` holds floor forces and/or a ground acceleration sampled
in time, linear between samples and zero after the last sample.
:func:`load_increments` turns it into what the fixed-step engine needs: the
loads at the step times and, per step, the exact response of the linear
building to the load over that step (first-order hold between the samples).

Loads sampled finer than the engine step (a blast pulse) are integrated over
their samples, so a pulse shorter than a step keeps its impulse. The work per
step is bounded: with more than :data:`MAX_SAMPLES_PER_STEP` samples per step
the load is averaged exactly (closed-form integral of the linear pieces) onto
that many blocks per step, which keeps the impulse of every block, and a
``RuntimeWarning`` says so.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from mfdopt.errors import InputError
from mfdopt.simulate.graph import discretize
from mfdopt.simulate.structure import Structure

__all__ = ["MAX_SAMPLES_PER_STEP", "Excitation", "load_increments", "samples_per_step"]

#: most load samples integrated one by one inside one engine step; finer
#: records are averaged onto this many blocks per step
MAX_SAMPLES_PER_STEP = 256




@dataclass(frozen=True, eq=False)
class Excitation:
    """Loads of one hazard, sampled in time (linear between samples, 0 after the last).

    Attributes
    ----------
    time : ndarray (nt,) [s]
        Strictly increasing sample times, starting at 0.
    floor_forces : ndarray (nt, n) [N], optional
        External force on each floor (wind, blast), the static part included.
    ground_accel : ndarray (nt,) [m/s^2], optional
        Ground acceleration (earthquake).
    name : str
        What the loads are (record file, hazard); failure messages quote it.
    static_floor_forces : ndarray (n,) [N], optional
        The part of the floor forces that has acted since long before t = 0
        (e.g. the mean wind force). The engine then starts from the static
        equilibrium under it instead of from rest (see
        :meth:`mfdopt.simulate.engine.Engine.run`). None: start from rest.
    """

    time: np.ndarray
    floor_forces: np.ndarray | None = None
    ground_accel: np.ndarray | None = None
    name: str = ""
    static_floor_forces: np.ndarray | None = None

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
        if self.static_floor_forces is not None:
            s = np.asarray(self.static_floor_forces, dtype=float).ravel()
            if not np.all(np.isfinite(s)):
                raise InputError(
                    f"excitation {self.name!r}: static_floor_forces has NaN or inf values"
                )
            if self.floor_forces is not None and s.size != self.floor_forces.shape[1]:
                raise InputError(
                    f"excitation {self.name!r}: static_floor_forces has {s.size} values for "
                    f"{self.floor_forces.shape[1]} floor-force columns"
                )
            object.__setattr__(self, "static_floor_forces", s)

    @classmethod
    def ground(cls, dt: float, accel, name: str = "ground motion") -> Excitation:
        """Ground acceleration [m/s^2] sampled every ``dt`` [s]."""
        a = np.asarray(accel, dtype=float).ravel()
        return cls(np.arange(a.size) * float(dt), ground_accel=a, name=name)

    @classmethod
    def forces(cls, dt: float, forces, name: str = "floor forces",
               static_floor_forces=None) -> Excitation:
        """Floor forces (nt, n) [N] sampled every ``dt`` [s]."""
        f = np.asarray(forces, dtype=float)
        return cls(np.arange(f.shape[0]) * float(dt), floor_forces=f, name=name,
                   static_floor_forces=static_floor_forces)

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        return float(self.time[-1])

    @property
    def dt(self) -> float:
        """Smallest sample interval [s]."""
        return float(np.min(np.diff(self.time)))

    def _check_columns(self, n: int) -> None:
        if self.floor_forces is not None and self.floor_forces.shape[1] != n:
            raise InputError(
                f"excitation {self.name!r}: floor_forces has {self.floor_forces.shape[1]} "
                f"columns for a {n}-story building"
            )
        if self.static_floor_forces is not None and self.static_floor_forces.size != n:
            raise InputError(
                f"excitation {self.name!r}: static_floor_forces has "
                f"{self.static_floor_forces.size} values for a {n}-story building"
            )

    def sample(self, t: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Floor forces (len(t), n) [N] and ground acceleration [m/s^2] at ``t``; 0 past the end."""
        self._check_columns(n)
        t = np.asarray(t, dtype=float).ravel()
        ag = np.zeros(t.size)
        if self.ground_accel is not None:
            ag = np.interp(t, self.time, self.ground_accel, right=0.0)
        if self.floor_forces is None:
            return np.zeros((t.size, n)), ag
        return _interp_rows(t, self.time, self.floor_forces), ag

    def integral(self, t: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Loads integrated from 0 to ``t``, exactly for the linear pieces.

        Returns
        -------
        floor : ndarray (len(t), n) [N s]
        ground : ndarray (len(t),) [m/s]
        """
        self._check_columns(n)
        t = np.asarray(t, dtype=float).ravel()
        tt = self.time
        dt = np.diff(tt)
        k = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, tt.size - 2)
        # past the last sample the load is 0: the integral stays at its end value
        tau = np.clip(t - tt[k], 0.0, dt[k])

        def cum(v: np.ndarray) -> np.ndarray:
            c = np.concatenate([np.zeros((1, v.shape[1])),
                                np.cumsum(0.5 * (v[1:] + v[:-1]) * dt[:, None], axis=0)])
            slope = (v[k + 1] - v[k]) / dt[k, None]
            return c[k] + v[k] * tau[:, None] + 0.5 * slope * tau[:, None] ** 2

        floor = cum(self.floor_forces) if self.floor_forces is not None else np.zeros((t.size, n))
        ground = (cum(self.ground_accel[:, None])[:, 0] if self.ground_accel is not None
                  else np.zeros(t.size))
        return floor, ground


def _interp_rows(t: np.ndarray, tp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp(t, tp, fp[:, i], right=0)`` for every column ``i`` of ``fp`` at once.

    One search for all columns, and numpy's own formula
    ``slope (t - tp[j]) + fp[j]`` with ``slope = (fp[j+1] - fp[j]) / (tp[j+1] - tp[j])``
    (the same operations, so the same values bit for bit); ``fp[j]`` exactly at a sample,
    ``fp[0]`` before the first (``t >= 0`` here: the first sample is at 0), 0 past the last.
    """
    j = np.searchsorted(tp, t, side="right") - 1
    inside = (j >= 0) & (j < tp.size - 1)
    slope = np.diff(fp, axis=0)
    slope /= np.diff(tp)[:, None]
    if inside.all():
        # one product and one sum per entry, in numpy's order, in place
        out = np.take(slope, j, axis=0)
        out *= (t - tp[j])[:, None]
        out += np.take(fp, j, axis=0)
        return out
    out = np.zeros((t.size, fp.shape[1]))
    out[t == tp[-1]] = fp[-1]
    out[j < 0] = fp[0]
    ji = j[inside]
    out[inside] = slope[ji] * (t[inside] - tp[ji])[:, None] + fp[ji]
    return out


_BLAS: list = []


#: columns of the load increments computed per block [steps]
LOAD_BLOCK = 4096


def _one_blas_thread():
    """Context that holds BLAS to one thread (threadpoolctl; its controller built once).

    The load products are small (tens of rows by some thousand samples): a
    second OpenBLAS thread saves little wall time on them and then keeps
    spinning after they end, taking CPU time from the other jobs of a shared
    machine (campaign workers, the engine itself). One thread costs a few
    milliseconds of wall time when a core is idle.
    """
    if not _BLAS:
        from threadpoolctl import ThreadpoolController

        _BLAS.append(ThreadpoolController().select(user_api="blas"))
    return _BLAS[0].limit(limits=1)


def samples_per_step(excitation: Excitation, h: float) -> int:
    """Load samples per engine step ``h`` [s]: ``ceil(h / dt)`` (1 when the load is sampled
    no finer than the step; :func:`load_increments` integrates over them otherwise)."""
    return int(math.ceil(h / excitation.dt - 1e-9))


def load_increments(structure: Structure, excitation: Excitation, h: float, K: int,
                    Phi: np.ndarray, G0: np.ndarray, G1: np.ndarray):
    """Floor loads on the step grid and their exact contribution to each step.

    Parameters
    ----------
    structure : Structure
    excitation : Excitation
    h : float [s]
        Engine step.
    K : int
        Number of steps.
    Phi, G0, G1 : ndarray
        :func:`mfdopt.simulate.graph.discretize` of the structure at ``h``.

    Returns
    -------
    p : ndarray (K+1, n) [N]
        External floor forces at the step times, ground term included.
    floor_forces : ndarray (K+1, n) [N]
    ground_accel : ndarray (K+1,) [m/s^2]
    E : ndarray (2n, K)
        Response of the building state to the load over step ``k`` from a
        zero state: ``G0 p[k] + G1 p[k+1]`` when the load is sampled no finer
        than ``h``; else integrated over the load's own samples (up to
        :data:`MAX_SAMPLES_PER_STEP` per step, first-order hold), or, for
        finer records, over that many blocks per step holding each block's
        exact mean (the impulse of every block is kept).
    """
    st = structure
    n = st.n
    t = np.arange(K + 1) * h
    ff, ag = excitation.sample(t, n)
    p = st.floor_load(ff, ag, K + 1)
    r = samples_per_step(excitation, h)
    if r <= 1:
        # E = G0 p[:-1]^T + G1 p[1:]^T, column-major as the engine reads it, in blocks of
        # columns (numpy's BLAS products; a block's temporary stays small)
        if np.isrealobj(p) and np.isrealobj(G0) and np.isrealobj(G1):
            E = np.empty((G0.shape[0], K), order="F")
            with _one_blas_thread():
                for a in range(0, K, LOAD_BLOCK):
                    b = min(K, a + LOAD_BLOCK)
                    np.matmul(G0, p[a:b].T, out=E[:, a:b])
                    E[:, a:b] += G1 @ p[a + 1 : b + 1].T
            return p, ff, ag, E
        return p, ff, ag, (p[:-1] @ G0.T + p[1:] @ G1.T).T
    tf0 = t[:-1]
    E = np.zeros((2 * n, K))
    if r <= MAX_SAMPLES_PER_STEP:
        hf = h / r
        Phi_f, G0_f, G1_f = discretize(st.A, st.B, hf)
        ff_prev, ag_prev = excitation.sample(tf0, n)
        p_prev = st.floor_load(ff_prev, ag_prev, K)
        for i in range(1, r + 1):
            ff_i, ag_i = excitation.sample(tf0 + i * hf, n)
            p_i = st.floor_load(ff_i, ag_i, K)
            E = Phi_f @ E + G0_f @ p_prev.T + G1_f @ p_i.T
            p_prev = p_i
        return p, ff, ag, E
    R = MAX_SAMPLES_PER_STEP
    warnings.warn(
        f"excitation {excitation.name!r} is sampled every {excitation.dt:.3g} s, {r} samples "
        f"per engine step of {h:.3g} s: averaged onto {R} blocks per step (impulse kept)",
        RuntimeWarning, stacklevel=3,
    )
    hf = h / R
    Phi_f, G0_f, G1_f = discretize(st.A, st.B, hf)
    Gz = G0_f + G1_f  # zero-order hold of the block mean
    I_prev = st.floor_load(*excitation.integral(tf0, n), K)
    for i in range(1, R + 1):
        I_i = st.floor_load(*excitation.integral(tf0 + i * hf, n), K)
        E = Phi_f @ E + Gz @ ((I_i - I_prev) / hf).T
        I_prev = I_i
    return p, ff, ag, E
