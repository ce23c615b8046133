"""Report data of a design file: stages, limits, the control comparison of a viscous design."""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from mfdopt.cli import main
from mfdopt.errors import InputError
from mfdopt.report import design_data as dd


@pytest.fixture(scope="module")
def viscous(tmp_path_factory):
    """A viscous design of the short building under 3 s of El Centro."""
    path = tmp_path_factory.mktemp("viscous") / "v.toml"
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        code = main(["design", "--building", "short", "--hazard", "eq:elcentro1940_ns",
                     "--duration", "3", "--device", "viscous", "--c-device", "2e7",
                     "--limit", "drift_ratio=0.003", "--limit", "accel_m_s2=9",
                     "--out", str(path), "--json"])
    doc = json.loads(out.getvalue().strip().splitlines()[-1])
    assert path.is_file(), doc
    return code, doc, path


def test_the_file_records_what_the_design_was_made_for(viscous):
    _, doc, path = viscous
    d = dd.read_design_result(path)
    assert d.kind == "viscous" and d.building_name == "short"
    assert d.hazards == ("eq:elcentro1940_ns",) and d.duration == 3.0 and d.seed == 0
    (lim,) = d.limits
    assert (lim.hazard, lim.drift_ratio, lim.accel_m_s2) == ("*", 0.003, 9.0)
    # re-running stage 4 from the file gives the verified peaks of the design command
    ver = dd.verify(d)
    (hz,) = doc["per_hazard"]
    pk = ver.hazards["eq:elcentro1940_ns"].peaks
    assert pk.peak_drift_ratio == pytest.approx(hz["peak_drift_ratio"], rel=1e-9)
    assert pk.peak_accel == pytest.approx(hz["peak_accel_m_s2"], rel=1e-9)
    rows = dd.verification_rows(ver)
    assert {r["key"] for r in rows} == {"drift_ratio", "accel_m_s2"}
    assert all(r["ratio"] == pytest.approx(r["value"] / r["limit"]) for r in rows)


def test_viscous_design_comparison_runs_its_dashpots(viscous):
    _, doc, path = viscous
    d = dd.read_design_result(path)
    unc, runs = dd.compare_controls(d, "eq:elcentro1940_ns",
                                    ["viscous", "passive-on", "smc:1"])
    by = {r.control: r for r in runs}
    (hz,) = doc["per_hazard"]
    assert by["viscous"].success
    # the design's own dashpots: the J1 the design command reported
    assert by["viscous"].indices.J1 == pytest.approx(hz["J1"], rel=1e-9)
    assert by["viscous"].row()["peak_drift_ratio"] == pytest.approx(hz["peak_drift_ratio"])
    for c in ("passive-on", "smc:1"):
        assert by[c].status == "not applicable" and "viscous design" in by[c].message
        assert by[c].row()["J1"] is None


def test_stages_not_run_and_recorded(viscous, tmp_path):
    _, doc, path = viscous
    stages = {r["stage"]: r for r in dd.design_stages(dd.read_design_result(path))}
    # stage 3 as the design command reported it
    assert stages["3 time-history refinement (NLP)"]["status"] == doc["stage_status"]["refine"]
    assert stages["robustness (parameter draws)"]["status"] == "not run"
    # the row shows the design's status; "optimal" when stage 3 converged and was verified
    assert stages["4 verification (re-simulation)"]["status"] == doc["status"]
    assert doc["status"] in ("optimal", "feasible", "infeasible")
    # a file with a refinement status and a [robust] table (written by later stages)
    text = "".join(line for line in path.read_text().splitlines(keepends=True)
                   if not line.startswith("refine_"))
    text = text.replace("[design]\n", '[design]\nrefine_status = "converged"\n'
                        "refine_iterations = 12\n")
    text += '\n[robust]\nstatus = "feasible"\ndraws = 20\nworst_drift_ratio = 0.0029\n'
    later = tmp_path / "later.toml"
    later.write_text(text)
    d = dd.read_design_result(later)
    stages = {r["stage"]: r for r in dd.design_stages(d)}
    assert stages["3 time-history refinement (NLP)"]["status"] == "converged"
    assert "refine_iterations = 12" in stages["3 time-history refinement (NLP)"]["detail"]
    rob = stages["robustness (parameter draws)"]
    assert rob["status"] == "feasible" and "draws = 20" in rob["detail"]
    assert dd.robustness_table(d)["worst_drift_ratio"] == 0.0029


def test_bad_limit_arrays_are_one_line():
    with pytest.raises(InputError, match="must be lists of one length"):
        dd.limits_from_info({"limit_hazards": ["*"], "limit_keys": [], "limit_values": []}, "f")
    with pytest.raises(InputError, match="limit keys"):
        dd.limits_from_info({"limit_hazards": ["*"], "limit_keys": ["drift"],
                             "limit_values": [0.01]}, "f")
    assert dd.limits_from_info({}, "f") == ()
