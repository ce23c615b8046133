"""Design limits: shipped levels, --limit parsing, [[limit]] tables, one-line errors."""

from __future__ import annotations

import pytest

from mfdopt.design.limits import LEVELS, Limits, limits_for, parse_limit_args, read_limits
from mfdopt.errors import InputError


def test_shipped_levels_are_the_tabulated_numbers():
    # ASCE 7-16 Table 12.12-1 (other structures) and FEMA 356 Table C1-3 (steel MRF)
    expect = {"asce7-II": 0.020, "asce7-III": 0.015, "asce7-IV": 0.010,
              "fema356-IO": 0.007, "fema356-LS": 0.025, "fema356-CP": 0.050}
    assert {k: v.drift_ratio for k, v in LEVELS.items()} == expect
    assert all(v.source for v in LEVELS.values())


def test_parse_limit_args():
    lim = parse_limit_args(["drift_ratio=0.01", "accel_m_s2=3.5", "stroke_m=0.05",
                            "force_ratio=0.02"], hazard="wind")
    assert (lim.hazard, lim.drift_ratio, lim.accel_m_s2, lim.stroke_m, lim.force_ratio) == \
        ("wind", 0.01, 3.5, 0.05, 0.02)
    assert lim.level == "user"
    lv = parse_limit_args(["level=asce7-III", "accel_m_s2=4"])
    assert lv.drift_ratio == 0.015 and lv.level == "asce7-III" and "12.12-1" in lv.source
    # an explicit drift overrides the level's
    assert parse_limit_args(["level=asce7-III", "drift_ratio=0.004"]).drift_ratio == 0.004


@pytest.mark.parametrize(("args", "match"), [
    (["drift_ratio"], "write KEY=VALUE"),
    (["drift=0.01"], "unknown key 'drift'"),
    (["drift_ratio=abc"], "'abc' is not a number"),
    (["drift_ratio=-0.01"], "must be a positive number"),
    (["drift_ratio=2"], "not a percentage"),
    (["stroke_m=0.1", "stroke_m=0.2"], "given twice"),
    (["level=IO"], "unknown level 'IO'"),
    ([], "no limit given"),
])
def test_bad_limit_args(args, match):
    with pytest.raises(InputError, match=match) as err:
        parse_limit_args(args)
    assert "\n" not in str(err.value)


def test_read_limits_and_merge(tmp_path):
    p = tmp_path / "design.toml"
    p.write_text(
        '[design]\nbuilding = "short"\n\n'
        '[[limit]]\nhazard = "*"\nlevel = "fema356-IO"\naccel_m_s2 = 5.0\n\n'
        '[[limit]]\nhazard = "wind"\naccel_m_s2 = 0.2\n\n'
        '[[limit]]\nhazard = "eq:elcentro1940_ns"\ndrift_ratio = 0.004\nforce_ratio = 0.01\n'
    )
    lims = read_limits(p)
    assert [lim.hazard for lim in lims] == ["*", "wind", "eq:elcentro1940_ns"]
    w = limits_for("wind", lims)
    assert (w.drift_ratio, w.accel_m_s2) == (0.007, 0.2)
    e = limits_for("eq:elcentro1940_ns", lims)
    assert (e.drift_ratio, e.accel_m_s2, e.force_ratio) == (0.004, 5.0, 0.01)
    assert limits_for("blast", lims).accel_m_s2 == 5.0
    assert limits_for("blast", [Limits(hazard="wind", drift_ratio=0.01)]) is None


@pytest.mark.parametrize(("text", "match"), [
    ("[design]\n", r"no \[\[limit\]\] tables"),
    ('[[limit]]\ndrift = 0.01\n', "unknown key 'drift'"),
    ('[[limit]]\ndrift_ratio = "0.01"\n', "must be a positive number"),
    ('[[limit]]\nhazard = "wind"\n', "no limit given"),
    ('[[limit]]\nstroke_m = 0.1\n[[limit]]\nstroke_m = 0.2\n', "second"),
    ('[[limit]\n', "TOML syntax error"),
])
def test_bad_design_file(tmp_path, text, match):
    p = tmp_path / "d.toml"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as err:
        read_limits(p)
    assert str(p) in str(err.value) and "\n" not in str(err.value)
