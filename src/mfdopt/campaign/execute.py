"""One campaign run, as a worker process executes it: simulate, index, write the row.

:func:`execute_run` is a plain module-level function of plain data, so a
process pool or a Dask worker can run it. It never raises for a run that
fails: a diverged or non-finite engine result becomes a row with that status
and the engine's message (no indices), and an input problem of the run (a
record file that does not parse, a layout that does not fit) becomes a row
with status ``"error"``. Warnings of the run are appended to its message.
"""

from __future__ import annotations

import json
import time
import warnings
from typing import Any

from mfdopt.campaign.spec import RunSpec
from mfdopt.campaign.store import Store
from mfdopt.control.cases import control_case

__all__ = ["base_row", "execute_run", "peaks_from_json", "peaks_to_json"]


def peaks_to_json(peaks) -> str:
    """JSON text of a :class:`~mfdopt.simulate.indices.ResponsePeaks`."""
    return json.dumps(peaks.to_dict(), allow_nan=False)


def peaks_from_json(text: str):
    """:class:`~mfdopt.simulate.indices.ResponsePeaks` from :func:`peaks_to_json` text."""
    from mfdopt.simulate.indices import ResponsePeaks

    return ResponsePeaks.from_dict(json.loads(text))


def base_row(task: RunSpec, campaign: str) -> dict[str, Any]:
    """The input columns of a run's row."""
    import mfdopt

    return {
        "run_id": task.run_id,
        "campaign": campaign,
        "building": task.building,
        "layout": task.layout,
        "hazard": task.hazard,
        "scale": task.scale or "",
        "control": task.control,
        "seed": task.seed,
        "draw": task.draw,
        "duration_s": task.duration,
        "reference_id": task.needs.get("uncontrolled", task.run_id),
        "mfdopt_version": mfdopt.__version__,
    }


def _simulate(task: RunSpec, needed: dict[str, str], seed: int):
    """The run of ``task`` through :func:`mfdopt.simulate.case.run_case`, peaks from the store."""
    from mfdopt.models.building_io import load_building, load_layout
    from mfdopt.simulate.case import run_case
    from mfdopt.simulate.scenarios import hazard_scenario
    from mfdopt.simulate.structure import build_structure

    case = control_case(task.control, task.control_base)
    building = load_building(task.building_path)
    layout = None
    params = None
    # the uncontrolled run keeps the layout too: it runs at the sub-step of the devices
    # (mfdopt.simulate.case.reference_options) and ignores them otherwise
    if case.uses_devices or task.layout_path is not None or building.layout is not None:
        layout = building.layout if task.layout_path is None else load_layout(
            task.layout_path, building.n_stories)
        if task.draw_set is not None:
            params = {j: task.draw_set for j in range(layout.n_devices)}
    structure = build_structure(building, layout, params=params)
    scenario = hazard_scenario(task.hazard_resolved, building, duration=task.duration,
                               seed=seed, scale=task.scale)
    peaks = {k: peaks_from_json(v) for k, v in needed.items()}
    result = run_case(structure, scenario, case, reference=peaks.get("uncontrolled"),
                      needed={k: v for k, v in peaks.items() if k != "uncontrolled"}, seed=seed)
    return result, scenario


def execute_run(task: RunSpec, store_root: str, campaign: str, needed: dict[str, str],
                histories: bool = False) -> dict[str, Any]:
    """Run one campaign run and write its row (and histories) to the store.

    Parameters
    ----------
    task : RunSpec
    store_root : str
        The store folder.
    campaign : str
        Campaign name (a column of the row).
    needed : dict of str to str
        Control name -> ``peaks_json`` of each run in ``task.needs`` (the
        uncontrolled run for the J indices, e.g. passive-on for viscous).
    histories : bool
        Also write the time histories.

    Returns
    -------
    dict
        ``run_id``, ``status``, ``message``, ``wall_s`` of the written row (the row
        also holds ``engine_s`` [s], the engine's run within ``wall_s``).
    """
    from mfdopt.errors import MfdoptError
    t0 = time.perf_counter()
    store = Store(store_root)
    row = base_row(task, campaign)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result, scenario = _simulate(task, needed, task.seed)
            row["engine_s"] = float(result.wall_s)  # the engine's own run, for the time split
            if not result.success:
                row.update(status=result.status, message=result.message)
            else:
                peaks, ind = result.peaks, result.indices
                row.update(status="ok", message="", J1=ind.J1, J2=ind.J2, J3=ind.J3, J4=ind.J4,
                           peak_drift_ratio=peaks.peak_drift_ratio,
                           peak_accel_m_s2=peaks.peak_accel, peaks_json=peaks_to_json(peaks))
            if histories:
                meta = {"run_id": task.run_id, "label": task.label, "status": result.status,
                        **{k: v for k, v in scenario.info.items() if k != "hazard"}}
                store.write_histories(task.run_id, result.columns(), meta)
                row["histories"] = str(store.history_path(task.run_id).relative_to(store.root))
        except MfdoptError as exc:
            row.update(status="error", message=" ".join(str(exc).split()))
        except Exception as exc:  # a bug in one run must not stop the others; the row says it
            row.update(status="error", message=f"{type(exc).__name__}: {exc}")
    notes = sorted({" ".join(str(w.message).split()) for w in caught
                    if not issubclass(w.category, DeprecationWarning)})
    if notes:
        text = "; ".join(f"warning: {n}" for n in notes)
        row["message"] = f"{row['message']}; {text}" if row.get("message") else text
    row["wall_s"] = time.perf_counter() - t0
    store.write_row(row)
    return {"run_id": task.run_id, "status": row["status"], "message": row["message"],
            "wall_s": row["wall_s"]}
