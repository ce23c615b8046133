"""The staged design of a design file: size (convex), place (MILP), verify, write.

Stage 3 (time-history refinement with exact gradients) is not here yet: it
waits for the differentiable engine. :func:`run_design` chains

1. :func:`mfdopt.design.convex.size_viscous` on the candidate stories,
2. :func:`mfdopt.design.placement.place_devices` with the file's device,
3. :func:`mfdopt.design.verify.verify_design` on the engine (viscous designs
   as dashpots; friction designs as their model devices at full actuation),

and :func:`write_result` writes the layout file of
:mod:`mfdopt.design.layout_io`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mfdopt.design.convex import ConvexOptions, SizingResult, size_viscous
from mfdopt.design.layout_io import write_design
from mfdopt.design.placement import PlacementResult, friction_device_coefficients, place_devices
from mfdopt.design.spec import DesignSpec
from mfdopt.design.verify import Verification, verify_design
from mfdopt.errors import InputError
from mfdopt.models.layout import Layout, uniform_layout
from mfdopt.simulate.engine import EngineOptions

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
    layout : Layout or None
        The placed design.
    viscous_c : ndarray or None [N s/m]
        One device's coefficient per placed block (viscous designs).
    verification : Verification or None
    status : str
        ``"feasible"``, ``"infeasible"`` (verification fails a limit),
        ``"sizing_failed"``, ``"placement_failed"`` or ``"verification_failed"``.
    message : str
    success : bool
        True when the verified design meets every limit.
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
               engine: EngineOptions | None = None) -> DesignResult:
    """Stages 1, 2 and 4 of a design file (see the module docstring).

    Parameters
    ----------
    spec : DesignSpec
    convex : ConvexOptions, optional
    engine : EngineOptions, optional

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
        return DesignResult(spec, cand, cdev, sz, status="placement_failed", success=False,
                            message=f"stage 2: {pl.message}", **none)
    lay = pl.layout(cand, params=spec.params, name=spec.name,
                    description=f"mfdopt design {spec.name}: {pl.total_devices} devices")
    placed = pl.counts > 0
    vc = cdev[placed] if spec.kind == "viscous" else None
    ver = verify_design(b, lay, exc, spec.limits, viscous_c=vc, durations=dur, options=engine)
    status = ver.status if ver.status != "failed" else "verification_failed"
    return DesignResult(spec, cand, cdev, sz, pl, lay, vc, ver, status,
                        f"{pl.total_devices} devices; verification: {ver.message}",
                        ver.feasible)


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
    info = {
        "stage": "verified" if result.verification is not None else "placed",
        "status": result.status,
        "total_devices": result.placement.total_devices,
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
