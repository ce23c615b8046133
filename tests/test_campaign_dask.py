"""Campaign on a Dask LocalCluster: a worker killed mid-run loses and duplicates nothing."""

from __future__ import annotations

import os
import signal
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
seeds = [0]
"""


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
        res = run_campaign(spec, store, scheduler=cluster.scheduler_address, progress=False)
        th.join(5)
    assert killed, "no busy worker was killed"
    assert res.success and res.failed == 0 and res.done == res.runs == len(ids) == 6
    names = [p.name for p in (store / "runs").iterdir() if not p.name.startswith(".")]
    assert sorted(names) == sorted(f"{i}.parquet" for i in ids)
    df = pd.read_parquet(store / "runs")
    assert len(df) == 6 and df["run_id"].is_unique and (df["status"] == "ok").all()
    # the runs the killed worker held were made again on the other worker
    lost_ids = {k.removeprefix("mfdopt-run-") for k in killed[0][1]}
    assert lost_ids and lost_ids <= set(df["run_id"])
    # resume on a fresh LocalCluster (--workers): everything is skipped
    again = run_campaign(spec, store, workers=1, progress=False)
    assert (again.done, again.skipped) == (0, 6)
