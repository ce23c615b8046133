"""Campaign on a Dask LocalCluster: a worker killed mid-run loses and duplicates nothing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from mfdopt.campaign import Store, run_campaign

distributed = pytest.importorskip("distributed")

GRID8 = """
[campaign]
name = "dask"
duration_s = 1.0

[[grid]]
buildings = ["short"]
hazards = [{spec = "eq:elcentro1940_ns", scale = "design"}, "eq:kobe1995_jma_ns"]
controls = ["passive-off", "passive-on"]
seeds = [0, 1, 2, 3]
"""


@pytest.mark.slow  # 20-45 s on the shared 2-core machine: cluster start-up and the reschedule
def test_killed_dask_worker_loses_nothing(tmp_path):
    import pandas as pd
    from distributed import Client, LocalCluster

    from mfdopt.campaign.spec import load_spec

    spec = tmp_path / "spec.toml"
    spec.write_text(GRID8, encoding="utf-8")
    store = tmp_path / "store"
    ids = set(load_spec(spec).runs)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=50) as cluster, \
            Client(cluster) as client:
        pids = client.run(os.getpid)  # worker address -> pid
        killed: list[tuple[str, tuple]] = []

        def watch() -> None:
            t0 = time.monotonic()
            while time.monotonic() - t0 < 120 and not killed:
                if len(Store(store).finished_ids()) >= 2:
                    busy = {w: keys for w, keys in client.processing().items() if keys}
                    if busy:  # kill a worker while it runs a campaign run
                        addr, keys = next(iter(busy.items()))
                        os.kill(pids[addr], signal.SIGKILL)
                        killed.append((addr, tuple(keys)))
                        return
                time.sleep(0.02)

        th = threading.Thread(target=watch, daemon=True)
        th.start()
        # the campaign's own client in its own process, as a user runs it
        out = subprocess.run(
            [sys.executable, "-m", "mfdopt", "campaign", "run", str(spec), "--store", str(store),
             "--scheduler", cluster.scheduler_address, "--json"],
            capture_output=True, text=True, timeout=300)
        th.join(5)
    assert out.returncode == 0, out.stderr
    assert killed, "no busy worker was killed"
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["failed"] == 0 and res["done"] == res["runs"] == len(ids) == 24
    names = [p.name for p in (store / "runs").iterdir() if not p.name.startswith(".")]
    assert sorted(names) == sorted(f"{i}.parquet" for i in ids)
    df = pd.read_parquet(store / "runs")
    assert len(df) == 24 and df["run_id"].is_unique and (df["status"] == "ok").all()
    # the runs the killed worker held were made again on the other worker
    lost_ids = {k.removeprefix("mfdopt-run-") for k in killed[0][1]}
    assert lost_ids and lost_ids <= set(df["run_id"])


def test_dask_local_cluster_rows_equal_the_local_pool_rows(tmp_path):
    import pandas as pd

    spec = tmp_path / "spec.toml"
    spec.write_text(GRID8.replace('"eq:kobe1995_jma_ns"', "").replace(", ]", "]")
                    .replace('["passive-off", "passive-on"]', '["passive-on"]')
                    .replace("seeds = [0, 1, 2, 3]", "seeds = [0]"),
                    encoding="utf-8")
    a = run_campaign(spec, tmp_path / "local", processes=1, progress=False)
    # --workers 2: a LocalCluster of its own; then a resume on it skips everything
    b = run_campaign(spec, tmp_path / "dask", workers=2, progress=False)
    assert (a.runs, a.done, b.runs, b.done, b.failed) == (2, 2, 2, 2, 0)
    assert run_campaign(spec, tmp_path / "dask", workers=1, progress=False).skipped == 2
    cols = ["run_id", "control", "status", "J1", "J2", "J3", "J4", "peak_drift_ratio",
            "peak_accel_m_s2"]
    ra = pd.read_parquet(tmp_path / "local" / "runs")[cols].sort_values("run_id")
    rb = pd.read_parquet(tmp_path / "dask" / "runs")[cols].sort_values("run_id")
    pd.testing.assert_frame_equal(ra.reset_index(drop=True), rb.reset_index(drop=True))
