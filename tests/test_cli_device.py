"""The device commands run as a user runs them: as subprocesses."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mfdopt.paths import data_dir

SYNTH = data_dir() / "synthetic_mfd"


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "mfdopt", *map(str, args)],
        capture_output=True, text=True, cwd=cwd, timeout=600,
    )


def test_simulate_test_on_a_csv(tmp_path):
    csv = SYNTH / "synthetic_mfd_harmonic_0.5Hz_1200psi.csv"
    out, png = tmp_path / "sim.csv", tmp_path / "sim.png"
    r = run("simulate-test", "--params", "mfd-prototype", csv, "--out", out, "--plot", png,
            "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    # the truth set reproduces its own synthetic data to the sensor noise (about 20 N)
    assert res["rmse_N"] < 40
    assert res["trac"] > 0.999
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert {"time_s", "force_model_N", "force_measured_N", "stage"} <= set(data.dtype.names)
    assert png.stat().st_size > 10_000


def test_simulate_test_on_a_generated_input(tmp_path):
    out = tmp_path / "h.csv"
    r = run("simulate-test", "--params", "mfd-200kN", "--harmonic", "0.05,0.5,3",
            "--actuation", "1e7", "--out", out, "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert 150e3 < res["peak_force_N"] < 250e3


@pytest.mark.parametrize(
    "args",
    [
        ["--params", "no-such-set", "X.csv"],
        ["--params", "mfd-prototype", "missing.csv"],
        ["--params", "mfd-prototype", "--harmonic", "abc"],
        ["--params", "mfd-prototype", "--harmonic", "0.01,1", "--actuation", "1e9"],
    ],
)
def test_simulate_test_bad_input_is_one_line_exit_2(tmp_path, args):
    r = run("simulate-test", *args, "--out", tmp_path / "o.csv")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o.csv").exists()


def test_data_synth_reproduces_the_shipped_campaign(tmp_path):
    r = run("data", "synth", "--out", tmp_path, "--seed", "2016")
    assert r.returncode == 0, r.stderr
    shipped = sorted(SYNTH.glob("synthetic_*.csv"))
    assert len(shipped) == 14
    for f in shipped:
        assert (tmp_path / f.name).read_bytes() == f.read_bytes(), f.name
        assert "# synthetic: true" in f.read_text().splitlines()[0]
