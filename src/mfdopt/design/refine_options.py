"""Options and result of design stage 3 (:func:`mfdopt.design.refine_solve.refine_sizes`).

The IPOPT options a solve is given are :meth:`RefineOptions.solver_options`;
:class:`RefineResult` is what a solve returns, stopped or not (module
docstring of :mod:`mfdopt.design.refine_solve` for the statuses).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mfdopt.design.refine_problem import Binding, RefineProblem
from mfdopt.errors import InputError

__all__ = ["RefineOptions", "RefineResult"]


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
        IPOPT iterations per solve (each sharpness value and each bias update).
    tol : float
        IPOPT ``tol`` (scaled problem: objective and constraints are O(1)); with
        bias updates of the aggregates, ``max(tol, bias_tol)``: the raised
        limits are only known to ``bias_tol``.
    constr_viol_tol : float
        IPOPT ``constr_viol_tol``: allowed excess of a constraint over its
        bound. It is taken inside the limits: IPOPT's bounds are ``1 -
        constr_viol_tol`` (module docstring of
        :mod:`mfdopt.design.refine_solve`), and a point meets the limits when
        every ``KS / limit`` is at most 1.
    acceptable_tol : float
        IPOPT ``acceptable_tol``.
    max_wall_s : float [s]
        Wall-clock budget of the whole refinement: each IPOPT solve gets what
        is left of it as its ``max_wall_time`` (unless ``ipopt`` sets one), and
        no further solve starts once it is spent.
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
    round_tolerance : float [devices]
        Rounding of continuous device counts to whole devices by the design
        pipeline, ``ceil(x - round_tolerance)`` (:func:`mfdopt.design.refine.whole_devices`).
    history : int
        IPOPT ``limited_memory_max_history``: pairs kept by the quasi-Newton
        Hessian (0: the number of sizes, at least 6, IPOPT's own default;
        module docstring, "Quasi-Newton memory").
    bias_updates : int
        With ``aggregate``: most re-solves with each aggregate's limit raised
        by its bias at the last solution (module docstring, "Bias of the
        aggregates"; 0: none, the limits stay 1).
    bias_tol : float [-]
        The raise has settled when it changes by at most this between two
        solutions (and the rows meet their limits): the binding rows are then
        within ``bias_tol`` of their limit.
    warm_start : bool
        Re-solves of the bias updates start at the last solution's
        multipliers (IPOPT ``warm_start_init_point``, ``mu_init`` 1e-5).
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
    round_tolerance: float = 0.05
    history: int = 0
    bias_updates: int = 3
    bias_tol: float = 1e-3
    warm_start: bool = True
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
        for name in ("tol", "constr_viol_tol", "acceptable_tol", "max_wall_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"refine {name} {v!r}: give a positive number")
        if self.history < 0 or self.bias_updates < 0:
            raise InputError(f"refine history {self.history!r}, bias_updates "
                             f"{self.bias_updates!r}: need whole numbers >= 0")
        if not (math.isfinite(self.bias_tol) and self.bias_tol > 0):
            raise InputError(f"refine bias_tol {self.bias_tol!r}: give a positive number")
        if not (0 <= self.round_tolerance < 1):
            raise InputError(f"refine round_tolerance {self.round_tolerance!r}: need "
                             "0 <= round_tolerance < 1 [devices]")

    def solver_options(self, n: int = 0) -> dict:
        """The options given to ``casadi.nlpsol(..., "ipopt", options)`` (``n`` sizes)."""
        ip = {"hessian_approximation": "limited-memory", "tol": self.tol,
              "limited_memory_max_history": int(self.history or max(n, 6)),
              "constr_viol_tol": self.constr_viol_tol, "acceptable_tol": self.acceptable_tol,
              "max_iter": int(self.max_iter), "max_wall_time": float(self.max_wall_s),
              "print_level": int(self.print_level), "sb": "yes",
              "nlp_scaling_method": "none",  # the problem is scaled by construction
              "mu_strategy": "adaptive"}
        ip.update(self.ipopt)
        return {"ipopt": ip, "print_time": False}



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
        Every smooth limit met at ``x`` (every ``KS / limit`` at most 1).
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
        Per IPOPT solve: ``sharpness``, ``solver_status``, ``iterations``, ``total``,
        ``max_ratio``, ``status`` and ``limit_raise`` (per aggregate, the raise of its
        limit, module docstring).
    trace : list of tuple
        ``(wall_s, total, max ratio)`` at every new point simulated.
    x0 : ndarray (m,) or None [-]
        The start.
    problem : RefineProblem or None
        The problem solved (at the last sharpness), to evaluate other points
        such as a rounded design (:meth:`RefineProblem.ratios`).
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
    x0: np.ndarray | None = None
    problem: RefineProblem | None = None
