"""Campaign summary: best control per building and hazard, against hand-computed values."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mfdopt.campaign import Store, format_summary, summarize
from mfdopt.errors import InputError


def _row(i, building, hazard, control, J, seed=0, status="ok", scale=""):
    return {"run_id": f"{i:016x}", "campaign": "hand", "building": building,
            "layout": "-" if control == "uncontrolled" else "building", "hazard": hazard,
            "scale": scale, "control": control, "seed": seed, "status": status,
            **({} if J is None else dict(zip(("J1", "J2", "J3", "J4"), J, strict=True)))}


@pytest.fixture()
def store(tmp_path):
    st = Store(tmp_path / "s")
    rows = [
        _row(1, "short", "eq:a", "uncontrolled", (1, 1, 1, 0)),
        _row(2, "short", "eq:a", "passive-on", (0.8, 0.9, 0.7, 0.02), seed=0),
        _row(3, "short", "eq:a", "passive-on", (0.6, 0.7, 0.5, 0.04), seed=1),
        _row(4, "short", "eq:a", "viscous", (0.75, 0.6, 0.6, 0.01)),
        _row(5, "short", "eq:a", "passive-off", None, status="diverged"),
        _row(6, "tall", "eq:a", "passive-off", (0.95, 0.99, 0.9, 0.001), scale="design"),
        _row(7, "tall", "eq:a", "viscous", (0.97, 0.5, 0.9, 0.002), scale="design"),
    ]
    for r in rows:
        st.write_row(r)
    return tmp_path / "s"


def test_summary_best_control_and_ratios_by_hand(store):
    s = summarize(store)
    assert s["runs"] == 7 and s["statuses"] == {"diverged": 1, "ok": 6}
    assert s["controls"] == ["passive-off", "passive-on", "viscous"]
    short, tall = s["rows"]
    assert (short["building"], short["scale"], tall["building"], tall["scale"]) == (
        "short", "", "tall", "design")
    on = short["controls"]["passive-on"]
    # mean of the two seeds: J1 (0.8 + 0.6) / 2 = 0.7, J2 0.8, J3 0.6, J4 0.03
    assert on["n"] == 2
    assert (on["J1"], on["J2"], on["J3"], on["J4"]) == pytest.approx((0.7, 0.8, 0.6, 0.03))
    assert on["J1_J4"] == pytest.approx(0.7 / 0.03) and on["J2_J4"] == pytest.approx(0.8 / 0.03)
    assert short["controls"]["viscous"]["J1_J4"] == pytest.approx(75.0)
    # the diverged passive-off run and the uncontrolled reference are not columns of short
    assert set(short["controls"]) == {"passive-on", "viscous"}
    assert short["best_J1"] == "passive-on"  # 0.7 < 0.75
    assert tall["best_J1"] == "passive-off"  # 0.95 < 0.97 (viscous has the better J2)
    text = format_summary(s)
    line = next(ln for ln in text.splitlines() if ln.startswith("short") and "passive-on" in ln
                and "*" in ln)
    assert "0.7" in line and "23.33" in line


def test_summary_cli_json_and_text(store):
    def run(*a):
        return subprocess.run([sys.executable, "-m", "mfdopt", "campaign", "summary", *a],
                              capture_output=True, text=True, timeout=120)

    out = run(str(store), "--json")
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout.strip().splitlines()[-1])
    assert s["rows"][1]["controls"]["viscous"]["J2_J4"] == pytest.approx(250.0)
    text = run(str(store))
    assert text.returncode == 0 and "best" in text.stdout and "tall" in text.stdout
    bad = run(str(store / "nope"))
    assert bad.returncode == 2 and "no runs/ folder" in bad.stderr


def test_summary_of_a_missing_store_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="no runs/ folder"):
        summarize(tmp_path / "none")


def test_progress_bar_on_a_terminal_plain_lines_otherwise():
    import io

    from mfdopt.campaign.runner import _Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    for stream, tty in ((Tty(), True), (io.StringIO(), False)):
        p = _Progress(3, True, stream)
        for k in range(3):
            p.update(f"run {k}", "ok", 0.5)
        p.close()
        text = stream.getvalue()
        if tty:  # tqdm: one line redrawn with carriage returns, with the count and ETA
            assert "\r" in text and "3/3" in text and "<00:00" in text
        else:
            lines = text.splitlines()
            assert "\r" not in text and len(lines) == 3
            assert lines[2].startswith("mfdopt campaign: [3/3] run 2: ok (0.50 s), ETA 0 s")
