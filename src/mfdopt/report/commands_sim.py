"""CLI implementations of ``simulate``, ``building show`` and ``hazard show``.

Register them with :func:`add_parsers` (called from :mod:`mfdopt.cli`).

Hazard specs (``--hazard``)
---------------------------
``wind``
    Multi-point wind (:func:`mfdopt.hazards.wind.wind_floor_forces`) with the
    site preset of the building (``tall``: :func:`boston_tall`, ``short``:
    :func:`shizuoka_short`, any other building: ``WindParams()`` defaults),
    600 s at 10 Hz unless ``--duration`` is given, seed ``--seed``.
``blast``
    The Oklahoma City scenario (:func:`mfdopt.hazards.blast.oklahoma_city`)
    on the building's facade; the run lasts ``max(1 s, 5 T1)`` unless
    ``--duration`` is given.
``eq:NAME_OR_PATH``
    A shipped record (:data:`mfdopt.hazards.ground_motion.SHIPPED`) or a
    record file (:func:`mfdopt.hazards.ground_motion.read_record`);
    ``--scale design`` scales it to the ASCE 7 design spectrum of the
    building's site over 0.2-1.5 T1 (:func:`scale_to_spectrum`).

Site data [OURS]
----------------
Building files carry no site data yet, so the sites are kept here, per
building name (:data:`SITES`): ASCE 7-16 mapped values ``Ss``, ``S1`` [g],
the site class and the facade width [m] that wind and blast load.

* ``tall`` (Boston, MA): Ss = 0.217 g, S1 = 0.069 g (ASCE 7-16 values for
  Boston, as read from the ASCE 7 Hazard Tool for downtown; check for a real
  design), site class D; facade 40 m (the 40 m x 35 m plate of the building
  file);
* ``short`` (Shizuoka City, Japan): ASCE 7 does not map Japan; Ss = 1.5 g,
  S1 = 0.6 g, site class D stand in for a high-seismicity site; facade 30 m;
* ``dyke3`` (laboratory model): the defaults, facade 0.3 m.

Defaults for any other building: Ss = 1.5 g, S1 = 0.6 g, site class D (a
high-seismicity site), facade width ``sqrt(mean floor mass / 1000 kg/m^2)``
(a square plate at 1 t/m^2, the rule used for the shipped buildings).

Outputs
-------
``--out run.parquet``: one row per time step, columns of
:meth:`mfdopt.simulate.engine.SimulationResult.columns` (SI units in the
names), written to a temporary file and renamed; the file's metadata holds
the building, hazard, control case, step and the indices. ``--json`` prints
``{"indices": {"J1": ..., "J2": ..., "J3": ..., "J4": ...},
"peak_drift_ratio": ..., "peak_accel_m_s2": ..., "wall_s": ...}`` as the last
line of stdout, ``wall_s`` being the wall time of the whole command [s]. The
J indices need the uncontrolled building under the same hazard, so that run
is always made first; the viscous case also runs passive-on first to take its
peak strokes as the design stroke amplitudes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mfdopt.errors import InputError

__all__ = ["SITES", "Site", "add_parsers", "hazard_excitation", "site_of"]


@dataclass(frozen=True)
class Site:
    """Seismic site and facade of a building [OURS, see the module docstring].

    Attributes
    ----------
    Ss, S1 : float [g]
        ASCE 7 mapped MCE_R spectral accelerations.
    site_class : str
        ASCE 7 site class.
    facade_width : float or None [m]
        Width loaded by wind and blast; None: from the floor mass.
    wind : str
        Wind preset: "boston_tall", "shizuoka_short" or "generic".
    """

    Ss: float = 1.5
    S1: float = 0.6
    site_class: str = "D"
    facade_width: float | None = None
    wind: str = "generic"


#: sites of the shipped buildings
SITES = {
    "tall": Site(Ss=0.217, S1=0.069, site_class="D", facade_width=40.0, wind="boston_tall"),
    "short": Site(Ss=1.5, S1=0.6, site_class="D", facade_width=30.0, wind="shizuoka_short"),
    "dyke3": Site(facade_width=0.3),
}

CONTROL_CASES = ("uncontrolled", "passive-off", "passive-on", "viscous")


def site_of(building) -> Site:
    """Site of a building: :data:`SITES` by name, else the defaults."""
    return SITES.get(building.name, Site())


def _facade_width(building, site: Site) -> float:
    if site.facade_width is not None:
        return float(site.facade_width)
    return float(np.sqrt(np.mean(building.masses) / 1000.0))


def _eq_record(spec: str):
    from mfdopt.hazards.ground_motion import SHIPPED, load_shipped, read_record

    if spec in SHIPPED:
        return load_shipped(spec)
    p = Path(spec).expanduser()
    if not p.is_file():
        raise InputError(
            f"--hazard eq:{spec}: no shipped record of that name and no such file; use one of "
            f"{', '.join(SHIPPED)} or a record file"
        )
    return read_record(p)


def hazard_excitation(spec: str, building, *, duration: float | None = None, seed: int = 0,
                      scale: str | None = None):
    """Excitation of a hazard spec for a building.

    Parameters
    ----------
    spec : str
        ``wind``, ``blast`` or ``eq:NAME_OR_PATH``.
    building : ShearBuilding
    duration : float [s], optional
        Length of the run (and of a generated wind series).
    seed : int
        Seed of the wind phases.
    scale : {None, "design"}
        Scale a record to the site's design spectrum.

    Returns
    -------
    excitation : Excitation
    duration : float [s]
        Length of the run.
    info : dict
        What was generated (for reports and file metadata).
    load : WindLoad or BlastLoad or GroundMotion
        The hazard object itself (for plots).
    """
    from mfdopt.hazards import (
        WindParams,
        blast_floor_forces,
        boston_tall,
        oklahoma_city,
        scale_to_spectrum,
        shizuoka_short,
        tributary_areas,
        wind_floor_forces,
    )
    from mfdopt.models.building import modal_analysis
    from mfdopt.simulate.engine import Excitation

    site = site_of(building)
    z = building.floor_elevations
    T1 = float(modal_analysis(building).periods[0])
    if duration is not None and not (np.isfinite(duration) and duration > 0):
        raise InputError(f"--duration {duration!r}: give a positive number of seconds")
    if scale not in (None, "design"):
        raise InputError(f"--scale {scale!r}: only 'design' is supported")
    if spec == "wind":
        presets = {"boston_tall": boston_tall, "shizuoka_short": shizuoka_short}
        params = presets.get(site.wind, lambda **kw: WindParams(**kw))()
        if duration is not None:
            params = replace(params, duration=float(duration))
        width = _facade_width(building, site)
        load = wind_floor_forces(z, tributary_areas(z, width), params, seed=seed)
        exc = Excitation(load.time, floor_forces=load.force, name=f"wind {params.name}")
        info = {"hazard": "wind", "preset": params.name, "seed": seed, "facade_width_m": width,
                "dt_s": params.dt}
        return exc, float(load.time[-1]), info, load
    if spec == "blast":
        width = _facade_width(building, site)
        T = float(duration) if duration is not None else max(1.0, 5.0 * T1)
        params = oklahoma_city(facade_width=width)
        load = blast_floor_forces(z, None, params, duration=min(T, 1.0))
        exc = Excitation(load.time - load.time[0], floor_forces=load.force,
                         name=f"blast {params.name}")
        info = {"hazard": "blast", "preset": params.name, "facade_width_m": width}
        return exc, T, info, load
    if spec.startswith("eq:"):
        rec = _eq_record(spec[3:])
        factor = 1.0
        if scale == "design":
            factor, _ = scale_to_spectrum(rec, (site.Ss, site.S1, site.site_class), T1)
            rec = rec.scaled(factor)
        exc = Excitation(rec.time - rec.time[0], ground_accel=rec.accel, name=rec.name)
        T = float(duration) if duration is not None else float(rec.time[-1] - rec.time[0])
        info = {"hazard": "earthquake", "record": rec.name, "scale_factor": factor,
                "Ss_g": site.Ss, "S1_g": site.S1, "site_class": site.site_class}
        return exc, T, info, rec
    raise InputError(f"unknown hazard {spec!r}; use wind, blast or eq:NAME_OR_PATH")


# ---------------------------------------------------------------------------
# simulate
# ---------------------------------------------------------------------------


def _write_parquet(path: Path, columns: dict[str, np.ndarray], meta: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.table({k: np.asarray(v, dtype=float) for k, v in columns.items()})
    table = table.replace_schema_metadata({"mfdopt": json.dumps(meta)})
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _run(structure, excitation, controller, duration, label, progress):
    from mfdopt.simulate.engine import Engine, EngineOptions

    eng = Engine(structure, EngineOptions())
    h, _ = eng.step_sizes()
    steps = int(math.ceil(duration / h))
    show = progress and steps > 20000
    if progress:
        print(f"mfdopt simulate: {label}: {steps} steps of {h * 1e3:.3g} ms", file=sys.stderr,
              flush=True)
    opts = EngineOptions(progress=show, raise_on_failure=True)  # exit 2 on divergence
    r = Engine(structure, opts).run(excitation, controller, duration=duration)
    return replace(r, controller=label)


def cmd_simulate(args: argparse.Namespace) -> int:
    """``mfdopt simulate``: one hazard, one control case; indices, parquet, plots."""
    from mfdopt.control.passive import passive_case
    from mfdopt.design.indices import performance_indices, response_peaks
    from mfdopt.models.building_io import load_building
    from mfdopt.simulate.structure import build_structure

    t0 = time.perf_counter()
    if args.control not in CONTROL_CASES:
        raise InputError(f"unknown control {args.control!r}; use {', '.join(CONTROL_CASES)}")
    building, layout = load_building(args.building)
    if args.control != "uncontrolled" and layout is None:
        raise InputError(
            f"building {building.name!r} has no damper layout; add [[damper]] tables or use "
            "--control uncontrolled"
        )
    exc, duration, info, _ = hazard_excitation(
        args.hazard, building, duration=args.duration, seed=args.seed, scale=args.scale
    )
    out = Path(args.out)
    if out.suffix != ".parquet":
        raise InputError(f"--out {out}: give a .parquet file name")
    progress = not args.quiet
    structure = build_structure(building, layout)
    unc_st, _ = passive_case("uncontrolled", structure)
    unc = _run(unc_st, exc, None, duration, "uncontrolled", progress)
    if args.control == "uncontrolled":
        res = unc
    elif args.control == "viscous":
        on_st, on_ctrl = passive_case("passive-on", structure)
        on = _run(on_st, exc, on_ctrl, duration, "passive-on (design strokes)", progress)
        X = response_peaks(on).peak_stroke
        v_st, _ = passive_case("viscous", structure, np.maximum(X, 1e-6))
        res = _run(v_st, exc, None, duration, "viscous", progress)
    else:
        c_st, ctrl = passive_case(args.control, structure)
        res = _run(c_st, exc, ctrl, duration, args.control, progress)
    ind = performance_indices(res, unc)
    pk = ind.controlled
    meta = {
        "building": building.name,
        "hazard": args.hazard,
        "control": args.control,
        "dt_s": res.dt,
        "dt_control_s": res.dt_control,
        "indices": ind.as_dict(),
        **{k: v for k, v in info.items() if k != "hazard"},
    }
    _write_parquet(out, res.columns(), meta)
    if args.plot:
        from mfdopt.report.simulation_plots import write_all

        write_all(res, args.plot, reference=unc if res is not unc else None)
    wall = time.perf_counter() - t0
    if not args.json:
        print(f"building {building.name}, hazard {args.hazard}, control {args.control}: "
              f"{res.time.size - 1} steps of {res.dt * 1e3:.3g} ms, {wall:.2f} s wall")
        print(f"  J1 = {ind.J1:.4f}  J2 = {ind.J2:.4f}  J3 = {ind.J3:.4f}  J4 = {ind.J4:.4g}")
        print(f"  peak drift ratio {100 * pk.peak_drift_ratio:.4g} % (story "
              f"{int(np.argmax(pk.peak_drift_ratio_per_story)) + 1}), peak absolute "
              f"acceleration {pk.peak_accel:.4g} m/s^2")
        if res.structure.m:
            print(f"  peak device force {pk.peak_device_force.max() / 1e3:.4g} kN, peak stroke "
                  f"{1e3 * pk.peak_stroke.max():.4g} mm, energy dissipated "
                  f"{pk.energy_dissipated / 1e3:.4g} kJ")
        print(f"  wrote {out}")
    else:
        print(json.dumps({
            "indices": ind.as_dict(),
            "peak_drift_ratio": pk.peak_drift_ratio,
            "peak_accel_m_s2": pk.peak_accel,
            "wall_s": wall,
        }))
    return 0


# ---------------------------------------------------------------------------
# building show, hazard show
# ---------------------------------------------------------------------------


def cmd_building_show(args: argparse.Namespace) -> int:
    """``mfdopt building show NAME|FILE [--json]``."""
    from mfdopt.models.building_io import building_summary, format_building, load_building

    b, layout = load_building(args.building)
    if args.json:
        print(json.dumps(building_summary(b)))
    else:
        print(format_building(b, layout), end="")
    return 0


def cmd_hazard_show(args: argparse.Namespace) -> int:
    """``mfdopt hazard show wind|blast|eq:NAME [--building B] --out PNG``."""
    from mfdopt.models.building import modal_analysis
    from mfdopt.models.building_io import load_building
    from mfdopt.report import hazard_plots

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise InputError(f"--out {out}: give a .png file name")
    name = args.building or ("tall" if args.hazard in ("wind", "blast") else None)
    building = load_building(name)[0] if name else None
    if args.hazard in ("wind", "blast"):
        _, _, _, load = hazard_excitation(args.hazard, building, duration=args.duration,
                                          seed=args.seed)
        if args.hazard == "wind":
            hazard_plots.plot_wind(load, out)
        else:
            hazard_plots.plot_blast(load, out)
    elif args.hazard.startswith("eq:"):
        rec = _eq_record(args.hazard[3:])
        if building is not None:
            site = site_of(building)
            T1 = float(modal_analysis(building).periods[0])
            hazard_plots.plot_ground_motion(rec, out, (site.Ss, site.S1, site.site_class), T1)
        else:
            hazard_plots.plot_ground_motion(rec, out)
    else:
        raise InputError(f"unknown hazard {args.hazard!r}; use wind, blast or eq:NAME_OR_PATH")
    print(f"wrote {out}")
    return 0


def add_parsers(subparsers) -> None:
    """Register ``simulate``, ``building show`` and ``hazard show``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``add_subparsers()`` object of the ``mfdopt`` parser.
    """
    sim = subparsers.add_parser("simulate", help="closed-loop run of a building under a hazard")
    sim.add_argument("--building", required=True, help="shipped building name or TOML file")
    sim.add_argument("--hazard", required=True, help="wind, blast or eq:NAME_OR_PATH")
    sim.add_argument("--control", required=True, choices=CONTROL_CASES)
    sim.add_argument("--out", required=True, help="time histories (.parquet)")
    sim.add_argument("--scale", choices=("design",), default=None,
                     help="scale an earthquake to the site's ASCE 7 design spectrum")
    sim.add_argument("--duration", type=float, default=None, help="length of the run [s]")
    sim.add_argument("--seed", type=int, default=0, help="seed of the wind phases")
    sim.add_argument("--json", action="store_true", help="print the indices as one JSON line")
    sim.add_argument("--plot", default=None, metavar="DIR", help="write PNG figures to DIR")
    sim.add_argument("--quiet", action="store_true", help="no progress on stderr")
    sim.set_defaults(func=cmd_simulate)

    bld = subparsers.add_parser("building", help="shear buildings")
    bsub = bld.add_subparsers(dest="building_command", required=True)
    show = bsub.add_parser("show", help="stories, periods, damping ratios, total mass")
    show.add_argument("building", help="shipped building name or TOML file")
    show.add_argument("--json", action="store_true", help="print one JSON object")
    show.set_defaults(func=cmd_building_show)

    hz = subparsers.add_parser("hazard", help="wind, blast and earthquake loads")
    hsub = hz.add_subparsers(dest="hazard_command", required=True)
    hshow = hsub.add_parser("show", help="plot a hazard")
    hshow.add_argument("hazard", help="wind, blast or eq:NAME_OR_PATH")
    hshow.add_argument("--building", default=None,
                       help="building (wind and blast: default tall; eq: design spectrum)")
    hshow.add_argument("--out", required=True, help="PNG file")
    hshow.add_argument("--duration", type=float, default=None, help="length of the series [s]")
    hshow.add_argument("--seed", type=int, default=0, help="seed of the wind phases")
    hshow.set_defaults(func=cmd_hazard_show)
