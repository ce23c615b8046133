"""``mfdopt simulate``, ``building show`` and ``hazard show`` run as a user runs them.

The commands are subprocesses. Until :mod:`mfdopt.cli` registers them, the
same ``add_parsers`` is driven by a small harness that maps errors exactly as
``mfdopt.cli.main`` does (exit code 2, one line, no traceback).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np
import pytest

HARNESS = """
import argparse, sys
from mfdopt.errors import MfdoptError
from mfdopt.report.commands_sim import add_parsers
p = argparse.ArgumentParser(prog="mfdopt")
add_parsers(p.add_subparsers(dest="command", required=True))
a = p.parse_args(sys.argv[1:])
try:
    sys.exit(int(a.func(a) or 0))
except MfdoptError as exc:
    print(f"mfdopt: error: {exc}", file=sys.stderr)
    sys.exit(2)
"""


def _wired() -> bool:
    from mfdopt.cli import build_parser

    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return "simulate" in sub.choices


def run(*args):
    head = ["-m", "mfdopt"] if _wired() else ["-c", HARNESS]
    return subprocess.run(
        [sys.executable, *head, *map(str, args)], capture_output=True, text=True, timeout=600
    )


def _json(r):
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_simulate_earthquake_passive_on_json_parquet_plots(tmp_path):
    import pyarrow.parquet as pq

    out = tmp_path / "run.parquet"
    plots = tmp_path / "plots"
    r = run("simulate", "--building", "short", "--hazard", "eq:elcentro1940_ns", "--control",
            "passive-on", "--duration", "4", "--out", out, "--json", "--plot", plots)
    assert r.returncode == 0, r.stderr
    res = _json(r)
    assert set(res) == {"indices", "peak_drift_ratio", "peak_accel_m_s2", "wall_s"}
    assert set(res["indices"]) == {"J1", "J2", "J3", "J4"}
    assert 0 < res["indices"]["J1"] < 1.0
    assert res["indices"]["J4"] > 0
    t = pq.read_table(out)
    names = set(t.column_names)
    assert {"time_s", "x10_m", "drift1_m", "acc10_m_s2", "force7_N", "stroke7_m",
            "command7_Pa"} <= names
    time = t.column("time_s").to_numpy()
    assert time[0] == 0 and time[-1] >= 4.0 - 1e-9
    meta = json.loads(t.schema.metadata[b"mfdopt"])
    assert meta["building"] == "short" and meta["control"] == "passive-on"
    assert np.max(np.abs(t.column("drift3_m").to_numpy())) / 4.0 == pytest.approx(
        res["peak_drift_ratio"], rel=0.3
    )
    for f in ("time_histories.png", "peak_profiles.png", "hysteresis.png"):
        assert (plots / f).stat().st_size > 10_000
    assert not list(tmp_path.glob(".*tmp"))


def test_simulate_uncontrolled_is_its_own_reference(tmp_path):
    r = run("simulate", "--building", "dyke3", "--hazard", "eq:elcentro1940_ns", "--control",
            "uncontrolled", "--duration", "2", "--out", tmp_path / "u.parquet", "--json")
    assert r.returncode == 0, r.stderr
    ind = _json(r)["indices"]
    assert ind["J1"] == ind["J2"] == ind["J3"] == 1.0 and ind["J4"] == 0.0


def test_simulate_wind_and_blast_run(tmp_path):
    r = run("simulate", "--building", "short", "--hazard", "wind", "--control", "passive-off",
            "--duration", "10", "--out", tmp_path / "w.parquet", "--json")
    assert r.returncode == 0, r.stderr
    assert _json(r)["peak_drift_ratio"] > 0
    r = run("simulate", "--building", "short", "--hazard", "blast", "--control", "viscous",
            "--duration", "2", "--out", tmp_path / "b.parquet")
    assert r.returncode == 0, r.stderr
    assert "J1 =" in r.stdout


def test_simulate_scaled_to_design_spectrum(tmp_path):
    args = ["simulate", "--building", "short", "--hazard", "eq:elcentro1940_ns", "--control",
            "uncontrolled", "--duration", "3", "--json"]
    a = _json(run(*args, "--out", tmp_path / "a.parquet"))
    b = _json(run(*args, "--scale", "design", "--out", tmp_path / "b.parquet"))
    # a linear building: the scaled run is the unscaled one times the factor
    import pyarrow.parquet as pq

    meta = json.loads(pq.read_table(tmp_path / "b.parquet").schema.metadata[b"mfdopt"])
    k = meta["scale_factor"]
    assert k != 1.0
    assert b["peak_drift_ratio"] == pytest.approx(k * a["peak_drift_ratio"], rel=1e-6)


BAD_BUILDING = """
[building]
name = "bad"
[damping]
type = "rayleigh"
ratio = 0.02
modes = [1, 2]
[[story]]
mass_kg = -5.0
height_m = 3.0
stiffness_N_m = 1e7
[[story]]
mass_kg = 1000.0
height_m = 3.0
stiffness_N_m = 1e7
"""


@pytest.mark.parametrize(
    "args",
    [
        ["--building", "BADFILE", "--hazard", "wind", "--control", "passive-on"],
        ["--building", "nonexistent_building", "--hazard", "wind", "--control", "passive-on"],
        ["--building", "short", "--hazard", "tornado", "--control", "passive-on"],
        ["--building", "short", "--hazard", "eq:no_such_record.csv", "--control", "passive-on"],
        ["--building", "dyke3", "--hazard", "wind", "--control", "passive-on"],
    ],
    ids=["bad-building-file", "unknown-building", "unknown-hazard", "missing-record",
         "no-dampers"],
)
def test_bad_input_exits_2_without_traceback(tmp_path, args):
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD_BUILDING)
    args = [str(bad) if a == "BADFILE" else a for a in args]
    r = run("simulate", *args, "--out", tmp_path / "x.parquet")
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    assert r.stderr.startswith("mfdopt: error:") and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.parquet").exists()


def test_building_show_json_and_text():
    r = run("building", "show", "tall", "--json")
    assert r.returncode == 0, r.stderr
    d = _json(r)
    assert d["name"] == "tall" and d["stories"] == 39
    assert d["periods_s"][0] == pytest.approx(5.28, rel=1e-6)
    assert len(d["damping_ratios"]) == 39
    r = run("building", "show", "dyke3")
    assert r.returncode == 0 and "dyke3" in r.stdout


def test_hazard_show_writes_png(tmp_path):
    out = tmp_path / "eq.png"
    r = run("hazard", "show", "eq:elcentro1940_ns", "--building", "short", "--out", out)
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 10_000
    out = tmp_path / "wind.png"
    r = run("hazard", "show", "wind", "--building", "short", "--duration", "60", "--out", out)
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 10_000
    r = run("hazard", "show", "hail", "--out", tmp_path / "x.png")
    assert r.returncode == 2 and "Traceback" not in r.stderr
