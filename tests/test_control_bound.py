"""The clairvoyant bound: exact gradients, replay through the engine, never beaten on its case."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mfdopt.api import layout_for
from mfdopt.control.bound import BoundOptions, clairvoyant_bound, parse_objective
from mfdopt.control.cases import control_case
from mfdopt.control.schedule import read_schedule, write_schedule
from mfdopt.models.building_io import load_building
from mfdopt.simulate.case import run_case
from mfdopt.simulate.engine import Engine, EngineOptions
from mfdopt.simulate.open_loop import open_loop
from mfdopt.simulate.scenarios import hazard
from mfdopt.simulate.structure import build_structure

DURATION = 2.0


@pytest.fixture(scope="module")
def case():
    b = load_building("short")
    st = build_structure(b, layout_for(None, b))
    sc = hazard("eq:elcentro1940_ns", duration=DURATION).scenario(b)
    ref = run_case(st, sc, control_case("uncontrolled"), resolve=control_case).peaks
    return st, sc, ref


@pytest.fixture(scope="module")
def bound(case):
    st, sc, ref = case
    return clairvoyant_bound(st, sc, "J1+0.5*J2", reference=ref,
                             options=BoundOptions(max_iter=25))


def test_parse_objective():
    assert parse_objective("J1") == (1.0, 0.0)
    assert parse_objective("J1 + 0.5*J2") == (1.0, 0.5)
    assert parse_objective("2*J2") == (0.0, 2.0)
    for bad in ("J3", "J1-J2", "", "0*J1"):
        with pytest.raises(ValueError, match="objective"):
            parse_objective(bad)


def test_gradient_matches_finite_differences(case):
    st, sc, ref = case
    ol = open_loop(Engine(st, EngineOptions()), sc.excitation, duration=sc.duration)
    rng = np.random.default_rng(1)
    U = ol.actuation_max[:, None] * rng.uniform(0.2, 0.8, (ol.n_devices, ol.n_periods))
    w, r = (1.0, 0.5), (ref.peak_drift_ratio, ref.peak_accel)
    base = ol.evaluate(U, w, r)
    g = base["grad"] * ol.actuation_max[:, None]  # per unit of the scaled command
    # the largest entries, where the derivative is not lost in rounding
    idx = np.argsort(np.abs(g).ravel())[-4:]
    for flat in idx:
        j, k = np.unravel_index(flat, U.shape)
        step = 1e-5 * ol.actuation_max[j]
        up, dn = U.copy(), U.copy()
        up[j, k] += step
        dn[j, k] -= step
        fd = (ol.evaluate(up, w, r)["f"] - ol.evaluate(dn, w, r)["f"]) / (2 * step)
        assert fd * ol.actuation_max[j] == pytest.approx(g[j, k], rel=2e-3)


def test_bound_replays_through_the_engine(case, bound, tmp_path):
    st, sc, ref = case
    path = write_schedule(tmp_path / "b.csv", bound.time, bound.commands)
    t, U = read_schedule(path)
    np.testing.assert_allclose(U, bound.commands, rtol=1e-8)
    res = run_case(st, sc, control_case(f"schedule:{path}"), resolve=control_case,
                   reference=ref)
    assert res.indices.J1 == pytest.approx(bound.J1, rel=1e-6)
    assert res.indices.J2 == pytest.approx(bound.J2, rel=1e-6)


def test_bound_beats_passive_levels_and_controllers(case, bound):
    st, sc, ref = case
    w1, w2 = bound.weights
    # improvement over the best constant level: the solver did something
    best_level = min(lv["objective"] for lv in bound.levels)
    assert bound.objective < best_level - 0.01
    for control in ("passive-off", "passive:0.3", "passive:0.7", "passive-on", "smc:1",
                    "clipped-optimal"):
        res = run_case(st, sc, control_case(control), resolve=control_case, reference=ref)
        value = w1 * res.indices.J1 + w2 * res.indices.J2
        assert bound.objective <= value, control


def test_passive_level_control():
    with pytest.raises(ValueError, match=r"passive:1.5: give a fraction of full actuation"):
        control_case("passive:1.5")
    assert control_case("passive:0.5").name == "passive:0.5"


def test_schedule_file_errors(tmp_path, case):
    st, _, _ = case
    p = tmp_path / "s.csv"
    p.write_text("time_s,device1\n0,1e6\n0.01,-3\n")
    with pytest.raises(ValueError, match="row 3 has a negative command"):
        read_schedule(p)
    p.write_text("t,device1\n0,1\n")
    with pytest.raises(ValueError, match="expected 'time_s,device1'"):
        read_schedule(p)
    write_schedule(p, np.array([0.0, 0.01]), np.ones((2, 2)))
    with pytest.raises(ValueError, match="2 device columns; the layout has 7"):
        run_case(st, hazard("eq:elcentro1940_ns", duration=0.5).scenario(st.building),
                 control_case(f"schedule:{p}"), resolve=control_case)


def test_cli_bound_json_and_bad_objective(tmp_path):
    cmd = [sys.executable, "-m", "mfdopt", "control", "bound", "--building", "short",
           "--hazard", "eq:elcentro1940_ns", "--duration", "1", "--max-iter", "3", "--quiet"]
    bad = subprocess.run(cmd + ["--objective", "J1*2"], capture_output=True, text=True)
    assert bad.returncode == 2
    assert "Traceback" not in bad.stderr
    assert bad.stderr.strip().splitlines() == [
        "mfdopt: error: objective 'J1*2': term 'J1*2' is not [weight*]J1 or [weight*]J2; "
        "e.g. 'J1+0.5*J2'"]
    out = tmp_path / "b.csv"
    ok = subprocess.run(cmd + ["--objective", "J1", "--out", str(out), "--json"],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    last = json.loads(ok.stdout.strip().splitlines()[-1])
    assert {"status", "objective", "J1", "J2"} <= set(last)
    assert last["objective"] == pytest.approx(last["J1"])
    assert read_schedule(out)[1].shape == (7, last["n_periods"])


def test_a_schedule_file_is_hashed_into_campaign_run_ids(tmp_path):
    from mfdopt.campaign.spec import load_spec

    spec = tmp_path / "spec.toml"
    spec.write_text('[campaign]\nname = "t"\n[[grid]]\nbuildings = ["short"]\n'
                    'hazards = ["eq:elcentro1940_ns"]\nduration_s = 1.0\n'
                    'controls = ["schedule:s.csv"]\n')

    def run_id(level: float) -> str:
        write_schedule(tmp_path / "s.csv", np.arange(100) * 0.01, np.full((7, 100), level))
        s = load_spec(spec)
        return next(r.run_id for r in s.runs.values() if r.control == "schedule:s.csv")

    assert run_id(1e6) != run_id(2e6)
