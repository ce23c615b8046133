"""The staged design of a design file: size (convex), place (MILP), refine (NLP), verify.

:func:`run_design` chains

1. :func:`mfdopt.design.convex.size_viscous` on the candidate stories (linear
   viscous sizing on the linear model);
2. :func:`mfdopt.design.placement.place_devices`: whole device counts per
   story under the budget;
3. :func:`mfdopt.design.refine.refine_sizes` (skipped with ``refine=False``):
   the counts of stage 2 stay fixed and one continuous size per placed block
   is refined on the time histories of every hazard with the real devices
   (IPOPT, engine gradients);
4. :func:`mfdopt.design.verify.verify_design` on the engine (viscous designs
   as dashpots; friction designs as their model devices at full actuation):
   true peaks, the verdict;

and :func:`write_result` writes the layout file of
:mod:`mfdopt.design.layout_io`.

How counts and sizes combine
----------------------------
*Viscous designs*: the refined coefficient of one device per block is the
design (written as ``[viscous] c_N_s_m``); the counts are stage 2's.
*Friction designs*: a layout holds catalogue devices only (a parameter set
such as ``mfd-200kN``), so the refined capacity scale ``x_j`` of the
``count_j`` devices of a block is turned back into whole devices,
``ceil(count_j x_j - 0.05)`` (:func:`mfdopt.design.refine.round_counts`);
a block rounded to zero is dropped, and a rounded design over the budget
is not used. Stage 4 verifies the rounded design.
The refined design replaces stage 2's only when it meets every smooth limit
(:attr:`RefineResult.feasible`); otherwise stage 2's design is verified and
the refinement's status says why.

Status
------
``optimal``: verified feasible, and the refinement converged (IPOPT
``Solve_Succeeded``) to the design that was verified (viscous; a rounded
friction design is at best ``feasible``). It is a local optimum of the
continuous sizes at stage 2's counts for the smooth peaks, not a global one
over counts. ``feasible``: verified, not shown optimal. ``infeasible``:
verification misses a limit (the binding one is named).
``sizing_failed``, ``placement_failed``, ``verification_failed``: a stage
failed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mfdopt.design.convex import ConvexOptions, SizingResult, size_viscous
from mfdopt.design.layout_io import write_design
from mfdopt.design.placement import PlacementResult, friction_device_coefficients, place_devices
from mfdopt.design.refine import RefineOptions, RefineResult, refine_sizes, round_counts
from mfdopt.design.spec import DesignSpec
from mfdopt.design.verify import Verification, verify_design
from mfdopt.errors import InputError
from mfdopt.models.layout import Layout, uniform_layout
from mfdopt.simulate.engine import EngineOptions
from mfdopt.simulate.structure import build_structure

__all__ = ["DesignResult", "candidate_layout", "run_design", "write_result"]


@dataclass(frozen=True, eq=False)
class DesignResult:
    """Outcome of :func:`run_design`; later stages are None when an earlier one failed.

    Attributes
    ----------
    spec : DesignSpec
    candidates : Layout
    c_device : ndarray (m,) [N s/m]
        One device's (equivalent) coefficient per candidate block.
    sizing : SizingResult
    placement : PlacementResult or None
        None when stage 1 failed; kept (not successful) when stage 2 failed.
    layout : Layout or None
        The design that was verified (stage 2's, or stage 3's when it was used).
    viscous_c : ndarray or None [N s/m]
        One device's coefficient per block of ``layout`` (viscous designs).
    verification : Verification or None
    status : str
        ``"optimal"``, ``"feasible"``, ``"infeasible"`` (verification fails a
        limit), ``"sizing_failed"``, ``"placement_failed"`` or
        ``"verification_failed"`` (module docstring).
    message : str
    success : bool
        True when the verified design meets every limit.
    refinement : RefineResult or None
        Stage 3 (None when skipped or not reached).
    refined : bool
        ``layout`` and ``viscous_c`` are stage 3's.
    """

    spec: DesignSpec
    candidates: Layout
    c_device: np.ndarray
    sizing: SizingResult
    placement: PlacementResult | None
    layout: Layout | None
    viscous_c: np.ndarray | None
    verification: Verification | None
    status: str
    message: str
    success: bool
    refinement: RefineResult | None = None
    refined: bool = False

    @property
    def stage_status(self) -> dict[str, str]:
        """Status per stage: ``convex``, ``milp``, ``refine``, ``verify`` ("skipped", "not run")."""
        out = {"convex": self.sizing.status.status}
        pl = self.placement
        out["milp"] = pl.status.status if pl is not None else "not run"
        rf = self.refinement
        out["refine"] = rf.status if rf is not None else (
            "skipped" if pl is not None and pl.success else "not run")
        out["verify"] = self.verification.status if self.verification is not None \
            else "not run"
        return out

    @property
    def total_capacity(self) -> tuple[float, str]:
        """``sum count_j c_j`` [N s/m] (viscous) or the device count (friction), with the unit."""
        if self.layout is None:
            return 0.0, "N s/m" if self.spec.kind == "viscous" else "devices"
        k = np.asarray(self.layout.multiplicity, dtype=float)
        if self.viscous_c is not None:
            return float(k @ self.viscous_c), "N s/m"
        return float(k.sum()), "devices"


def candidate_layout(spec: DesignSpec, n_stories: int) -> Layout:
    """One candidate block per allowed story, with the file's brace and device."""
    stories = spec.stories if spec.stories is not None else tuple(range(1, n_stories + 1))
    bad = [s for s in stories if s > n_stories]
    if bad:
        raise InputError(f"{spec.source}: [placement] story {bad[0]} is out of range; the "
                         f"building has stories 1..{n_stories}")
    return uniform_layout(stories, 1, spec.brace, angles=spec.angles, theta=spec.theta,
                          params=spec.params, name=f"{spec.name}-candidates")


