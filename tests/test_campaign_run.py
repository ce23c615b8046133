"""Campaign runs: rows against direct runs, resume, failed runs, a killed worker or command."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mfdopt.campaign import Store, load_spec, run_campaign

HEAD = '[campaign]\nname = "t"\nduration_s = {d}\n'


def spec_file(tmp_path: Path, body: str, duration: float = 1.0) -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(HEAD.format(d=duration) + body, encoding="utf-8")
    return p


ONE_HAZARD = """
[[grid]]
buildings = ["short"]
hazards = [{spec = "eq:elcentro1940_ns", scale = "design"}]
controls = ["passive-on", "viscous"]
"""

GRID8 = """
[[grid]]
buildings = ["short"]
hazards = [{spec = "eq:elcentro1940_ns", scale = "design"}, "eq:kobe1995_jma_ns"]
controls = ["passive-off", "passive-on"]
seeds = [0, 1, 2, 3]
"""


def rows(store: Path) -> pd.DataFrame:
    return pd.read_parquet(store / "runs")


def test_rows_match_direct_runs_and_resume_skips(tmp_path):
    from mfdopt.control.passive import passive_case
    from mfdopt.models.building_io import load_building
    from mfdopt.simulate.case import reference_options
    from mfdopt.simulate.engine import Engine, EngineOptions
    from mfdopt.simulate.indices import performance_indices
    from mfdopt.simulate.scenarios import hazard_scenario, viscous_design_strokes
    from mfdopt.simulate.structure import build_structure

    spec = spec_file(tmp_path, ONE_HAZARD)
    store = tmp_path / "store"
    res = run_campaign(spec, store, processes=2, progress=False)
    assert (res.runs, res.done, res.skipped, res.failed) == (3, 3, 0, 0)
    df = rows(store).set_index("control")
    assert sorted(df.index) == ["passive-on", "uncontrolled", "viscous"]
    assert (df["status"] == "ok").all()
    # the same runs made directly, as `mfdopt simulate` makes them
    b = load_building("short")
    lay = b.layout
    sc = hazard_scenario("eq:elcentro1940_ns", b, duration=1.0, scale="design")

    def run(st, ctrl):
        return Engine(st, EngineOptions()).run(sc.excitation, ctrl, duration=sc.duration)

    structure = build_structure(b, lay)
    # the reference at the sub-step of the devices (mfdopt.simulate.case.reference_options)
    unc = Engine(passive_case("uncontrolled", structure)[0],
                 reference_options(structure, EngineOptions())).run(sc.excitation, None,
                                                                    duration=sc.duration)
    on = run(*passive_case("passive-on", structure))
    st_v, _ = passive_case("viscous", structure, viscous_design_strokes(on))
    # the dashpot equivalents too run at the devices' sub-step
    visc = Engine(st_v, reference_options(structure, EngineOptions())).run(
        sc.excitation, None, duration=sc.duration)
    for name, r in (("passive-on", on), ("viscous", visc)):
        ind = performance_indices(r, unc)
        for j in ("J1", "J2", "J3", "J4"):
            assert df.loc[name, j] == pytest.approx(getattr(ind, j), rel=1e-9)
        assert df.loc[name, "peak_drift_ratio"] == pytest.approx(
            ind.controlled.peak_drift_ratio, rel=1e-9)
        assert df.loc[name, "reference_id"] == df.loc["uncontrolled", "run_id"]
    assert df.loc["uncontrolled", "J1"] == 1.0 and df.loc["uncontrolled", "J4"] == 0.0
    # resume: nothing to do
    again = run_campaign(spec, store, processes=2, progress=False)
    assert (again.done, again.skipped) == (0, 3)
    # a lost row is made again, the others are kept as they were
    before = {p.name: p.stat().st_mtime_ns for p in (store / "runs").iterdir()}
    visc_file = store / "runs" / f"{df.loc['viscous', 'run_id']}.parquet"
    visc_file.unlink()
    third = run_campaign(spec, store, processes=1, progress=False)
    assert (third.done, third.skipped) == (1, 2)
    after = {p.name: p.stat().st_mtime_ns for p in (store / "runs").iterdir()}
    assert set(after) == set(before)
    assert all(after[k] == before[k] for k in after if k != visc_file.name)
    assert rows(store).set_index("control").loc["viscous", "J1"] == df.loc["viscous", "J1"]


def _record(path: Path, f_hz: float, amp: float, T: float) -> Path:
    t = np.arange(0.0, T + 1e-9, 0.005)
    a = amp * np.sin(2 * np.pi * f_hz * t)
    path.write_text("time_s,accel_m_s2\n" + "".join(f"{x:.3f},{y:.6g}\n" for x, y in zip(t, a,
                    strict=True)), encoding="utf-8")
    return path


def test_failed_runs_are_rows_and_the_others_go_on(tmp_path):
    # 99 m/s^2 at the fundamental frequency of dyke3 (5.46 Hz): drift ratio > 0.5 in 0.2 s
    _record(tmp_path / "resonant.csv", 5.46, 99.0, 1.0)
    (tmp_path / "garbage.csv").write_text("time_s,accel_m_s2\n0.0,abc\n0.01,\n", encoding="utf-8")
    body = """
