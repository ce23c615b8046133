"""The design file: what ``mfdopt design`` sizes, under which hazards, within which limits.

A design TOML file (all quantities SI, every key carries its unit)::

    [design]
    name = "short-viscous"            # default: the file stem
    building = "short"                # shipped name or path to a building TOML
    hazards = ["eq:elcentro1940_ns"]  # hazard specs (mfdopt.simulate.scenarios)
    scale = "design"                  # optional: scale records to the design spectrum
    duration_s = 20.0                 # optional: run length of every hazard [s]
    seed = 0                          # optional: wind phases

    [device]
    kind = "viscous"                  # "viscous" or "friction"
    c_N_s_m = 5.0e6                   # viscous: coefficient of ONE device [N s/m]
    # params = "mfd-200kN"            # friction: device parameter set
    # stroke_m = 0.02                 # friction: design stroke of c_eq = 4F/(pi w1 X) [m]
    brace = "toggle"                  # "toggle" | "chevron" | "diagonal"
    theta1_deg = 31.9                 # toggle angles (or theta1_rad, theta2_rad)
    theta2_deg = 43.2
    # theta_deg = 35.0                # diagonal

    [placement]
    stories = [1, 2, 3]               # candidate stories (default every story)
    max_per_story = 4                 # most devices per story
    budget = 20                       # optional: most devices in total
    objective = "count"               # "count" or "deviation"
    modes = 3                         # optional: modes whose damping the MILP matches

    [[limit]]                         # see mfdopt.design.limits
    hazard = "*"
    drift_ratio = 0.004

    [refine]                          # optional: stage 3 (mfdopt.design.refine.RefineOptions)
    enabled = true                    # run stage 3 (the CLI's --no-refine wins)
    max_iter = 40                     # IPOPT iterations per solve (--refine-max-iter wins)
    sharpness = [2000.0]              # KS sharpness of the solves, the last defines the problem
    continuation = [250.0, 1000.0]    # smoother solves tried when the last is not optimal
    aggregate = false                 # one KS aggregate per hazard and limit
    aggregate_sharpness = 500.0
    tol = 1e-4                        # IPOPT tol; constr_viol_tol, acceptable_tol alike
    max_wall_s = 1800.0               # wall budget of the whole stage 3 [s]
    history = 0                       # L-BFGS pairs (0: the number of sizes)
    bias_updates = 3                  # aggregate: re-solves with limits raised by the bias
    bias_tol = 1e-3                   # the raise settled when it changes by at most this
    warm_start = true                 # re-solves start at the last multipliers
    gradient_mode = "auto"            # "auto", "reverse" or "forward"
    max_scale = 4.0                   # viscous: most c of one device / c_N_s_m when merging
    round_tolerance = 0.05            # whole devices per story: ceil(x - round_tolerance)

:func:`read_design_spec` checks every key and raises
:class:`mfdopt.errors.InputError` with one line naming the file, the table
and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from mfdopt.design.limits import Limits, read_limits
from mfdopt.design.placement import OBJECTIVES
from mfdopt.design.refine import RefineOptions
from mfdopt.errors import InputError
from mfdopt.models.layout import BRACES
from mfdopt.textio import finite_number, read_toml

__all__ = ["DesignSpec", "read_design_spec", "refine_table"]

_KEYS = {
    "design": {"name", "building", "hazards", "scale", "duration_s", "seed"},
    "device": {"kind", "c_N_s_m", "params", "stroke_m", "brace", "theta1_deg", "theta2_deg",
               "theta1_rad", "theta2_rad", "theta_deg", "theta_rad"},
    "placement": {"stories", "max_per_story", "budget", "objective", "modes"},
    "refine": {"enabled", "max_iter", "sharpness", "continuation", "aggregate",
               "aggregate_sharpness", "tol", "constr_viol_tol", "acceptable_tol", "max_wall_s",
               "gradient_mode", "max_scale", "round_tolerance", "history", "bias_updates",
               "bias_tol", "warm_start"},
}


@dataclass(frozen=True)
class DesignSpec:
    """A parsed design file (see the module docstring).

    Attributes
    ----------
    name, building : str
    hazards : tuple of str
    scale : str or None
    duration : float or None [s]
    seed : int
    kind : {"viscous", "friction"}
    c_device : float or None [N s/m]
        Viscous device coefficient.
    params : str
        Device parameter set ("viscous" for a viscous design).
    stroke : float or None [m]
        Friction design stroke.
    brace : str
    angles : tuple of two float or None [rad]
    theta : float or None [rad]
    stories : tuple of int or None
    max_per_story : int
    budget : int or None
    objective : str
    modes : int or None
    limits : tuple of Limits
    source : str
        The file.
    refine : RefineOptions
        Stage 3's options (the ``[refine]`` table; defaults without it).
    refine_enabled : bool
        ``[refine] enabled``.
    """

    name: str
    building: str
    hazards: tuple[str, ...]
    scale: str | None
    duration: float | None
    seed: int
    kind: str
    c_device: float | None
    params: str
    stroke: float | None
    brace: str
    angles: tuple[float, float] | None
    theta: float | None
    stories: tuple[int, ...] | None
    max_per_story: int
    budget: int | None
    objective: str
    modes: int | None
    limits: tuple[Limits, ...]
    source: str = ""
    refine: RefineOptions = field(default_factory=RefineOptions)
    refine_enabled: bool = True


def _pos(v, key: str, unit: str, where: str) -> float:
    x = finite_number(v)
    if x is None or x <= 0:
        raise InputError(f"{where}: {key} = {repr(v)[:40]} must be a positive number [{unit}]")
    return x


def _int(v, key: str, where: str, low: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise InputError(f"{where}: {key} = {v!r} must be an integer >= {low}")
    return int(v)


def _angle(tbl: dict, base: str, where: str) -> float | None:
    deg, rad = f"{base}_deg", f"{base}_rad"
    if deg in tbl and rad in tbl:
        raise InputError(f"{where}: both {deg} and {rad} given; keep one")
    if deg in tbl:
        return math.radians(_pos(tbl[deg], deg, "deg", where))
    if rad in tbl:
        return _pos(tbl[rad], rad, "rad", where)
    return None


def read_design_spec(path: str | Path) -> DesignSpec:
    """Read and check a design file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    DesignSpec

    Raises
    ------
    InputError
        Unreadable file, syntax error, missing or unknown keys, bad values.
    """
    p = Path(path).expanduser()
    doc = read_toml(p, "design file")
    for k in doc:
        if k not in (*_KEYS, "limit"):
            raise InputError(f"{p}: unknown table {k!r}; expected design, device, placement, "
                             "limit, refine")
    tabs = {}
    for t, keys in _KEYS.items():
        tbl = doc.get(t, {})
        if not isinstance(tbl, dict):
            raise InputError(f"{p}: {t} must be a table [{t}]")
        for k in tbl:
            if k not in keys:
                raise InputError(f"{p}: [{t}]: unknown key {k!r}; expected one of "
                                 f"{', '.join(sorted(keys))}")
        tabs[t] = tbl
    d, dv, pl = tabs["design"], tabs["device"], tabs["placement"]
    enabled, ropts = refine_table(tabs["refine"], f"{p}: [refine]")
    w = f"{p}: [design]"
    if "building" not in d or not isinstance(d["building"], str) or not d["building"]:
        raise InputError(f"{w}: building = NAME_OR_PATH is missing; e.g. building = \"short\"")
    hz = d.get("hazards")
    if not isinstance(hz, list) or not hz or not all(isinstance(h, str) and h for h in hz):
        raise InputError(f"{w}: hazards must be a non-empty list of hazard specs, e.g. "
                         "[\"eq:elcentro1940_ns\", \"wind\"]")
    if len(set(hz)) != len(hz):
        raise InputError(f"{w}: hazards lists a hazard twice; keep one")
    scale = d.get("scale")
    if scale not in (None, "design"):
        raise InputError(f"{w}: scale = {scale!r}: only \"design\" is supported")
    dur = _pos(d["duration_s"], "duration_s", "s", w) if "duration_s" in d else None
    seed = _int(d.get("seed", 0), "seed", w, 0)
    w = f"{p}: [device]"
    kind = dv.get("kind")
    if kind not in ("viscous", "friction"):
        raise InputError(f"{w}: kind = {kind!r}: use \"viscous\" or \"friction\"")
    c = stroke = None
    if kind == "viscous":
        if "c_N_s_m" not in dv:
            raise InputError(f"{w}: a viscous device needs c_N_s_m (one device) [N s/m]")
        for k in ("params", "stroke_m"):
            if k in dv:
                raise InputError(f"{w}: {k} is for friction devices; remove it")
        c = _pos(dv["c_N_s_m"], "c_N_s_m", "N s/m", w)
        params = "viscous"
    else:
        if "c_N_s_m" in dv:
            raise InputError(f"{w}: c_N_s_m is for viscous devices; a friction device gets "
                             "its c_eq from params and stroke_m")
        params = dv.get("params")
        if not isinstance(params, str) or not params:
            raise InputError(f"{w}: a friction device needs params, e.g. \"mfd-200kN\"")
        if "stroke_m" not in dv:
            raise InputError(f"{w}: a friction device needs stroke_m, the design stroke [m]")
        stroke = _pos(dv["stroke_m"], "stroke_m", "m", w)
    brace = dv.get("brace", "toggle")
    if brace not in BRACES:
        raise InputError(f"{w}: brace = {brace!r}: use one of {', '.join(BRACES)}")
    t1, t2, th = _angle(dv, "theta1", w), _angle(dv, "theta2", w), _angle(dv, "theta", w)
    angles = None
    extra = {"toggle": th is not None, "diagonal": t1 is not None or t2 is not None,
             "chevron": t1 is not None or t2 is not None or th is not None}[brace]
    if extra:
        raise InputError(f"{w}: angles given that a {brace} brace does not take; remove them")
    if brace == "toggle":
        if t1 is None or t2 is None:
            raise InputError(f"{w}: a toggle brace needs theta1_deg and theta2_deg")
        angles = (t1, t2)
    elif brace == "diagonal" and th is None:
        raise InputError(f"{w}: a diagonal brace needs theta_deg")
    w = f"{p}: [placement]"
    stories = pl.get("stories")
    if stories is not None:
        if not isinstance(stories, list) or not stories:
            raise InputError(f"{w}: stories must be a non-empty list of story numbers")
        stories = tuple(_int(s, "story", w, 1) for s in stories)
        if len(set(stories)) != len(stories):
            raise InputError(f"{w}: stories lists a story twice; keep one")
    mx = _int(pl.get("max_per_story", 4), "max_per_story", w, 1)
    budget = _int(pl["budget"], "budget", w, 1) if "budget" in pl else None
    obj = pl.get("objective", "count")
    if obj not in OBJECTIVES:
        raise InputError(f"{w}: objective = {obj!r}: use one of {', '.join(OBJECTIVES)}")
    modes = _int(pl["modes"], "modes", w, 1) if "modes" in pl else None
    limits = tuple(read_limits(p))
    stem = p.name[:-5] if p.name.endswith(".toml") else p.stem
    name = d.get("name", stem)
    if not isinstance(name, str):
        raise InputError(f"{p}: [design] name = {name!r} must be a string")
    return DesignSpec(name, d["building"], tuple(hz), scale, dur, seed, kind, c, params, stroke,
                      brace, angles, th if brace == "diagonal" else None, stories, mx, budget,
                      obj, modes, limits, str(p), ropts, enabled)


def refine_table(tbl: dict, where: str) -> tuple[bool, RefineOptions]:
    """``(enabled, RefineOptions)`` of a ``[refine]`` table, checked key by key.

    Parameters
    ----------
    tbl : dict
        The table as read from TOML.
    where : str
        Where it was read (file and table), for the messages.

    Raises
    ------
    InputError
        Unknown keys or bad values, one line naming the key.
    """
    bad = sorted(set(tbl) - set(_KEYS["refine"]))
    if bad:
        raise InputError(f"{where}: unknown key {bad[0]!r}; expected one of "
                         f"{', '.join(sorted(_KEYS['refine']))}")
    kw: dict = {}
    enabled = tbl.get("enabled", True)
    for key in ("enabled", "aggregate", "warm_start"):
        if key in tbl and not isinstance(tbl[key], bool):
            raise InputError(f"{where}: {key} = {tbl[key]!r} must be true or false")
    for key in ("aggregate", "warm_start"):
        if key in tbl:
            kw[key] = tbl[key]
    if "max_iter" in tbl:
        kw["max_iter"] = _int(tbl["max_iter"], "max_iter", where, 1)
    for key in ("history", "bias_updates"):
        if key in tbl:
            kw[key] = _int(tbl[key], key, where, 0)
    for key in ("sharpness", "continuation"):
        if key in tbl:
            v = tbl[key]
            v = [v] if key == "sharpness" and not isinstance(v, list) else v
            if not isinstance(v, list) or (key == "sharpness" and not v):
                raise InputError(f"{where}: {key} must be a list of positive numbers, e.g. "
                                 f"{key} = [250.0, 2000.0]" + (" (or [] for none)"
                                                               if key == "continuation" else ""))
            kw[key] = tuple(_pos(x, key, "-", where) for x in v)
    for key, unit in (("aggregate_sharpness", "-"), ("tol", "-"), ("constr_viol_tol", "-"),
                      ("bias_tol", "-"),
                      ("acceptable_tol", "-"), ("max_wall_s", "s")):
        if key in tbl:
            kw[key] = _pos(tbl[key], key, unit, where)
    if "max_scale" in tbl:
        kw["max_scale"] = _pos(tbl["max_scale"], "max_scale", "-", where)
        if kw["max_scale"] < 1:
            raise InputError(f"{where}: max_scale = {tbl['max_scale']!r} must be >= 1 (one "
                             "device's coefficient over c_N_s_m)")
    if "round_tolerance" in tbl:
        v = finite_number(tbl["round_tolerance"])
        if v is None or not 0 <= v < 1:
            raise InputError(f"{where}: round_tolerance = {tbl['round_tolerance']!r} must be a "
                             "number in [0, 1) [devices]")
        kw["round_tolerance"] = v
    if "gradient_mode" in tbl:
        gm = tbl["gradient_mode"]
        if gm not in ("auto", "reverse", "forward"):
            raise InputError(f"{where}: gradient_mode = {gm!r}: use \"auto\", \"reverse\" or "
                             "\"forward\"")
        kw["gradient_mode"] = gm
    try:
        return enabled, RefineOptions(**kw)
    except InputError as e:  # combinations (e.g. max_scale against min_scale)
        raise InputError(f"{where}: {e}") from None