def run_design(spec: DesignSpec, *, convex: ConvexOptions | None = None,
               engine: EngineOptions | None = None, refine: bool = True,
               refine_options: RefineOptions | None = None, progress=None) -> DesignResult:
    """Stages 1 to 4 of a design file (see the module docstring).

    Parameters
    ----------
    spec : DesignSpec
    convex : ConvexOptions, optional
    engine : EngineOptions, optional
    refine : bool
        Run stage 3.
    refine_options : RefineOptions, optional
    progress : callable, optional
        ``progress(text)`` during stage 3.

    Returns
    -------
    DesignResult
    """
    from mfdopt.models.building_io import load_building
    from mfdopt.simulate.scenarios import hazard_excitation

    b, _ = load_building(spec.building)
    cand = candidate_layout(spec, b.n_stories)
    exc, dur = {}, {}
    for h in spec.hazards:
        e, T, _, _ = hazard_excitation(h, b, duration=spec.duration, seed=spec.seed,
                                       scale=spec.scale)
        exc[h], dur[h] = e, T
    if spec.kind == "viscous":
        cdev = np.full(cand.n_devices, float(spec.c_device))
    else:
        cdev = friction_device_coefficients(b, cand, spec.stroke)
    sz = size_viscous(b, cand, excitations=exc, limits=spec.limits, durations=dur,
                      options=convex)
    none = dict(placement=None, layout=None, viscous_c=None, verification=None)
    if not sz.success:
        return DesignResult(spec, cand, cdev, sz, status="sizing_failed", success=False,
                            message=f"stage 1: {sz.message}", **none)
    pl = place_devices(sz, cdev, max_count=spec.max_per_story, budget=spec.budget,
                       objective=spec.objective, modes=spec.modes)
    if not pl.success:
        return DesignResult(spec, cand, cdev, sz, pl, None, None, None, "placement_failed",
                            f"stage 2: {pl.message}", False)
    lay = pl.layout(cand, params=spec.params, name=spec.name,
                    description=f"mfdopt design {spec.name}: {pl.total_devices} devices")
    placed = pl.counts > 0
    vc = cdev[placed] if spec.kind == "viscous" else None
    rr, refined = None, False
    if refine and lay.n_devices:
        st0 = build_structure(b, lay, viscous_c=vc)
        rr = refine_sizes(st0, exc, spec.limits, durations=dur, options=refine_options,
                          engine=engine, budget=spec.budget if vc is None else None,
                          progress=progress)
        k = round_counts(lay.multiplicity, rr.x) if vc is None else None
        over = k is not None and spec.budget is not None and int(k.sum()) > spec.budget
        if rr.feasible and not over:
            refined = True
            if vc is not None:
                vc = rr.sizes
                lay = replace(lay, description=f"mfdopt design {spec.name}: "
                              f"{lay.total_devices} devices, sizes refined on time histories")
            else:
                keep = [replace(p, count=int(c)) for p, c in zip(lay.placements, k, strict=True)
                        if c > 0]
                lay = replace(lay, placements=tuple(keep),
                              description=f"mfdopt design {spec.name}: {int(k.sum())} devices "
                              "(refined on time histories, rounded up to whole devices)")
    ver = verify_design(b, lay, exc, spec.limits, viscous_c=vc, durations=dur, options=engine)
    if ver.status == "failed":
        status = "verification_failed"
    elif ver.status == "feasible" and refined and vc is not None and rr.status == "optimal":
        status = "optimal"
    else:
        status = ver.status
    s3 = "" if rr is None else f"; refinement: {rr.status}"
    if rr is not None and not refined:
        s3 += (f" (rounded up to {int(k.sum())} devices, over the budget of {spec.budget}:"
               " stage 2 verified)" if over and rr.feasible else " (not used: stage 2 verified)")
    return DesignResult(spec, cand, cdev, sz, pl, lay, vc, ver, status,
                        f"{lay.total_devices} devices{s3}; verification: {ver.message}",
                        ver.feasible, rr, refined)