[[grid]]
buildings = ["dyke3"]
hazards = ["eq:resonant.csv", "eq:garbage.csv", "eq:elcentro1940_ns"]
controls = ["uncontrolled"]
[[grid]]
buildings = ["short"]
hazards = ["eq:garbage.csv"]
controls = ["passive-on"]
"""
    store = tmp_path / "store"
    res = run_campaign(spec_file(tmp_path, body), store, processes=2, progress=False)
    assert (res.runs, res.done, res.failed) == (5, 5, 4)
    df = rows(store)
    by = {(r.building, r.hazard, r.control): r for r in df.itertuples()}
    div = by[("dyke3", "eq:resonant.csv", "uncontrolled")]
    assert div.status == "diverged" and "drift ratio" in div.message
    assert np.isnan(div.J1) and np.isnan(div.peak_drift_ratio) and div.peaks_json == ""
    bad = by[("dyke3", "eq:garbage.csv", "uncontrolled")]
    assert bad.status == "error" and "garbage.csv" in bad.message
    dep = by[("short", "eq:garbage.csv", "passive-on")]
    assert dep.status == "dependency_failed" and dep.reference_id in dep.message
    good = by[("dyke3", "eq:elcentro1940_ns", "uncontrolled")]
    assert good.status == "ok" and good.J1 == 1.0 and good.peak_drift_ratio > 0
    # failed runs have rows: a resume does not retry them
    assert run_campaign(spec_file(tmp_path, body), store, progress=False).skipped == 5


def _watch_and_kill(store: Path, k: int, kill, timeout: float = 120.0) -> threading.Thread:
    """Call ``kill()`` once ``k`` rows are in the store (in a thread)."""

    def watch() -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if len(Store(store).finished_ids()) >= k:
                kill()
                return
            time.sleep(0.02)

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    return th


def _check_complete(store: Path, spec: Path) -> None:
    ids = set(load_spec(spec).runs)
    files = sorted((store / "runs").iterdir())
    names = [p.name for p in files if not p.name.startswith(".")]
    assert sorted(names) == sorted(f"{i}.parquet" for i in ids)  # one file per run, no extra
    df = rows(store)
    assert len(df) == len(ids) and df["run_id"].is_unique and set(df["run_id"]) == ids
    assert (df["status"] == "ok").all()


def test_killed_worker_loses_nothing_local_pool(tmp_path):
    import psutil

    spec = spec_file(tmp_path, GRID8)
    store = tmp_path / "store"
    killed = []
    before = {p.pid for p in psutil.Process().children(recursive=True)}

    def kill() -> None:  # a worker of the campaign's pool, not a helper process of pytest
        kids = [p for p in psutil.Process().children() if p.pid not in before]
        if kids:
            kids[0].send_signal(signal.SIGKILL)
            killed.append(kids[0].pid)

    th = _watch_and_kill(store, 2, kill)
    res = run_campaign(spec, store, processes=2, progress=False)
    th.join(5)
    assert killed, "no worker was killed"
    assert res.worker_restarts >= 1 and res.success
    assert res.done == res.runs == 24  # the 'at least 24 runs'
    _check_complete(store, spec)


def test_killed_command_resumes_without_loss_or_duplicates(tmp_path):
    spec = spec_file(tmp_path, GRID8)
    store = tmp_path / "store"
    cmd = [sys.executable, "-m", "mfdopt", "campaign", "run", str(spec), "--store", str(store),
           "--processes", "2", "--json"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    th = _watch_and_kill(store, 3, lambda: os.killpg(proc.pid, signal.SIGKILL))
    proc.wait(timeout=300)
    th.join(5)
    assert proc.returncode == -signal.SIGKILL
    k = len(Store(store).finished_ids())
    assert 3 <= k < 24
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    last = json.loads(out.stdout.strip().splitlines()[-1])
    assert last["runs"] == 24 and last["skipped"] == k and last["done"] == 24 - k
    assert last["failed"] == 0
    _check_complete(store, spec)
    # plain progress lines on a non-terminal stderr: one per finished run, no carriage returns
    lines = out.stderr.strip().splitlines()
    assert "\r" not in out.stderr
    assert len([ln for ln in lines if ln.startswith("mfdopt campaign: [")]) == 24 - k


def test_histories_match_their_row_and_a_temporary_file_is_no_row(tmp_path):
    import pyarrow.parquet as pq

    spec = spec_file(tmp_path, ONE_HAZARD)
    store = tmp_path / "store"
    # what a worker killed while writing leaves behind: a hidden temporary file
    (store / "runs").mkdir(parents=True)
    (store / "runs" / ".0123456789abcdef.parquet.x1y2.tmp").write_bytes(b"PAR1 half a row")
    res = run_campaign(spec, store, processes=1, histories=True, progress=False)
    assert res.done == 3 and Store(store).finished_ids() == set(load_spec(spec).runs)
    df = rows(store)
    assert len(df) == 3
    heights = np.full(10, 4.0)  # the short building's story heights [m]
    for r in df.itertuples():
        h = pq.read_table(store / r.histories).to_pandas()
        drift = h[[c for c in h.columns if c.startswith("drift")]].to_numpy()
        assert drift.shape[1] == 10
        assert np.max(np.abs(drift) / heights) == pytest.approx(r.peak_drift_ratio, rel=1e-12)
        assert h["time_s"].iloc[-1] == pytest.approx(1.0, abs=0.011)


def test_a_registered_control_plugs_in(tmp_path):
    from mfdopt.control.cases import ControlCase, register_control
    from mfdopt.control.passive import PassiveController

    def factory(arg):
        frac = float(arg)

        def make(structure, needed, seed):
            return structure, PassiveController(frac * structure.actuation_max, f"frac:{arg}")

        return ControlCase(f"frac:{arg}", True, (), make)

    register_control("frac", factory)  # before the pool forks its workers
    body = ONE_HAZARD.replace('["passive-on", "viscous"]', '["passive-on", "frac:1.0", '
                              '"frac:0.0", "passive-off"]')
    store = tmp_path / "store"
    res = run_campaign(spec_file(tmp_path, body), store, processes=1, progress=False)
    assert res.done == 5 and res.failed == 0
    df = rows(store).set_index("control")
    # full and zero actuation are the passive-on and passive-off cases
    for a, b in (("frac:1.0", "passive-on"), ("frac:0.0", "passive-off")):
        for j in ("J1", "J2", "J4"):
            assert df.loc[a, j] == pytest.approx(df.loc[b, j], rel=1e-12)
    assert df.loc["passive-on", "J4"] > df.loc["passive-off", "J4"]


def _blas_threads() -> list[int]:
    from threadpoolctl import threadpool_info

    return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]


def test_local_pool_workers_run_one_blas_thread():
    # two workers with a BLAS pool each oversubscribe two cores (each run ~20% slower)
    from mfdopt.campaign.runner import _LocalPool

    pool = _LocalPool(1)
    try:
        threads = pool.submit("k", _blas_threads).result(timeout=60)
    finally:
        pool.close()
    assert threads and all(n == 1 for n in threads)
