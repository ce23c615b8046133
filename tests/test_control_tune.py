"""Controller tuning: it improves its training objective, and its file runs the same numbers."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import pytest

from mfdopt.api import layout_for
from mfdopt.control.cases import control_case
from mfdopt.control.tune import TuneOptions, tune_controller, write_settings
from mfdopt.models.building_io import load_building
from mfdopt.simulate.case import run_case
from mfdopt.simulate.scenarios import hazard
from mfdopt.simulate.structure import build_structure


@pytest.fixture(scope="module")
def setup():
    b = load_building("short")
    st = build_structure(b, layout_for(None, b))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the short runs cut the record before its peak
        sc = {"elcentro": hazard("eq:elcentro1940_ns", duration=3.0).scenario(b)}
    ref = run_case(st, sc["elcentro"], control_case("uncontrolled"), resolve=control_case).peaks
    return st, sc, ref


@pytest.mark.parametrize("kind,evaluations", [("smc", 8), ("clipped-optimal", 5)])
def test_tuning_improves_and_its_file_round_trips(setup, tmp_path, kind, evaluations):
    st, sc, ref = setup
    res = tune_controller(kind, st, sc, "J1+0.5*J2",
                          options=TuneOptions(max_evaluations=evaluations))
    assert res.evaluations <= evaluations
    assert res.objective <= res.start_objective
    if kind == "smc":  # the smc:1 start is not the best on this record
        assert res.objective < res.start_objective - 1e-3
    # the start is the shipped default: smc:1 itself for SMC
    if kind == "smc":
        r1 = run_case(st, sc["elcentro"], control_case("smc:1"), resolve=control_case,
                      reference=ref)
        assert r1.indices.J1 + 0.5 * r1.indices.J2 == pytest.approx(res.start_objective,
                                                                    rel=2e-3)
    path = write_settings(res, tmp_path / f"{kind}.toml", "El Centro 3 s")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the file states every value: nothing is assumed
        case = control_case(f"{kind}:{path}")
    r = run_case(st, sc["elcentro"], case, resolve=control_case, reference=ref)
    assert r.indices.J1 + 0.5 * r.indices.J2 == pytest.approx(res.objective, rel=1e-9)


def test_tune_rejects_unknown_kind_and_objective(setup):
    st, sc, _ = setup
    with pytest.raises(ValueError, match="no tuning space"):
        tune_controller("isdc", st, sc)
    with pytest.raises(ValueError, match="objective"):
        tune_controller("smc", st, sc, "J4")


def test_cli_tune_writes_a_file_simulate_reads(tmp_path):
    out = tmp_path / "smc_tuned.toml"
    cmd = [sys.executable, "-W", "ignore", "-m", "mfdopt", "control", "tune", "--control",
           "smc", "--building", "short", "--hazard", "eq:elcentro1940_ns", "--duration", "2",
           "--max-evaluations", "4", "--out", str(out), "--json", "--quiet"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    last = json.loads(p.stdout.strip().splitlines()[-1])
    assert last["objective"] <= last["start_objective"] and out.is_file()
    sim = subprocess.run([sys.executable, "-W", "ignore", "-m", "mfdopt", "simulate",
                          "--building", "short", "--hazard", "eq:elcentro1940_ns",
                          "--duration", "2", "--control", f"smc:{out}", "--out",
                          str(tmp_path / "r.parquet"), "--json", "--quiet"],
                         capture_output=True, text=True)
    assert sim.returncode == 0, sim.stderr
    ind = json.loads(sim.stdout.strip().splitlines()[-1])["indices"]
    assert ind["J1"] + 0.5 * ind["J2"] == pytest.approx(last["objective"], rel=1e-9)