def write_result(result: DesignResult, path: str | Path) -> Path:
    """Write the placed design of ``result`` as a layout file (with its provenance).

    Parameters
    ----------
    result : DesignResult
        With a placement.
    path : str or Path

    Returns
    -------
    Path
    """
    if result.layout is None or result.placement is None:
        raise InputError(f"design {result.spec.name!r} has no placed layout to write "
                         f"({result.status}: {result.message})")
    total, unit = result.total_capacity
    info = {
        "stage": "verified" if result.verification is not None else "placed",
        "status": result.status,
        "refine_status": result.stage_status["refine"],
        "refined": result.refined,
        "total_devices": result.layout.total_devices,
        "total_capacity": total,
        "total_unit": unit,
        "convex_total_c_N_s_m": float(np.sum(result.sizing.c)),
        "zeta_placed": [float(z) for z in result.placement.zeta],
        "message": result.message,
    }
    if result.verification is not None and result.verification.binding is not None:
        bd = result.verification.binding
        info.update(binding_key=bd.key, binding_hazard=bd.hazard, binding_ratio=bd.ratio)
    # what the design was made for, so that a report can re-run its verification
    # (read back by mfdopt.report.design_data.read_design_result)
    sp = result.spec
    info.update(hazards=list(sp.hazards), seed=int(sp.seed))
    if sp.scale:
        info["scale"] = sp.scale
    if sp.duration is not None:
        info["duration_s"] = float(sp.duration)
    lims = [(lm.hazard, k, float(v)) for lm in sp.limits for k, v in lm.items()]
    info.update(limit_hazards=[h for h, _, _ in lims], limit_keys=[k for _, k, _ in lims],
                limit_values=[v for _, _, v in lims])
    return write_design(path, result.layout, viscous_c=result.viscous_c,
                        building=result.spec.building, info=info)
