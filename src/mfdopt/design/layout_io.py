"""Write a final design as a damper-layout TOML file; read it back with its dashpots.

The file is a layout file of :func:`mfdopt.models.building_io.load_layout`
(``[layout]`` and ``[[damper]]`` tables, one ``[[damper]]`` per device block,
angles in radians written to full precision so they read back exactly), plus
two top-level tables that ``load_layout`` ignores:

``[viscous]`` (viscous designs only)
    ``c_N_s_m = [c_1, ..., c_m]``: damping coefficient [N s/m] of **one**
    device of each block, in ``[[damper]]`` order (device coordinates: force =
    ``c`` x stroke rate, the stroke already magnified by the brace). The
    blocks of a viscous design name ``params = "viscous"``, which is not a
    device parameter set: such a layout must be simulated with
    ``build_structure(building, layout, viscous_c=c)``.
``[design]``
    Provenance of the design: free-form keys (strings, numbers, booleans and
    arrays of numbers), e.g. the stage, solver status and total devices.

:func:`read_design` returns the layout, the coefficients (None for a
friction design) and the ``[design]`` table.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from mfdopt.errors import InputError
from mfdopt.fileio import write_text_atomic
from mfdopt.models.building_io import VISCOUS_PARAMS, load_layout
from mfdopt.models.layout import Layout
from mfdopt.textio import finite_number, read_toml

__all__ = ["VISCOUS_PARAMS", "read_design", "write_design"]



def _toml_str(s: str) -> str:
    out = s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
    return f'"{out}"'


def _toml_value(v, key: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        if not math.isfinite(v):
            raise InputError(f"design key {key!r} = {v!r}: TOML cannot hold NaN or inf")
        return repr(float(v))
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, list | tuple | np.ndarray):
        return "[" + ", ".join(_toml_value(x, key) for x in list(v)) + "]"
    raise InputError(f"design key {key!r}: cannot write a {type(v).__name__} to TOML")


def write_design(
    path: str | Path,
    layout: Layout,
    *,
    viscous_c: np.ndarray | None = None,
    building: str | None = None,
    info: Mapping[str, object] | None = None,
) -> Path:
    """Write a design layout file (see the module docstring).

    Parameters
    ----------
    path : str or Path
        Destination (``*.layout.toml`` by convention); written atomically.
    layout : Layout
        The design: one block per story with its count.
    viscous_c : array (m,) [N s/m], optional
        Coefficient of one device of each block (viscous design).
    building : str, optional
        Shipped building name (or path) written as ``[layout] building``; the
        reader then checks the story count against it.
    info : mapping, optional
        ``[design]`` keys.

    Returns
    -------
    Path
    """
    if layout.n_devices == 0:
        raise InputError("the design has no devices; nothing to write as a layout")
    lines = ["# Damper layout written by mfdopt.design.layout_io", "", "[layout]"]
    if layout.name:
        lines.append(f"name = {_toml_str(layout.name)}")
    if building:
        lines.append(f"building = {_toml_str(str(building))}")
    if layout.description:
        lines.append(f"description = {_toml_str(layout.description)}")
    if viscous_c is not None:
        c = np.asarray(viscous_c, dtype=float).ravel()
        if c.size != layout.n_devices or np.any(~np.isfinite(c)) or np.any(c <= 0):
            raise InputError(f"viscous_c must hold {layout.n_devices} finite values > 0 "
                             "[N s/m], one per block")
    for p in layout.placements:
        if viscous_c is not None and p.params != VISCOUS_PARAMS:
            raise InputError(f"story {p.story}: a viscous design needs params = "
                             f"{VISCOUS_PARAMS!r}, not {p.params!r}")
        lines += ["", "[[damper]]", f"story = {p.story}", f"count = {p.count}",
                  f"brace = {_toml_str(p.brace)}"]
        if p.angles is not None:
            lines += [f"theta1_rad = {p.angles[0]!r}", f"theta2_rad = {p.angles[1]!r}"]
        if p.theta is not None:
            lines.append(f"theta_rad = {p.theta!r}")
        lines.append(f"params = {_toml_str(p.params)}")
    if viscous_c is not None:
        lines += ["", "[viscous]", "# coefficient of one device of each [[damper]] block",
                  f"c_N_s_m = {_toml_value(c, 'c_N_s_m')}"]
    if info:
        lines += ["", "[design]"]
        for k, v in info.items():
            if not isinstance(k, str) or not k.replace("_", "").isalnum():
                raise InputError(f"design key {k!r}: use letters, digits and underscores")
            lines.append(f"{k} = {_toml_value(v, k)}")
    return write_text_atomic("\n".join(lines) + "\n", path)


def read_design(
    path: str | Path, n_stories: int | None = None
) -> tuple[Layout, np.ndarray | None, dict]:
    """Read a design layout file.

    Parameters
    ----------
    path : str or Path
    n_stories : int, optional
        Story count to check the placements against.

    Returns
    -------
    layout : Layout
        As :func:`mfdopt.models.building_io.load_layout` reads it.
    viscous_c : ndarray (m,) [N s/m] or None
        ``[viscous] c_N_s_m``; None for a friction design.
    info : dict
        The ``[design]`` table (empty if absent).

    Raises
    ------
    InputError
        What ``load_layout`` raises, a ``[viscous]`` table of the wrong length
        or with bad values, viscous blocks without coefficients.
    """
    layout = load_layout(path, n_stories=n_stories)
    p = Path(path).expanduser()
    doc = read_toml(p, "design file")
    info = doc.get("design", {})
    if not isinstance(info, dict):
        raise InputError(f"{p}: design must be a table [design]")
    visc = doc.get("viscous")
    kinds = {pl.params == VISCOUS_PARAMS for pl in layout.placements}
    if visc is None:
        if True in kinds:
            raise InputError(f"{p}: blocks with params = {VISCOUS_PARAMS!r} need [viscous] "
                             "c_N_s_m = [...], one coefficient per [[damper]] block")
        return layout, None, info
    if not isinstance(visc, dict) or set(visc) != {"c_N_s_m"}:
        raise InputError(f"{p}: [viscous] must hold exactly c_N_s_m = [...] [N s/m]")
    raw = visc["c_N_s_m"]
    if not isinstance(raw, list) or len(raw) != layout.n_devices:
        raise InputError(f"{p}: [viscous] c_N_s_m must list {layout.n_devices} values, one per "
                         "[[damper]] block")
    for j, v in enumerate(raw, start=1):
        x = finite_number(v)
        if x is None or x <= 0:
            raise InputError(f"{p}: [viscous] c_N_s_m[{j}] = {repr(v)[:40]} must be > 0 [N s/m]")
    if kinds != {True}:
        raise InputError(f"{p}: a [viscous] table needs params = {VISCOUS_PARAMS!r} on every "
                         "[[damper]] block")
    return layout, np.array(raw, dtype=float), info
