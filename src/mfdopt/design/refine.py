"""Stage 3 of the design: refine the sizes on time histories (CasADi NLP, IPOPT, exact gradients).

Problem
-------
The device counts per story come from stage 2 (:mod:`mfdopt.design.placement`)
and stay fixed; what is refined is one continuous size per placed block:

* viscous designs: the coefficient of one device, ``c_j = c0_j x_j`` [N s/m]
  (engine input ``viscous_c[j]``);
* friction designs: the capacity scale of one device, ``s_j = x_j`` [-]
  (engine input ``capacity[j]``, :data:`mfdopt.simulate.inputs.CAPACITY_SCALED`:
  forces and stiffnesses scale, travels and rates do not). A block of
  ``count_j`` devices at scale ``x_j`` stands for ``count_j x_j`` catalogue
  devices; :func:`round_counts` turns that back into whole devices (the
  layout file holds catalogue devices only), see :mod:`mfdopt.design.pipeline`.

The NLP, in the scaled variables ``x`` (1 at the start)::

    minimise    sum_j w_j x_j / sum_j w_j             (total capacity / start)
    subject to  KS_h,k,i(x) / L_h,k <= 1              every hazard h, limit k, channel i
                (or, with ``aggregate``, one row per h, k: see below)
                min_scale <= x_j <= max_scale
                sum_j count_j x_j <= budget           (friction, when a budget is given)

with ``w_j = count_j c0_j`` (viscous, so the objective is the total coefficient
``sum_j count_j c_j``) or ``w_j = count_j`` (friction: the number of catalogue
devices). ``KS`` are the smooth peaks of the engine
(:mod:`mfdopt.simulate.measures`): story drift ratios for ``drift_ratio``,
absolute floor accelerations for ``accel_m_s2``, device strokes for
``stroke_m`` and one device's force over the seismic weight for
``force_ratio`` (divided by ``x_j`` for a friction block, as a catalogue
device carries ``1 / x_j`` of the block's scaled force). As ``KS >= max``,
a point that meets the smooth limits meets the true ones; the excess is at
most ``log(2K) scale / sharpness`` per quantity. Continuation on the
sharpness, as needed: when the solve at :attr:`RefineOptions.sharpness`
does not end optimal, smoother problems
(:attr:`RefineOptions.continuation`) are solved first, each from the
previous solution, and then the sharp one again.

With :attr:`RefineOptions.aggregate` the channels of each hazard and limit
are folded into one smooth constraint, the KS aggregate of their ratios
``r_i = KS_h,k,i / L_h,k``::

    G_h,k = r_max + log(sum_i exp(a (r_i - r_max))) / a  <= 1,
    r_max <= G_h,k <= r_max + log(n_channels) / a,

``a`` = :attr:`RefineOptions.aggregate_sharpness`. ``G >= max_i r_i``, so a
point that meets it meets every channel's limit (conservatively: the
solution can carry up to ``log(n_channels) / a`` of margin on the binding
channels). Its gradient is ``sum_i p_i dr_i/dx`` with ``p = softmax(a r)``:
one seeded adjoint sweep (:func:`mfdopt.simulate.gradients.gradient`,
``seeds``) per hazard gives every aggregate's gradient with respect to every
size, instead of one sweep per channel.

Simulations
-----------
The constraints are one :class:`casadi.Callback` (:class:`_Responses`) whose
Jacobian is another Callback calling :meth:`mfdopt.simulate.engine.Engine.gradient`
(reverse mode, one checkpoint per chunk, or forward mode when there are
fewer sizes than constrained channels: :attr:`RefineOptions.gradient_mode`).
Values and Jacobians are cached per ``x`` (:class:`RefineProblem`), so IPOPT's ``g`` and
``jac_g`` at the same point cost one run and one gradient per hazard, and a
repeated point costs nothing. Friction devices are held at full actuation
(passive-on) by a compiled constant law whose commands are the law's gains.
IPOPT runs with a limited-memory Hessian (the exact one would need second
derivatives of the loop).

Status (:class:`RefineResult`)
-----------------------------
``optimal`` (IPOPT ``Solve_Succeeded`` at the last sharpness),
``feasible_not_optimal`` (stopped elsewhere, e.g. at its acceptable
tolerance or on a failed step, at a point that meets every smooth limit),
``max_iterations`` (iteration or time budget), ``infeasible`` (the largest
allowed sizes miss a drift or stroke limit, responses that fall as the
devices grow, or IPOPT reports infeasibility; the binding limit and hazard
are named), ``failed`` (anything else, e.g. a simulation
that diverged). IPOPT's own return status is kept in ``solver_status``.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from mfdopt.design.limits import Limits, limits_for
from mfdopt.design.verify import HoldActuation
from mfdopt.errors import InputError
from mfdopt.simulate.engine import Engine, EngineOptions, Excitation
from mfdopt.simulate.structure import Structure

__all__ = ["RefineOptions", "RefineProblem", "RefineResult", "refine_sizes", "round_counts"]

#: engine measure compared with each limit key
MEASURE_OF = {"drift_ratio": "ks_drift_ratio", "accel_m_s2": "ks_acceleration",
              "stroke_m": "ks_stroke", "force_ratio": "ks_device_force"}

#: IPOPT return statuses that mean "stopped at a budget"
_BUDGET = {"Maximum_Iterations_Exceeded", "Maximum_CpuTime_Exceeded",
           "Maximum_WallTime_Exceeded"}
#: IPOPT return statuses that mean "no feasible point found"
_INFEASIBLE = {"Infeasible_Problem_Detected", "Restoration_Failed"}


@dataclass(frozen=True)
class RefineOptions:
    """Options of :func:`refine_sizes` (the IPOPT options are :meth:`solver_options`).

    Parameters
    ----------
    sharpness : tuple of float [-]
        KS sharpness (``rho * scale``,
        :class:`mfdopt.simulate.measures.MeasureOptions`) of the solves: one
        IPOPT solve per value, each from the previous solution; the last one
        defines the problem solved.
    continuation : tuple of float [-]
        Smoother sharpness values tried, in order and then the last of
        ``sharpness`` again, only when the solves of ``sharpness`` do not end
        optimal or infeasible (empty: never).
    min_scale, max_scale : float [-]
        Bounds of each size relative to its start (stage 2).
    max_iter : int
        IPOPT iterations per sharpness value.
    tol : float
        IPOPT ``tol`` (scaled problem: objective and constraints are O(1)).
    constr_viol_tol : float
        IPOPT ``constr_viol_tol``: allowed excess of ``KS / limit`` over 1.
    acceptable_tol : float
        IPOPT ``acceptable_tol``.
    max_wall_s : float [s]
        IPOPT ``max_wall_time`` per sharpness value.
    gradient_mode : {"auto", "reverse", "forward"}
        :meth:`Engine.gradient` mode. Reverse (adjoint, one checkpoint per
        chunk): cost grows with the number of constrained channels of a
        hazard; forward: with the number of sizes. ``"auto"`` takes reverse
        unless there are fewer sizes than constrained channels. Both are
        exact (tests/test_design_refine.py compares them).
    print_level : int
        IPOPT ``print_level`` (0 silent; its output goes to stdout).
    aggregate : bool
        One constraint per hazard and limit (the KS aggregate of its
        channels' ratios, module docstring) instead of one per channel; its
        gradient is one seeded adjoint sweep per hazard (reverse mode unless
        ``gradient_mode`` is ``"forward"``).
    aggregate_sharpness : float [-]
        ``a`` of the aggregate (on ratios to the limit): the aggregate exceeds
        the largest ratio by at most ``log(n_channels) / a``.
    ipopt : dict
        Further IPOPT options, over the ones above.
    """

    sharpness: tuple[float, ...] = (2000.0,)
    continuation: tuple[float, ...] = (250.0, 1000.0)
    min_scale: float = 0.05
    max_scale: float = 4.0
    max_iter: int = 40
    tol: float = 1e-4
    constr_viol_tol: float = 1e-4
    acceptable_tol: float = 1e-3
    max_wall_s: float = 1800.0
    gradient_mode: str = "auto"
    print_level: int = 0
    aggregate: bool = False
    aggregate_sharpness: float = 500.0
    ipopt: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("sharpness", "continuation"):
            v = getattr(self, name)
            if (name == "sharpness" and not v) or any(not (math.isfinite(s) and s > 0)
                                                      for s in v):
                raise InputError(f"refine {name} {v!r}: give positive numbers")
        if not (0 < self.min_scale < 1 <= self.max_scale < math.inf):
            raise InputError(f"refine bounds min_scale = {self.min_scale!r}, max_scale = "
                             f"{self.max_scale!r}: need 0 < min_scale < 1 <= max_scale")
        if self.max_iter < 1:
            raise InputError(f"refine max_iter = {self.max_iter!r} must be >= 1")
        if self.gradient_mode not in ("auto", "reverse", "forward"):
            raise InputError(f"refine gradient_mode {self.gradient_mode!r}: use 'auto', "
                             "'reverse' or 'forward'")
        if not (math.isfinite(self.aggregate_sharpness) and self.aggregate_sharpness > 0):
            raise InputError(f"refine aggregate_sharpness {self.aggregate_sharpness!r}: give "
                             "a positive number")

    def solver_options(self) -> dict:
        """The options given to ``casadi.nlpsol(..., "ipopt", options)``."""
        ip = {"hessian_approximation": "limited-memory", "tol": self.tol,
              "constr_viol_tol": self.constr_viol_tol, "acceptable_tol": self.acceptable_tol,
              "max_iter": int(self.max_iter), "max_wall_time": float(self.max_wall_s),
              "print_level": int(self.print_level), "sb": "yes",
              "nlp_scaling_method": "none",  # the problem is scaled by construction
              "mu_strategy": "adaptive"}
        ip.update(self.ipopt)
        return {"ipopt": ip, "print_time": False}


@dataclass(frozen=True)
class Binding:
    """The constraint with the largest ``KS / limit`` at a point.

    Attributes
    ----------
    hazard, key : str
    channel : str
        ``"story 2"``, ``"floor 3"`` or ``"device block 1"`` (1-based).
    ratio : float [-]
        Smooth peak over the limit.
    """

    hazard: str
    key: str
    channel: str
    ratio: float


@dataclass(frozen=True, eq=False)
class RefineResult:
    """Outcome of :func:`refine_sizes`.

    Attributes
    ----------
    x : ndarray (m,) [-]
        Sizes over their start.
    sizes : ndarray (m,)
        One device's coefficient [N s/m] (viscous) or capacity scale [-] (friction).
    total, total_start : float
        ``sum count_j size_j`` at the end and at the start [N s/m or devices].
    ratios : ndarray
        ``KS / limit`` of every row (channel) at ``x`` (last sharpness; not the aggregates).
    binding : Binding or None
        Largest of ``ratios``.
    feasible : bool
        Every smooth limit met at ``x`` (within ``constr_viol_tol``).
    status : str
        ``optimal``, ``feasible_not_optimal``, ``max_iterations``,
        ``infeasible`` or ``failed`` (module docstring).
    solver_status : str
        IPOPT's return status of the last solve ("" when IPOPT did not run).
    message : str
    success : bool
        ``status`` is optimal or feasible_not_optimal.
    iterations : int
        IPOPT iterations over every sharpness value.
    simulations, gradients : int
        Engine runs and gradient calls (each a run per hazard).
    wall_s : float [s]
    stages : list of dict
        Per sharpness: ``sharpness``, ``solver_status``, ``iterations``, ``total``.
    trace : list of tuple
        ``(wall_s, total, max ratio)`` at every new point simulated.
    """

    x: np.ndarray
    sizes: np.ndarray
    total: float
    total_start: float
    ratios: np.ndarray
    binding: Binding | None
    feasible: bool
    status: str
    solver_status: str
    message: str
    success: bool
    iterations: int
    simulations: int
    gradients: int
    wall_s: float
    stages: list
    trace: list


class RefineProblem:
    """Scaled constraints of stage 3 and their Jacobian, cached per point.

    Parameters
    ----------
    structure : Structure
        The placed design: dashpot blocks (viscous) or model devices (friction).
    excitations : mapping of str to Excitation
    limits : sequence of Limits
    durations : mapping of str to float [s], optional
    options : EngineOptions, optional
        Base engine options (its measure sharpness is replaced by :meth:`set_sharpness`).
    gradient_mode : {"auto", "reverse", "forward"}
        See :class:`RefineOptions`.
    aggregate : bool
        One constraint per hazard and limit (:class:`RefineOptions`).
    aggregate_sharpness : float [-]
    cache_size : int
        Points whose values and Jacobians are kept.
    """

    def __init__(self, structure: Structure, excitations: Mapping[str, Excitation],
                 limits: Sequence[Limits], *, durations: Mapping[str, float] | None = None,
                 options: EngineOptions | None = None, gradient_mode: str = "auto",
                 aggregate: bool = False, aggregate_sharpness: float = 500.0,
                 cache_size: int = 16) -> None:
        st = structure
        if st.m == 0:
            raise InputError("stage 3 needs a design with at least one device block")
        self.viscous = bool(np.any(st.viscous_c > 0))
        if not self.viscous and st.n_nonlinear != st.m:
            raise InputError("stage 3 sizes either dashpots or model devices, not a mix")
        self.structure = st
        self.excitations = dict(excitations)
        self.durations = dict(durations or {})
        self.base_options = options or EngineOptions()
        self.gradient_mode = gradient_mode
        if gradient_mode not in ("auto", "reverse", "forward"):
            raise InputError(f"gradient_mode {gradient_mode!r}: use 'auto', 'reverse' or "
                             "'forward'")
        self.counts = np.asarray(st.layout.multiplicity, dtype=float)
        self.start = np.array(st.viscous_c, dtype=float) if self.viscous else np.ones(st.m)
        self.weights = self.counts * self.start
        self.controller = HoldActuation(st.actuation_max)
        self.W = st.seismic_weight
        # the rows of g: (hazard, key, measure, channel index, divisor)
        rows, per_hazard = [], {}
        for hz in self.excitations:
            lim = limits_for(hz, limits)
            sel = []
            for key, value in (lim.items() if lim is not None else []):
                meas = MEASURE_OF[key]
                k = st.n if key in ("drift_ratio", "accel_m_s2") else st.m
                if key in ("stroke_m", "force_ratio") and k == 0:
                    continue
                sel.append(meas)
                div = float(value) * (self.W if key == "force_ratio" else 1.0)
                rows += [(hz, key, meas, i, div) for i in range(k)]
            if sel:
                per_hazard[hz] = sel
        if not rows:
            raise InputError("stage 3 needs at least one limit on a hazard of the design")
        self.rows = rows
        self.per_hazard = per_hazard
        self.div = np.array([r[4] for r in rows])
        self.wrt = [f"viscous_c[{j}]" if self.viscous else f"capacity[{j}]"
                    for j in range(st.m)]
        # per hazard: the mode of its gradient (reverse sweeps one seed per channel)
        self.modes = {}
        for hz in per_hazard:
            k = sum(1 for r in rows if r[0] == hz)
            self.modes[hz] = gradient_mode if gradient_mode != "auto" else (
                "forward" if st.m < k and not aggregate else "reverse")
        # the aggregates: one per (hazard, limit), the rows it folds
        self.aggregate = bool(aggregate)
        self.aggregate_sharpness = float(aggregate_sharpness)
        groups: OrderedDict[tuple[str, str], list[int]] = OrderedDict()
        for r, (hz, key, *_) in enumerate(rows):
            groups.setdefault((hz, key), []).append(r)
        self.groups = [(hz, key, np.array(idx)) for (hz, key), idx in groups.items()]
        self.cache_size = int(cache_size)
        self._cache: OrderedDict[bytes, dict] = OrderedDict()
        self.simulations = 0
        self.gradients = 0
        self.trace: list[tuple[float, float, float]] = []
        self.t0 = time.perf_counter()
        self.set_sharpness(self.base_options.measure_options.sharpness)

    # -- setup ---------------------------------------------------------------
    def set_sharpness(self, sharpness: float) -> None:
        """Use KS measures of this sharpness (same compiled graphs; clears the cache)."""
        mo = replace(self.base_options.measure_options, sharpness=float(sharpness))
        self.engine = Engine(self.structure, replace(self.base_options, measures=True,
                                                     raise_on_failure=False,
                                                     measure_options=mo))
        self.sharpness = float(sharpness)
        self.params0 = self.engine.parameters(self.controller)
        self._cache.clear()

    @property
    def n(self) -> int:
        """Number of sizes."""
        return self.structure.m

    @property
    def n_g(self) -> int:
        """Number of constraints (rows, or aggregates with ``aggregate``)."""
        return len(self.groups) if self.aggregate else len(self.rows)

    def sizes(self, x: np.ndarray) -> np.ndarray:
        """One device's size per block at ``x`` [N s/m or -]."""
        return self.start * np.asarray(x, dtype=float).ravel()

    def total(self, x: np.ndarray) -> float:
        """``sum count_j size_j`` [N s/m or devices]."""
        return float(self.weights @ np.asarray(x, dtype=float).ravel())

    def _params(self, x):
        s = self.sizes(x)
        if self.viscous:
            return replace(self.params0, viscous_c=s)
        return replace(self.params0, capacity=s)

    def _divisor(self, x: np.ndarray) -> np.ndarray:
        """Row divisors at ``x`` (a friction device's force is the block's over its scale)."""
        d = self.div.copy()
        if not self.viscous:
            for r, (_, key, _, i, _) in enumerate(self.rows):
                if key == "force_ratio":
                    d[r] *= float(x[i])
        return d

    # -- evaluation ----------------------------------------------------------
    def _entry(self, x: np.ndarray) -> dict:
        key = np.asarray(x, dtype=float).tobytes()
        e = self._cache.get(key)
        if e is None:
            e = {}
            self._cache[key] = e
            while len(self._cache) > self.cache_size:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(key)
        return e

    def _raw(self, x: np.ndarray) -> np.ndarray:
        """Smooth measures of every row at ``x`` (one run per hazard)."""
        x = np.asarray(x, dtype=float).ravel()
        e = self._entry(x)
        if "value" not in e:
            p = self._params(x)
            out = []
            for hz, sel in self.per_hazard.items():
                res = self.engine.run(self.excitations[hz], self.controller, params=p,
                                      duration=self.durations.get(hz))
                self.simulations += 1
                m = res.measures
                vals = {name: np.asarray(getattr(m, name), dtype=float) for name in sel}
                if not res.success:
                    vals = {k: np.full(v.shape, np.nan) for k, v in vals.items()}
                out.append(vals)
            e["value"] = self._stack(out)
            g = e["value"] / self._divisor(x)
            self.trace.append((time.perf_counter() - self.t0, self.total(x),
                               float(np.max(g)) if np.all(np.isfinite(g)) else math.inf))
        return e["value"]

    def _stack(self, per_hazard_values: list[dict]) -> np.ndarray:
        vals = dict(zip(self.per_hazard, per_hazard_values, strict=True))
        return np.array([vals[hz][meas][i] for hz, _, meas, i, _ in self.rows])

    def _raw_jacobian(self, x: np.ndarray) -> np.ndarray:
        """d measure / d x of every row (one gradient per hazard)."""
        x = np.asarray(x, dtype=float).ravel()
        e = self._entry(x)
        if "jac" not in e:
            p = self._params(x)
            blocks = {}
            for hz, sel in self.per_hazard.items():
                gr = self.engine.gradient(self.excitations[hz], self.controller, measures=sel,
                                          wrt=self.wrt, mode=self.modes[hz], params=p,
                                          duration=self.durations.get(hz))
                self.gradients += 1
                jac = gr.jacobian if gr.success else np.full(gr.jacobian.shape, np.nan)
                blocks[hz] = dict(zip(gr.measures, jac * self.start[None, :], strict=True))
            e["jac"] = np.array([blocks[hz][f"{meas}[{i}]"] for hz, _, meas, i, _ in self.rows])
        return e["jac"]

    def ratios(self, x: np.ndarray) -> np.ndarray:
        """``KS / limit`` of every row (channel) at ``x`` [-]."""
        x = np.asarray(x, dtype=float).ravel()
        return self._raw(x) / self._divisor(x)

    def _softmax(self, r: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """Per aggregate: its value and the weights ``softmax(a r)`` of its rows."""
        a, out = self.aggregate_sharpness, []
        for _, _, idx in self.groups:
            v = r[idx]
            if not np.all(np.isfinite(v)):
                out.append((math.nan, np.full(v.size, math.nan)))
                continue
            top = float(np.max(v))
            e = np.exp(a * (v - top))
            out.append((top + math.log(float(np.sum(e))) / a, e / np.sum(e)))
        return out

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """The NLP's ``g`` at ``x`` [-]: :meth:`ratios`, or their aggregates."""
        r = self.ratios(x)
        if not self.aggregate:
            return r
        return np.array([v for v, _ in self._softmax(r)])

    def _row_jacobian_correction(self, x, d, J):
        if not self.viscous:  # the force rows divide by their block's scale
            v = self._raw(x)
            for r, (_, key, _, i, _) in enumerate(self.rows):
                if key == "force_ratio":
                    J[r, i] -= v[r] / (d[r] * float(x[i]))
        return J

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """``d constraints / d x`` (constraints, sizes)."""
        x = np.asarray(x, dtype=float).ravel()
        d = self._divisor(x)
        if self.aggregate:
            return self._aggregate_jacobian(x, d)
        J = self._raw_jacobian(x) / d[:, None]
        return self._row_jacobian_correction(x, d, J)

    def _aggregate_jacobian(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Gradients of the aggregates: one seeded adjoint sweep per hazard (cached)."""
        from mfdopt.simulate.gradients import gradient

        e = self._entry(x)
        if "agg_jac" in e:
            return e["agg_jac"]
        r = self._raw(x) / d
        soft = self._softmax(r)
        # seeds on the raw measures: d G / d raw_i = p_i / d_i
        W = np.zeros((len(self.rows), len(self.groups)))
        for q, ((_, _, idx), (_, p)) in enumerate(zip(self.groups, soft, strict=True)):
            W[idx, q] = p / d[idx]
        G = np.zeros((len(self.groups), self.n))
        p = self._params(x)
        for hz, sel in self.per_hazard.items():
            rows = np.array([k for k, row in enumerate(self.rows) if row[0] == hz])
            cols = np.array([q for q, g in enumerate(self.groups) if g[0] == hz])
            if self.modes[hz] == "forward":
                gr = self.engine.gradient(self.excitations[hz], self.controller, measures=sel,
                                          wrt=self.wrt, mode="forward", params=p,
                                          duration=self.durations.get(hz))
                jac = W[np.ix_(rows, cols)].T @ gr.jacobian
            else:
                # the selection's row order is the rows' order of this hazard
                gr = gradient(self.engine, self.excitations[hz], self.controller,
                              measures=sel, wrt=self.wrt, mode="reverse", params=p,
                              duration=self.durations.get(hz), seeds=W[np.ix_(rows, cols)])
                jac = gr.jacobian
            self.gradients += 1
            G[cols] = jac * self.start[None, :] if gr.success else np.nan
        if not self.viscous:  # force rows: their divisor moves with the block's scale
            v = self._raw(x)
            for r_, (_, key, _, i, _) in enumerate(self.rows):
                if key == "force_ratio":
                    q = int(np.flatnonzero(W[r_])[0]) if np.any(W[r_]) else None
                    if q is not None:
                        G[q, i] -= W[r_, q] * v[r_] / float(x[i])
        e["agg_jac"] = G
        return G

    def binding(self, x: np.ndarray, g: np.ndarray | None = None) -> Binding | None:
        """The row with the largest ratio at ``x`` (``g``: row ratios, default :meth:`ratios`)."""
        g = self.ratios(x) if g is None else g
        if g.size == 0:
            return None
        gg = np.where(np.isfinite(g), g, np.inf)
        r = int(np.argmax(gg))
        hz, key, _, i, _ = self.rows[r]
        what = "story" if key == "drift_ratio" else "floor" if key == "accel_m_s2" \
            else "device block"
        return Binding(hz, key, f"{what} {i + 1}", float(gg[r]))


class _ResponsesJacobian(ca.Callback):
    """Jacobian of :class:`_Responses` (inputs: x and the nominal output)."""

    def __init__(self, name: str, problem: RefineProblem, opts: dict) -> None:
        ca.Callback.__init__(self)
        self.problem = problem
        self.construct(name, opts)

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        p = self.problem
        return ca.Sparsity.dense(p.n, 1) if i == 0 else ca.Sparsity.dense(p.n_g, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.problem.n_g, self.problem.n)

    def eval(self, arg):
        return [ca.DM(self.problem.jacobian(np.asarray(arg[0]).ravel()))]


class _Responses(ca.Callback):
    """``g(x)``: the scaled smooth peaks, simulated by the engine."""

    def __init__(self, name: str, problem: RefineProblem, opts: dict | None = None) -> None:
        ca.Callback.__init__(self)
        self.problem = problem
        self._jac = None  # CasADi does not own Python callbacks: keep a reference
        self.construct(name, opts or {})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.problem.n, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.problem.n_g, 1)

    def eval(self, arg):
        return [ca.DM(self.problem.constraints(np.asarray(arg[0]).ravel()))]

    def has_jacobian(self) -> bool:
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _ResponsesJacobian(name, self.problem, opts)
        return self._jac


def _classify(ipopt_status: str, feasible: bool) -> str:
    if ipopt_status == "Solve_Succeeded" and feasible:
        return "optimal"
    if ipopt_status in _BUDGET:
        return "max_iterations"
    if feasible:
        return "feasible_not_optimal"
    if ipopt_status in _INFEASIBLE:
        return "infeasible"
    return "failed"


def refine_sizes(
    structure: Structure,
    excitations: Mapping[str, Excitation],
    limits: Sequence[Limits],
    *,
    durations: Mapping[str, float] | None = None,
    budget: int | None = None,
    options: RefineOptions | None = None,
    engine: EngineOptions | None = None,
    progress=None,
) -> RefineResult:
    """Least total capacity meeting the smooth peak limits of every hazard (module docstring).

    Parameters
    ----------
    structure : Structure
        The placed design at its start sizes: dashpots
        (:func:`~mfdopt.simulate.structure.build_structure` with ``viscous_c``)
        or model devices held at full actuation.
    excitations : mapping of str to Excitation
        Hazard spec -> loads.
    limits : sequence of Limits
    durations : mapping of str to float [s], optional
    budget : int, optional
        Most catalogue devices (friction designs: ``sum count_j x_j <= budget``).
    options : RefineOptions, optional
    engine : EngineOptions, optional
    progress : callable, optional
        ``progress(text)`` after each sharpness value.

    Returns
    -------
    RefineResult
    """
    o = options or RefineOptions()
    t0 = time.perf_counter()
    prob = RefineProblem(structure, excitations, limits, durations=durations, options=engine,
                         gradient_mode=o.gradient_mode, aggregate=o.aggregate,
                         aggregate_sharpness=o.aggregate_sharpness)
    n = prob.n
    lbx, ubx = np.full(n, o.min_scale), np.full(n, o.max_scale)
    x = np.ones(n)
    total0 = prob.total(x)
    stages: list[dict] = []
    iters = 0

    def result(x, g, status, solver_status, message, binding=None):
        feas = bool(np.all(np.isfinite(g)) and np.max(g) <= 1.0 + o.constr_viol_tol)
        return RefineResult(np.asarray(x, float), prob.sizes(x), prob.total(x), total0, g,
                            binding or prob.binding(x, g), feas, status, solver_status, message,
                            status in ("optimal", "feasible_not_optimal"), iters,
                            prob.simulations, prob.gradients, time.perf_counter() - t0,
                            stages, prob.trace)

    # the largest sizes allowed: a drift or stroke limit they miss (responses that fall as the
    # devices grow) is taken as out of reach; accelerations and forces may rise with the
    # sizes, so their limits are left to IPOPT
    prob.set_sharpness(o.sharpness[-1])
    g_hi = prob.ratios(ubx)
    if not np.all(np.isfinite(g_hi)):
        return result(ubx, g_hi, "failed", "",
                      "stage 3: the simulation at the largest allowed sizes failed")
    falls = np.array([r[1] in ("drift_ratio", "stroke_m") for r in prob.rows])
    if np.any(falls & (g_hi > 1.0 + o.constr_viol_tol)):
        bd = prob.binding(ubx, np.where(falls, g_hi, -1.0))
        return result(ubx, g_hi, "infeasible", "",
                      f"infeasible: {bd.key} under {bd.hazard} ({bd.channel}) stays at "
                      f"{bd.ratio:.3f} x its limit (smooth peak) with every size at "
                      f"{o.max_scale:g} x its start; relax the limit or allow more devices",
                      bd)
    X = ca.MX.sym("x", n)
    w = prob.weights / total0
    f = ca.dot(ca.DM(w), X)
    status, solver_status = "failed", ""

    def solve(s: float, x: np.ndarray):
        nonlocal iters
        prob.set_sharpness(s)
        cb = _Responses(f"mfdopt_refine_g_{len(stages)}", prob)
        gx = cb(X)
        lbg, ubg = [-np.inf] * prob.n_g, [1.0] * prob.n_g
        if budget is not None and not prob.viscous:
            gx = ca.vertcat(gx, ca.dot(ca.DM(prob.counts), X) / float(budget))
            lbg.append(-np.inf)
            ubg.append(1.0)
        solver = ca.nlpsol(f"mfdopt_refine_{len(stages)}", "ipopt", {"x": X, "f": f, "g": gx},
                           o.solver_options())
        sol = solver(x0=x, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        st = solver.stats()
        solver_status = str(st.get("return_status", ""))
        it = int(st.get("iter_count", 0))
        iters += it
        xs = np.clip(np.asarray(sol["x"], dtype=float).ravel(), lbx, ubx)
        g = prob.ratios(xs)
        feas = bool(np.all(np.isfinite(g)) and np.max(g) <= 1.0 + o.constr_viol_tol)
        status = _classify(solver_status, feas)
        stages.append({"sharpness": s, "solver_status": solver_status, "iterations": it,
                       "total": prob.total(xs), "max_ratio": float(np.max(g)),
                       "status": status})
        if progress is not None:
            progress(f"stage 3, sharpness {s:g}: {solver_status}, {it} iterations, total "
                     f"{prob.total(xs):.4g} ({100 * prob.total(xs) / total0:.1f}% of the start),"
                     f" largest KS/limit {np.max(g):.4f}")
        keep = np.all(np.isfinite(xs)) and (feas or status != "failed")
        return (xs if keep else x), status, solver_status

    for s in o.sharpness:
        x, status, solver_status = solve(s, x)
    if status not in ("optimal", "infeasible") and o.continuation:
        # as needed: the smoother problems first, each from the previous solution
        for s in (*o.continuation, o.sharpness[-1]):
            x, status, solver_status = solve(s, x)
    g = prob.ratios(x)  # cached: the last sharpness's value at the point kept
    bd = prob.binding(x, g)
    head = {"optimal": "optimal", "feasible_not_optimal": "feasible, not optimal",
            "max_iterations": "stopped at the iteration or time budget",
            "infeasible": "infeasible", "failed": "failed"}[status]
    msg = (f"{head} (IPOPT {solver_status}); total {prob.total(x):.4g} = "
           f"{100 * prob.total(x) / total0:.1f}% of the start; binding {bd.key} under "
           f"{bd.hazard} ({bd.channel}) at {100 * bd.ratio:.1f}% of its limit (smooth peak)")
    return result(x, g, status, solver_status, msg)


def round_counts(counts: np.ndarray, x: np.ndarray, tolerance: float = 0.05) -> np.ndarray:
    """Whole catalogue devices per block from refined scales: ``ceil(count x - tolerance)``.

    Parameters
    ----------
    counts : array of int (m,)
        Devices per block of the refined structure.
    x : array (m,) [-]
        Refined capacity scale of one device per block.
    tolerance : float [devices]
        A block within ``tolerance`` above a whole number is rounded down (its
        small deficit is left to the verification).

    Returns
    -------
    ndarray of int (m,)
        May hold zeros (the block is dropped).
    """
    k = np.asarray(counts, dtype=float) * np.asarray(x, dtype=float)
    return np.maximum(np.ceil(k - tolerance), 0).astype(int)
