"""The joint least-squares problem of an identification over many prepared lab tests.

One parameter vector for all tests, plus optional nuisances per test (load-cell
offset, initial position of the shoes in the gap, force held at the start),
in scaled variables ``xi``; residuals weighted by each test's noise level; exact
Jacobians by forward sensitivities (:mod:`mfdopt.simulate.sensitivity`).
"""

from __future__ import annotations

import numpy as np

from mfdopt.identification.prepare import TestData
from mfdopt.models.friction import DeviceModel
from mfdopt.models.parameters import MODEL_PARAMS, SPECS, ParameterSet
from mfdopt.simulate.sensitivity import SensitivitySimulator

#: parameters fixed by the thesis's laws unless the user frees them
_ZERO_INTERCEPTS = ("Fc0_fwd", "Fc0_bwd", "Fs0_fwd", "Fs0_bwd")
_GAINS = ("Cc_fwd", "Cc_bwd", "Cs_fwd", "Cs_bwd", "alpha_sigma0")

#: bounds used by the fit where the parameter set gives none, relative to the guess
_FIT_SPAN = 1e3


class JointProblem:
    """The joint least-squares problem over a set of prepared tests.

    Built once: the sensitivity simulator (compiled) and the per-test inputs.
    Call :meth:`residual` and :meth:`jacobian` many times.

    Parameters
    ----------
    model : str
    tests : list of TestData
    values0 : dict
        Full parameter vector used for the fixed entries.
    free : list of str
        Names of the fitted parameters.
    scale : array
        Scale of each free parameter (``theta = scale * xi``).
    jit : bool
    offsets : bool
        Add one force offset per test (load-cell zero) as extra unknowns,
        after the model parameters in ``xi`` (scaled by each test's noise).
    gaps : bool
        Add the initial position of the shoes in the gap of each test (as a
        fraction of ``d2``, in [0, 1]) as extra unknowns, after the offsets.
    initial_forces : bool
        Add the force the device holds at the start of each test as extra
        unknowns, after the gaps (scaled by each test's noise, relative to the
        first measured sample). Taking the first sample as it is puts its noise
        into the initial state, and the start of a test (slow first motion) is
        where the low-velocity friction is seen: one noisy sample then moves the
        Stribeck parameters by standard errors.
    """

    def __init__(self, model: str, tests: list[TestData], values0: dict[str, float],
                 free: list[str], scale: np.ndarray, *, jit: bool = True,
                 simulator: SensitivitySimulator | None = None, offsets: bool = False,
                 gaps: bool = False, initial_forces: bool = False) -> None:
        self.model = model
        self.names = MODEL_PARAMS[model]
        self.tests = tests
        self.theta0 = np.array([values0[n] for n in self.names], float)
        self.free = list(free)
        self.idx = np.array([self.names.index(n) for n in self.free], int)
        self.scale = np.asarray(scale, float)
        self.sim = simulator or SensitivitySimulator(DeviceModel(model), jit=jit)
        # wash-out: without an estimated initial gap position, the part of a test
        # before its first reversal depends on an unknown state and is not fitted
        self.masks = []
        for td in tests:
            m = np.ones(td.drive.n - 1, bool)
            if not gaps and model == "mfd3":
                first = int(np.argmax(td.drive.flags)) if td.drive.flags.any() else 0
                m[: max(first - 1, 0)] = False
            self.masks.append(m)
        self.n_res = int(sum(m.sum() for m in self.masks))
        self.offsets = offsets
        self.offset_scale = np.array([td.noise for td in tests]) if offsets else np.zeros(0)
        self.n_gap = len(tests) if gaps else 0
        self.n_f0 = len(tests) if (initial_forces and self.sim.depends_on_f0) else 0
        k = self.idx.size
        n_off = self.offset_scale.size
        # layout of xi: model parameters, offsets, gap fractions, initial forces
        self.sl_off = slice(k, k + n_off)
        self.sl_gap = slice(k + n_off, k + n_off + self.n_gap)
        self.sl_f0 = slice(k + n_off + self.n_gap, k + n_off + self.n_gap + self.n_f0)
        self.f0_scale = np.array([td.noise for td in tests]) if self.n_f0 else np.zeros(0)
        self.n_free = k + n_off + self.n_gap + self.n_f0
        self._cache: tuple | None = None

    def nuisance_names(self) -> list[str]:
        """Names of the nuisance unknowns, in their order in ``xi``."""
        return ([f"offset[{td.name}]" for td in self.tests][: self.offset_scale.size]
                + [f"gap0[{td.name}]" for td in self.tests][: self.n_gap]
                + [f"f0[{td.name}]" for td in self.tests][: self.n_f0])

    def nuisance_scale(self) -> np.ndarray:
        """Physical size of one unit of each nuisance unknown ([N] or [1])."""
        return np.concatenate([self.offset_scale, np.ones(self.n_gap), self.f0_scale])

    def theta(self, xi: np.ndarray) -> np.ndarray:
        """Full parameter vector [SI] from scaled free variables."""
        th = self.theta0.copy()
        th[self.idx] = self.scale * np.asarray(xi, float)[: self.idx.size]
        return th

    def offset_values(self, xi: np.ndarray) -> np.ndarray:
        """Force offset of each test [N] (zeros without offsets)."""
        if not self.offsets:
            return np.zeros(len(self.tests))
        return self.offset_scale * np.asarray(xi, float)[self.sl_off]

    def gap_values(self, xi: np.ndarray) -> np.ndarray:
        """Initial gap fraction of each test (0.5, centred, when not estimated)."""
        if not self.n_gap:
            return np.full(len(self.tests), 0.5)
        return np.asarray(xi, float)[self.sl_gap]

    def initial_force_values(self, xi: np.ndarray) -> np.ndarray:
        """Force held at the start of each test [N] (the first sample when not estimated)."""
        first = np.array([float(td.measured[0]) for td in self.tests])
        if not self.n_f0:
            return first
        return first + self.f0_scale * np.asarray(xi, float)[self.sl_f0]

    def forces(self, theta: np.ndarray, gaps: np.ndarray | None = None,
               f0s: np.ndarray | None = None) -> list[np.ndarray]:
        """Model force [N] of each test at its resampled instants (first sample excluded)."""
        gaps = np.full(len(self.tests), 0.5) if gaps is None else gaps
        f0s = [float(td.measured[0]) for td in self.tests] if f0s is None else f0s
        return [self.sim.force(theta, td.drive, float(f0), float(g))
                for td, g, f0 in zip(self.tests, gaps, f0s, strict=True)]

    def forces_at(self, xi: np.ndarray) -> list[np.ndarray]:
        """Model force [N] of each test at the scaled point ``xi`` (nuisances included)."""
        return self.forces(self.theta(xi), self.gap_values(xi), self.initial_force_values(xi))

    def residual(self, xi: np.ndarray) -> np.ndarray:
        """Weighted residuals of all tests."""
        off = self.offset_values(xi)
        out = []
        forces = self.forces_at(xi)
        for td, m, f, o in zip(self.tests, self.masks, forces, off, strict=True):
            out.append(td.weight * (f - td.measured[1:] + o)[m])
        r = np.concatenate(out)
        if not np.all(np.isfinite(r)):
            return np.full(self.n_res, 1e10)
        return r

    def residual_and_jacobian(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted residuals and their exact Jacobian wrt the scaled free variables."""
        key = np.asarray(xi, float).tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1], self._cache[2]
        th = self.theta(xi)
        off = self.offset_values(xi)
        gaps = self.gap_values(xi)
        f0s = self.initial_force_values(xi)
        rs, js = [], []
        npar = len(self.names)
        for i, (td, m) in enumerate(zip(self.tests, self.masks, strict=True)):
            f, J = self.sim.force_and_jacobian(th, td.drive, float(f0s[i]), float(gaps[i]))
            rs.append(td.weight * (f - td.measured[1:] + off[i])[m])
            Ji = np.zeros((int(m.sum()), self.n_free))
            Ji[:, : self.idx.size] = td.weight * J[m][:, self.idx] * self.scale
            if self.offsets:
                Ji[:, self.sl_off.start + i] = td.weight * self.offset_scale[i]
            if self.n_gap:
                Ji[:, self.sl_gap.start + i] = td.weight * J[m][:, npar]
            if self.n_f0:
                Ji[:, self.sl_f0.start + i] = td.weight * J[m][:, npar + 1] * self.f0_scale[i]
            js.append(Ji)
        r, J = np.concatenate(rs), np.vstack(js)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J))):
            r = np.full(self.n_res, 1e10)
            J = np.zeros((self.n_res, self.n_free))
        self._cache = (key, r, J)
        return r, J

    def jacobian(self, xi: np.ndarray) -> np.ndarray:
        """Exact Jacobian of :meth:`residual`."""
        return self.residual_and_jacobian(xi)[1]

    def cost(self, xi: np.ndarray) -> float:
        """``0.5 sum r^2``."""
        r = self.residual(xi)
        return 0.5 * float(r @ r)


def default_free(model: str, with_actuation: bool) -> list[str]:
    """Parameters fitted by default: the thesis's laws with constants when no actuation."""
    names = list(MODEL_PARAMS[model])
    if with_actuation:
        return [n for n in names if n not in _ZERO_INTERCEPTS]
    return [n for n in names if n not in _GAINS]


def bounds(names: list[str], values: dict[str, float],
           base: ParameterSet | None) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds [SI] of the fitted parameters ``names``.

    From ``base`` when given, else from the parameter specs; an unbounded
    parameter gets ``_FIT_SPAN`` times its guess as upper bound (for scaling).
    """
    lo, hi = [], []
    for n in names:
        b = base.bound(n) if base is not None else (SPECS[n].lower, SPECS[n].upper)
        v = abs(values[n])
        ref = v if v > 0 else SPECS[n].scale
        lo.append(b[0])
        # an unbounded parameter gets a finite upper bound for scaling
        hi.append(_FIT_SPAN * ref if np.isinf(b[1]) else b[1])
    return np.array(lo), np.array(hi)


__all__ = ["JointProblem", "bounds", "default_free"]
