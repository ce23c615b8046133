"""Study folders: results.json, figures and report.md through mfdopt.report.study_files."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from mfdopt.report.study_files import (  # noqa: E402
    rewrite_study_report,
    save_study_figure,
    write_study_report,
    write_study_results,
)


def _figures(res, folder):
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot(res["x"], res["y"])
    return [save_study_figure(fig, folder / "line.png", dpi=50, tight_layout=True)]


def _report(res):
    return f"# study\n\nlast y: {res['y'][-1]}\nfigures: {', '.join(res.get('figures', []))}\n"


def test_results_then_figures_then_report(tmp_path, capsys):
    res = write_study_results({"x": [0, 1], "y": [2, 3]}, tmp_path, _report, _figures)
    # results.json is written before the figures: it holds the numbers only
    assert json.loads((tmp_path / "results.json").read_text()) == {"x": [0, 1], "y": [2, 3]}
    assert res["figures"] == ["line.png"]
    assert (tmp_path / "line.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "report.md").read_text() == "# study\n\nlast y: 3\nfigures: line.png\n"
    assert plt.get_fignums() == []
    assert capsys.readouterr().err == ""
    # --report-only: the same report from the stored JSON, and one line on stderr
    (tmp_path / "report.md").unlink()
    again = rewrite_study_report(tmp_path, _report, _figures)
    assert again["figures"] == ["line.png"]
    assert (tmp_path / "report.md").read_text() == "# study\n\nlast y: 3\nfigures: line.png\n"
    assert capsys.readouterr().err.strip() == f"wrote {tmp_path / 'report.md'} and line.png"
    rewrite_study_report(tmp_path, _report, quiet=True)
    assert capsys.readouterr().err == ""
    assert "figures: \n" in (tmp_path / "report.md").read_text()


def test_figure_keeps_its_size_and_is_closed_when_saving_fails(tmp_path):
    fig, _ = plt.subplots(figsize=(2, 1))
    name = save_study_figure(fig, tmp_path / "a.png", dpi=40)
    png = (tmp_path / "a.png").read_bytes()
    # PNG header: width and height in pixels, not cropped to the drawn area
    assert name == "a.png"
    assert (int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")) == (80, 40)
    fig, _ = plt.subplots()
    with pytest.raises(ValueError):
        save_study_figure(fig, tmp_path / "b.png", dpi=-1)
    assert plt.get_fignums() == [] and not (tmp_path / "b.png").exists()


def test_report_is_replaced_whole(tmp_path):
    write_study_report("old\n", tmp_path)
    path = write_study_report("new\n", tmp_path)
    assert path == tmp_path / "report.md" and path.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]
