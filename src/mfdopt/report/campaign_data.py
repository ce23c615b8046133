"""What the campaign report shows: tables of :func:`mfdopt.campaign.summary.summarize`.

:func:`best_control_rows` is the shape of the thesis's Table 4.16 (J1 of each
control per building, layout and hazard, the best marked),
:func:`index_rows` every index with the ratios J1/J4 and J2/J4, and
:func:`run_rows` the runs of the store (e.g. those that failed, with their
message).
"""

from __future__ import annotations

import os
from typing import Any

__all__ = ["best_control_rows", "case_label", "index_rows", "run_rows"]


def case_label(row: dict[str, Any]) -> str:
    """``building [layout] / hazard (scale)`` of a summary row."""
    lay = "" if row["layout"] in ("building", "-", "") else f" [{row['layout']}]"
    hz = row["hazard"] + (f" ({row['scale']})" if row.get("scale") else "")
    return f"{row['building']}{lay} / {hz}"


def best_control_rows(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per building, layout and hazard: J1 of each control and the best control."""
    out = []
    for r in summary["rows"]:
        row = {"case": case_label(r)}
        for c in summary["controls"]:
            cell = r["controls"].get(c)
            row[c] = None if cell is None else cell["J1"]
        row["best_J1"] = r["best_J1"]
        out.append(row)
    return out


def index_rows(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per case and control: J1-J4, J1/J4, J2/J4, runs averaged, best mark."""
    out = []
    for r in summary["rows"]:
        for c, v in r["controls"].items():
            out.append({"case": case_label(r), "control": c,
                        **{k: v[k] for k in ("J1", "J2", "J3", "J4", "J1_J4", "J2_J4", "n")},
                        "best": c == r["best_J1"]})
    return out


def run_rows(store: str | os.PathLike, status: str | None = None) -> list[dict[str, Any]]:
    """Rows of the store (all, or those with ``status`` ``"failed"``: every status but ok).

    Returns
    -------
    list of dict
        ``run_id``, ``building``, ``layout``, ``hazard``, ``control``, ``seed``,
        ``draw``, ``status``, ``message``, ``peak_drift_ratio``,
        ``peak_accel_m_s2``, ``wall_s``, sorted by building, hazard, control.
    """
    from mfdopt.campaign.store import Store

    df = Store(store).read_rows()
    if status == "failed":
        df = df[df["status"] != "ok"]
    elif status is not None:
        df = df[df["status"] == status]
    cols = ["run_id", "building", "layout", "hazard", "control", "seed", "draw", "status",
            "message", "peak_drift_ratio", "peak_accel_m_s2", "wall_s"]
    df = df.sort_values(["building", "hazard", "control", "seed", "draw"])
    return [{k: r[k] for k in cols} for r in df[cols].to_dict("records")]
