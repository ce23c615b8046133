"""Lab-test CSV reader: real BRFD lab data, messy-but-valid files, the malformed corpus, the CLI."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mfdopt import units
from mfdopt.errors import InputError
from mfdopt.identification import labdata
from mfdopt.identification.labdata import (
    LabTest,
    check_files,
    format_summary,
    read_lab_csv,
    write_lab_csv,
)

DATA = Path(__file__).parent / "data"
MALFORMED = DATA / "malformed"
MESSY = DATA / "messy"
BRFD = Path(os.environ.get("MFDOPT_FRICTION_TESTS", "/work/shared/data/friction_tests"))

# BRFD README: duration [s] and peak displacement [m] (with a tolerance [m]) per file
_DURATIONS = [70.0, 28.0, 14.0, 7.0, 3.5, 70.0, 28.0, 14.0, 7.0, 70.0, 28.0, 14.0, 7.0]
_PEAKS = [(0.019, 0.001)] * 5 + [(0.039, 0.001)] * 4 + [(0.058, 0.0015)] * 4
BRFD_EXPECTED = {
    "brfd_char_1Hz_36lb_1in.csv": (7.0, units.INCH, 0.001),
    **{
        f"harmonic_test{k:02d}.csv": (d, *p)
        for k, (d, p) in enumerate(zip(_DURATIONS, _PEAKS, strict=True))
    },
}


def brfd_files() -> list[Path]:
    if not BRFD.is_dir():
        return []
    return [BRFD / "brfd_char_1Hz_36lb_1in.csv", *sorted((BRFD / "brfd_dataset2").glob("*.csv"))]


needs_brfd = pytest.mark.skipif(
    not BRFD.is_dir(), reason=f"BRFD lab data not found at {BRFD} (set MFDOPT_FRICTION_TESTS)"
)

# every malformed corpus file and what its one-line message must say
MALFORMED_EXPECTED: dict[str, list[str]] = {
    "missing_force.csv": ["line 1", "no force column", "force_N", "friction_force_"],
    "missing_time.csv": ["line 1", "no time column", "time_s", "time_ms"],
    "duplicate_column.csv": ["'force_N'", "twice", "columns 2 and 4"],
    "two_displacement_units.csv": ["'displacement_m'", "'displacement_mm'", "exactly one"],
    "force_and_friction_force.csv": ["'force_N'", "'friction_force_N'", "exactly one force"],
    "unknown_unit.csv": ["'force_lb'", "unknown unit 'lb'", "force_lbf", "force_kip"],
    "no_unit_suffix.csv": ["'displacement'", "no unit suffix", "displacement_mm"],
    "nan_cell.csv": ["line 13", "'force_N'", "'NaN'", "NaN or inf"],
    "inf_cell.csv": ["line 22", "'displacement_m'", "'inf'"],
    "text_cell.csv": ["line 9", "'force_N'", "'12.5 kN'", "not a number"],
    "empty_cell.csv": ["line 17", "'displacement_m'", "empty cell"],
    "ragged_row.csv": ["line 11", "4 cells", "has 3"],
    "time_repeats.csv": ["line 12", "'time_s'", "repeats", "0.0900", "line 11"],
    "time_not_increasing.csv": ["line 13", "'time_s'", "goes back", "sort the rows"],
    "sampling_gap.csv": ["line 27", "gap in sampling", "0.24 s", "0.75 s", "resample", "split"],
    "too_few_samples.csv": ["only 5 data rows", "at least 20"],
    "empty.csv": ["file is empty"],
    "blank_lines_only.csv": ["file is empty"],
    "comments_only.csv": ["no header line"],
    "header_only.csv": ["header only", "no data rows"],
    "binary.csv": ["binary file", "NUL byte", "UTF-8"],
    "not_utf8.csv": ["not text in a supported encoding", "line 1", "0xfc", "UTF-16 with BOM"],
    "utf16_without_bom.csv": ["UTF-16 text without a byte-order mark", "UTF-16 with BOM"],
    "absurd_displacement.csv": ["line 10", "'displacement_m'", "1e308 m", "beyond the 10 m"],
    "bad_actuation_header.csv": ["line 2", "'# pressure_psi: high'", "number"],
    "actuation_header_unknown_unit.csv": ["line 1", "'pressure_bar'", "pressure_psi"],
    "actuation_conflict.csv": ["line 3", "'pressure_psi'", "disagrees", "(line 1, 300 psi)"],
    "negative_pressure.csv": ["line 19", "'pressure_psi'", "negative pressure -3.5 psi"],
    "negative_pressure_header.csv": ["line 1", "'# pressure_kPa: -100'", "negative"],
    "pressure_and_tension.csv": ["both pressure and tension", "'pressure_psi'", "tension_lbf"],
    "no_header.csv": ["line 1 looks like data", "time_s,displacement_m,force_N"],
}


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mfdopt", *args], capture_output=True, text=True, timeout=300
    )


# --------------------------------------------------------------------------- real lab data


@needs_brfd
def test_all_brfd_files_are_present():
    assert sorted(p.name for p in brfd_files()) == sorted(BRFD_EXPECTED)


@needs_brfd
@pytest.mark.parametrize("path", brfd_files(), ids=lambda p: p.name)
def test_brfd_file_loads_in_si(path):
    test = read_lab_csv(path)
    duration, peak, tol = BRFD_EXPECTED[path.name]
    assert test.path == str(path)
    assert test.rate_hz == pytest.approx(1024.0, rel=1e-3)
    assert test.duration == pytest.approx(duration, abs=2 * test.dt)
    assert test.n == round(duration * 1024) + 1
    assert np.max(np.abs(test.displacement)) == pytest.approx(peak, abs=tol)
    assert np.all(np.abs(test.force) < 30e3)
    # a friction damper pushes both ways with forces of kN
    assert test.force.min() < -10e3 and test.force.max() > 10e3
    assert test.units["displacement"] == "m" and test.units["force"] == "N"
    assert test.actuation is None and test.actuation_kind is None
    assert not test.is_synthetic
    # measured velocity is the rate of the measured stroke
    v_fd = np.gradient(test.displacement, test.time)
    assert test.velocity is not None
    assert np.corrcoef(v_fd, test.velocity)[0, 1] > 0.95


@needs_brfd
def test_brfd_char_file_maps_friction_force_and_ignores_actuator_columns():
    path = BRFD / "brfd_char_1Hz_36lb_1in.csv"
    raw = np.loadtxt(path, delimiter=",", skiprows=1)
    test = read_lab_csv(path)
    np.testing.assert_array_equal(test.force, raw[:, 2])  # friction_force_N, not actuator forces
    np.testing.assert_array_equal(test.velocity, raw[:, 3])
    # 1 Hz for 7 s with an amplitude ramp: 7 cycles, two reversals each
    assert check_files([path])[0]["reversals"] == 14


# --------------------------------------------------------------------------- messy but valid


def test_utf16_with_bom_reads_like_utf8():
    # Excel's "Unicode text" export: UTF-16 LE with a byte-order mark
    raw = (MESSY / "utf16_excel_unicode.csv").read_bytes()
    assert raw.startswith(b"\xff\xfe")
    test = read_lab_csv(MESSY / "utf16_excel_unicode.csv")
    assert test.n == raw.decode("utf-16").count("\n") - 1
    assert test.units == {"time": "s", "displacement": "m", "force": "N"}
    assert test.displacement[1] == pytest.approx(1.253332e-03, rel=1e-12)


def test_imperial_bom_crlf_file_converts_to_si():
    test = read_lab_csv(MESSY / "imperial_bom_crlf.csv")
    assert test.n == 300
    assert test.units == {
        "time": "s",
        "displacement": "in",
        "force": "kip",
        "velocity": "in_s",
        "pressure": "psi",
    }
    t = test.time
    # written as 1 in * sin(2 pi t), 6 decimals in inches
    x = units.INCH * np.sin(2 * np.pi * t)
    np.testing.assert_allclose(test.displacement, x, rtol=0, atol=0.5e-6 * units.INCH)
    np.testing.assert_allclose(
        test.velocity, 2 * np.pi * units.INCH * np.cos(2 * np.pi * t), atol=1e-6
    )
    assert np.max(np.abs(test.force)) == pytest.approx(4 * units.KIP, rel=1e-3)
    assert test.actuation_kind == "pressure"
    np.testing.assert_allclose(test.actuation, 500 * units.PSI, rtol=1e-15)
    assert test.actuation.shape == test.time.shape
    assert test.metadata == {"source": "hand-made messy export, MTS-style", "operator": "lab B"}
    assert not test.is_synthetic


def test_metric_ms_pressure_column_file():
    test = read_lab_csv(MESSY / "metric_ms_pressure_column.csv")
    assert test.n == 250  # trailing ",,,," rows are not samples
    assert test.dt == pytest.approx(2e-3, rel=1e-12)
    assert test.rate_hz == pytest.approx(500.0)
    assert test.duration == pytest.approx(0.498)
    assert np.max(np.abs(test.displacement)) == pytest.approx(0.008, rel=1e-3)
    assert np.max(np.abs(test.force)) == pytest.approx(12e3, rel=1e-3)
    assert test.velocity is None
    assert test.actuation_kind == "pressure"
    np.testing.assert_allclose(test.actuation, 3e6, atol=1.1e3)
    assert test.units["time"] == "ms" and test.units["pressure"] == "MPa"
    assert test.is_synthetic


def test_band_tension_header_file():
    test = read_lab_csv(MESSY / "band_tension_header.csv")
    assert test.n == 120  # a comment and a blank line inside the data are skipped
    assert test.units == {"time": "s", "displacement": "cm", "force": "lbf", "tension": "lbf"}
    assert test.actuation_kind == "tension"
    np.testing.assert_allclose(test.actuation, 36 * units.LBF, rtol=1e-15)
    # written as 2 cm * sin(2 pi t) with 5 decimals in cm, friction force 900 N in lbf
    x = 0.02 * np.sin(2 * np.pi * test.time)
    np.testing.assert_allclose(test.displacement, x, rtol=0, atol=0.5e-7)
    assert np.max(np.abs(test.force)) == pytest.approx(900.0, rel=1e-3)
    assert test.metadata == {"device": "BRFD copy for tests"}


def test_tolerated_mess_written_inline(tmp_path):
    text = (
        "\ufeff# pressure_kPa: 2000\r\n#   free comment without a key\r\n\r\n"
        '  "Time_ms" ,displacement_mm,  Force_N ,extra\r\n'
        + "".join(f" {k * 10} , {k % 3} , {-(k + 0.5)} ,x\r\n" for k in range(25))
        + "\r\n\r\n"
    )
    path = tmp_path / "lab run.csv"
    path.write_bytes(text.encode("utf-8"))
    test = read_lab_csv(path)
    assert test.n == 25
    np.testing.assert_allclose(test.time, 0.01 * np.arange(25))
    np.testing.assert_allclose(test.displacement, 1e-3 * (np.arange(25) % 3))
    np.testing.assert_allclose(test.force, -np.arange(25) - 0.5)
    np.testing.assert_allclose(test.actuation, 2e6)
    assert test.metadata == {}


def test_synthetic_from_file_name(tmp_path):
    src = read_lab_csv(MESSY / "band_tension_header.csv")
    path = tmp_path / "Synthetic_sine.csv"
    write_lab_csv(src, path)
    assert read_lab_csv(path).is_synthetic


# --------------------------------------------------------------------------- writing


@pytest.mark.parametrize("name", sorted(p.name for p in MESSY.glob("*.csv")))
def test_write_read_round_trip_is_exact(tmp_path, name):
    src = read_lab_csv(MESSY / name)
    path = tmp_path / "out.csv"
    write_lab_csv(src, path, header={"written_by": "test"})
    back = read_lab_csv(path)
    for f in ("time", "displacement", "force", "velocity", "actuation"):
        a, b = getattr(src, f), getattr(back, f)
        if a is None:
            assert b is None
        else:
            np.testing.assert_array_equal(a, b)
    assert back.actuation_kind == src.actuation_kind
    assert back.metadata == {**src.metadata, "written_by": "test"}
    assert back.units["displacement"] == "m" and back.units["force"] == "N"
    assert back.units["time"] == "s"
    assert path.read_text(encoding="utf-8").startswith("# ")


def test_write_is_atomic(tmp_path, monkeypatch):
    src = read_lab_csv(MESSY / "metric_ms_pressure_column.csv")
    path = tmp_path / "result.csv"
    path.write_text("old content\n")

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(labdata.os, "replace", fail)
    with pytest.raises(OSError):
        write_lab_csv(src, path)
    assert path.read_text() == "old content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.csv"]
    monkeypatch.undo()
    write_lab_csv(src, path)
    assert read_lab_csv(path).n == src.n
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.csv"]


def test_write_rejects_bad_header_key(tmp_path):
    src = read_lab_csv(MESSY / "metric_ms_pressure_column.csv")
    with pytest.raises(InputError, match="not a simple name"):
        write_lab_csv(src, tmp_path / "x.csv", header={"two words": "x"})
    with pytest.raises(InputError, match="one line"):
        write_lab_csv(src, tmp_path / "x.csv", header={"note": "a\nb"})
    assert not list(tmp_path.iterdir())


def test_labtest_is_frozen_and_checked():
    t = np.linspace(0.0, 1.0, 30)
    test = LabTest("mem", t, np.sin(t), np.cos(t))
    with pytest.raises(dataclasses.FrozenInstanceError):
        test.force = t  # type: ignore[misc]
    with pytest.raises(ValueError):
        test.force[0] = 1.0  # arrays are read-only
    assert test.n == 30 and test.dt == pytest.approx(1 / 29)
    with pytest.raises(InputError, match="same length"):
        LabTest("mem", t, t[:-1], t)
    with pytest.raises(InputError, match="together"):
        LabTest("mem", t, t, t, actuation=t)


# --------------------------------------------------------------------------- malformed corpus


def test_malformed_corpus_and_expectations_match():
    assert sorted(p.name for p in MALFORMED.iterdir()) == sorted(MALFORMED_EXPECTED)


@pytest.mark.parametrize("name", sorted(MALFORMED_EXPECTED))
def test_malformed_file_raises_one_line_error(name):
    path = MALFORMED / name
    with pytest.raises(InputError) as info:
        read_lab_csv(path)
    msg = str(info.value)
    assert "\n" not in msg and "\r" not in msg
    assert msg.startswith(str(path) + ": ")
    for part in MALFORMED_EXPECTED[name]:
        assert part in msg, f"{part!r} not in {msg!r}"
    # every message says what to do after the diagnosis
    assert ";" in msg


def test_reader_options():
    assert read_lab_csv(MALFORMED / "too_few_samples.csv", min_samples=5).n == 5
    with pytest.raises(InputError, match="at least 6"):
        read_lab_csv(MALFORMED / "too_few_samples.csv", min_samples=6)
    # a 0.51 s step with a 0.01 s median step is accepted only by a factor above 51
    gap = MALFORMED / "sampling_gap.csv"
    assert read_lab_csv(gap, max_gap_factor=60).n == 40
    with pytest.raises(InputError, match="x50"):
        read_lab_csv(gap, max_gap_factor=50)
    with pytest.raises(InputError, match="min_samples"):
        read_lab_csv(gap, min_samples=1)
    with pytest.raises(InputError, match="max_gap_factor"):
        read_lab_csv(gap, max_gap_factor=1.0)


def test_missing_path_and_directory(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        read_lab_csv(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="directory"):
        read_lab_csv(tmp_path)


@pytest.mark.parametrize(
    "body, expected",
    [
        ("time_s,displacement_m,force_kn\n", "did you mean force_kN?"),
        ("time_stamp,displacement_m,force_N\n", "unknown unit 'stamp'"),
        ("time_s,displacement_m,force_N,force_N_2\n", "unknown unit 'N_2'"),
        ("time_s,displacement_m,force_N,velocity_m_s,velocity_in_s\n", "exactly one velocity"),
        ("# tension_lbf: 36\n# tension_N: 160\ntime_s,displacement_m,force_N\n", "already"),
        ("# pressure: 5\ntime_s,displacement_m,force_N\n", "no unit suffix"),
        ("time_s,displacement_m,force_N\n0,0,1_000\n", "text '1_000'"),
        ("time_s,displacement_m,force_N\n0,0,1e999\n", "overflows"),
        ("time_s,displacement_m,force_N\n0,0,\u0661\n", "not a number"),
    ],
)
def test_more_errors(tmp_path, body, expected):
    path = tmp_path / "case.csv"
    path.write_text(body + "".join(f"{k},{k},{k}\n" for k in range(1, 30)), encoding="utf-8")
    with pytest.raises(InputError, match=expected) as info:
        read_lab_csv(path)
    assert "\n" not in str(info.value)


def test_header_constant_agreeing_with_column_is_fine(tmp_path):
    rows = "".join(f"{k * 0.01},{k * 1e-4},{k},{500 + (k % 3)}\n" for k in range(30))
    path = tmp_path / "p.csv"
    path.write_text("# pressure_psi: 501\ntime_s,displacement_m,force_N,pressure_psi\n" + rows)
    test = read_lab_csv(path)
    # the measured column wins over the nominal header value
    np.testing.assert_allclose(test.actuation / units.PSI, 500 + np.arange(30) % 3)


# --------------------------------------------------------------------------- summaries


def test_summary_is_json_and_physical():
    paths = sorted(MESSY.glob("*.csv"))
    summaries = check_files(paths)
    json.dumps(summaries, allow_nan=False)
    by_name = {Path(s["file"]).name: s for s in summaries}
    imp = by_name["imperial_bom_crlf.csv"]
    assert set(imp) >= {
        "file",
        "samples",
        "duration_s",
        "rate_hz",
        "displacement_range_m",
        "force_range_N",
        "velocity_range_m_s",
        "actuation_kind",
        "actuation_range",
        "reversals",
        "synthetic",
        "units",
    }
    assert imp["samples"] == 300 and imp["rate_hz"] == pytest.approx(100.0)
    assert imp["displacement_range_m"] == pytest.approx([-units.INCH, units.INCH], rel=1e-4)
    assert imp["reversals"] == 6  # three sine cycles starting at zero
    assert imp["actuation_range"] == pytest.approx([500 * units.PSI] * 2)
    met = by_name["metric_ms_pressure_column.csv"]
    # no velocity column: from the gradient of 8 mm at 4 Hz
    amp = 2 * math.pi * 4.0 * 0.008
    assert met["velocity_range_m_s"] == pytest.approx([-amp, amp], rel=0.01)
    assert met["reversals"] == 4 and met["synthetic"] is True
    band = by_name["band_tension_header.csv"]
    assert band["actuation_kind"] == "tension" and band["reversals"] == 5
    for s in summaries:
        text = format_summary(s)
        assert s["file"] in text.splitlines()[0]
        assert 3 <= len(text.splitlines()) <= 8


def test_no_reversals_for_monotonic_stroke(tmp_path):
    path = tmp_path / "ramp.csv"
    path.write_text(
        "time_s,displacement_m,force_N\n" + "".join(f"{k},{k * 1e-3},1\n" for k in range(30))
    )
    assert check_files([path])[0]["reversals"] == 0


# --------------------------------------------------------------------------- command line


@pytest.mark.parametrize("name", sorted(MALFORMED_EXPECTED))
def test_cli_rejects_malformed_file(name):
    path = MALFORMED / name
    res = run_cli("data", "check", str(path))
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert name in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert res.stdout == ""


def test_cli_accepts_messy_files():
    paths = [str(p) for p in sorted(MESSY.glob("*.csv"))]
    res = run_cli("data", "check", *paths)
    assert res.returncode == 0, res.stderr
    for p in paths:
        assert p in res.stdout
    assert "reversals" in res.stdout
    res = run_cli("data", "check", "--json", *paths)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert [s["file"] for s in out["files"]] == paths


@needs_brfd
def test_cli_accepts_brfd_files():
    paths = [str(p) for p in brfd_files()]
    res = run_cli("data", "check", "--json", *paths)
    assert res.returncode == 0, res.stderr
    files = json.loads(res.stdout)["files"]
    assert len(files) == 14
    for s in files:
        lo, hi = s["force_range_N"]
        assert -30e3 < lo < 0 < hi < 30e3
    res = run_cli("data", "check", paths[0])
    assert res.returncode == 0, res.stderr
    assert paths[0] in res.stdout and "reversals" in res.stdout


def test_cli_checks_every_file_and_reports_each_bad_one():
    good = str(MESSY / "band_tension_header.csv")
    bad1 = str(MALFORMED / "nan_cell.csv")
    bad2 = str(MALFORMED / "ragged_row.csv")
    res = run_cli("data", "check", bad1, good, bad2)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("mfdopt: error: ")]
    assert len(errors) == 2
    assert "nan_cell.csv" in errors[0] and "line 13" in errors[0]
    assert "ragged_row.csv" in errors[1] and "line 11" in errors[1]
    assert res.stderr.splitlines()[-1] == "mfdopt: 2 of 3 files failed the check"
    assert f"{good}: OK" in res.stdout  # the good file after a bad one is still checked
    res = run_cli("data", "check", "--json", bad1, good, bad2)
    assert res.returncode == 2
    out = json.loads(res.stdout)
    assert out["ok"] is False
    assert [(f["file"], f["ok"]) for f in out["files"]] == [(bad1, False), (good, True),
                                                            (bad2, False)]
    assert "NaN or inf" in out["files"][0]["error"] and out["files"][1]["samples"] > 0


# --------------------------------------------------------------------------- dialects, headers


def _sine_rows(n=400):
    # the rows the messy excel_europe and unit_in_parentheses files were written from
    return [(k * 0.01, 5 * math.sin(2 * math.pi * 0.5 * k * 0.01),
             3.2 * math.copysign(1, math.cos(2 * math.pi * 0.5 * k * 0.01))) for k in range(n)]


def test_semicolon_decimal_comma_file_reads_like_its_comma_twin():
    """Excel (most of Europe): ';' separators, decimal commas; values in SI like the '.' file."""
    eu = read_lab_csv(MESSY / "excel_europe_semicolon.csv")
    par = read_lab_csv(MESSY / "unit_in_parentheses.csv")
    rows = _sine_rows()
    np.testing.assert_allclose(eu.time, [r[0] for r in rows], atol=1e-12)
    np.testing.assert_allclose(eu.displacement, [round(r[1], 5) * 1e-3 for r in rows], atol=1e-12)
    np.testing.assert_allclose(eu.force, [round(r[2], 4) * 1e3 for r in rows], rtol=1e-12)
    np.testing.assert_array_equal(eu.displacement, par.displacement)
    np.testing.assert_array_equal(eu.force, par.force)
    assert eu.actuation_kind == "pressure"
    assert eu.actuation[0] == pytest.approx(500 * units.PSI, rel=1e-12)


def test_semicolon_with_decimal_point_reads():
    t = read_lab_csv(MESSY / "semicolon_point_decimal.csv")
    assert t.n > 20 and t.time[1] == pytest.approx(0.01)


def test_thousands_separator_is_not_a_number(tmp_path):
    p = tmp_path / "eu.csv"
    lines = ["time_s;displacement_mm;force_N"] + [f"{k},00;{k},5;1.234,5" for k in range(30)]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"line 2, column 'displacement_mm'|'1.234,5'"):
        read_lab_csv(p)


def test_unit_in_parentheses_headers_accepted_with_units():
    t = read_lab_csv(MESSY / "unit_in_parentheses.csv")
    assert t.units["time"] == "s" and t.units["displacement"] == "mm"
    assert t.units["force"] == "kN" and t.units["pressure"] == "psi"
    assert np.max(t.displacement) == pytest.approx(5e-3, rel=1e-4)
    assert np.max(t.force) == pytest.approx(3.2e3, rel=1e-12)


@pytest.mark.parametrize("header, expected", [
    ("Time (sec),Displacement (mm),Force (kN)", "column 'Time (sec)' has unknown unit 'sec'; "
                                                 "rename it to time_s"),
    ("Time (s),Disp (mm),Force (kN)", "no displacement column; rename 'Disp (mm)' to "
                                       "displacement_mm"),
    ("Time (s),Displacement (mm),Load (kN)", "no force column; rename 'Load (kN)' to force_kN"),
    ("Time (s),Displacement (furlong),Force (kN)", "rename it to one of displacement_m, "),
])
def test_header_suggests_the_schema_name(tmp_path, header, expected):
    p = tmp_path / "h.csv"
    p.write_text(header + "\n" + "".join(f"{k * 0.01},{k},1\n" for k in range(30)))
    with pytest.raises(InputError) as info:
        read_lab_csv(p)
    assert expected in str(info.value)
