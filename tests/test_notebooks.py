"""The report notebooks executed on small data, rendered to self-contained HTML.

Each notebook runs once per module (a kernel start-up and the notebook's work:
seconds); the tests then read the HTML for the numbers of the input files.
"""

from __future__ import annotations

import contextlib
import html
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from mfdopt.campaign import Store
from mfdopt.cli import main
from mfdopt.models.parameters import load_parameter_set
from mfdopt.paths import data_dir
from mfdopt.plots.report import fmt
from mfdopt.report import notebooks as nbk

REPO = Path(__file__).resolve().parents[1]
SYNTH = data_dir() / "synthetic_mfd"


def text_of(path: Path) -> str:
    """The visible text of an HTML report (tags, styles and image data removed)."""
    s = path.read_text(encoding="utf-8")
    s = re.sub(r"<style.*?</style>", " ", s, flags=re.S)
    s = re.sub(r"<script.*?</script>", " ", s, flags=re.S)
    s = re.sub(r"<[^>]+>", " ", s)
    return " ".join(html.unescape(s).split())


def assert_self_contained(path: Path) -> None:
    s = path.read_text(encoding="utf-8")
    srcs = re.findall(r"""\bsrc\s*=\s*["']([^"']+)""", s)
    assert srcs, "no embedded figure"
    bad = [u[:60] for u in srcs if not u.startswith("data:")]
    assert not bad, f"external src= in the report: {bad}"
    assert not re.search(r"""<link[^>]+href=["']https?:""", s)
    assert "Traceback" not in s


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


# ---------------------------------------------------------------------------
# design report
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    """A tiny friction design (short building, 4 s of El Centro) and its report."""
    tmp = tmp_path_factory.mktemp("design")
    path = tmp / "design.toml"
    code, out, err = _run(["design", "--building", "short", "--hazard", "eq:elcentro1940_ns",
                           "--duration", "4", "--device", "mfd-200kN", "--stroke-m", "0.02",
                           "--brace", "toggle", "--theta1-deg", "31.9", "--theta2-deg", "43.2",
                           "--limit", "drift_ratio=0.0042", "--out", str(path), "--json"])
    doc = json.loads(out.strip().splitlines()[-1])
    assert path.is_file(), err
    res = nbk.render_report("design", {"design": str(path), "controls": None,
                                       "duration_s": None}, tmp / "report.html")
    return doc, path, res


def test_design_report_is_self_contained_with_figures(design):
    _, _, res = design
    assert res.success and res.path.is_file()
    assert_self_contained(res.path)
    # building, hazard, device intervals (none: chosen set), placement, verification
    # profiles, indices, comparison profiles and histories
    assert res.figures >= 7


def test_design_report_tables_hold_the_design_numbers(design):
    doc, path, res = design
    text = text_of(res.path)
    from mfdopt.design.layout_io import read_design

    layout, _, info = read_design(path)
    assert f"{layout.total_devices} devices in {len(layout.placements)} stories" in text
    assert f"total c = {fmt(info['convex_total_c_N_s_m'])} N s/m" in text
    for pl in layout.placements:
        assert re.search(rf"\b{pl.story} {pl.count} toggle 3\.19", text), pl
    # the verification re-runs the design: the peak the design command verified
    (hz,) = doc["per_hazard"]
    assert "verified peak" in text and fmt(hz["peak_drift_ratio"]) in text
    assert fmt(info["binding_ratio"]) in text
    # stage 3 as the design command reported it; the stages the file does not hold: not run
    assert f"3 time-history refinement (NLP) {doc['stage_status']['refine']}" in text
    assert "robustness: not run" in text
    # the default comparison of a friction design, J1 of the passive-on case < 1
    for c in ("passive-off", "passive-on", "smc:1", "viscous"):
        assert re.search(rf"{re.escape(c)} ok 0\.\d+", text), c
    # J1 against J2: the constant-actuation levels and the semi-active controllers
    assert "J1 against J2" in text
    for label in ("passive 0.00 passive", "passive 0.50 passive", "passive 1.00 passive",
                  "smc:1 controller"):
        assert label in text, label
    # the device's parameters (chosen: no intervals) with their values
    ps = load_parameter_set("mfd-200kN")
    assert f"sigma0_0 {fmt(ps.values['sigma0_0'])} N/m" in text
    assert "no intervals" in text


def test_design_report_without_hazards_is_one_line(tmp_path, design):
    _, path, _ = design
    old = tmp_path / "old.toml"
    old.write_text("\n".join(ln for ln in path.read_text().splitlines()
                             if not ln.startswith("hazards")) + "\n")
    from mfdopt.errors import InputError
    from mfdopt.report.design_data import read_design_result

    with pytest.raises(InputError, match=r"\[design\] hazards is missing"):
        read_design_result(old)


# ---------------------------------------------------------------------------
# identification report
# ---------------------------------------------------------------------------

FIT_TESTS = ["synthetic_mfd_harmonic_0.5Hz_500psi.csv", "synthetic_mfd_harmonic_0.5Hz_1500psi.csv"]


@pytest.fixture(scope="module")
def fit_report(tmp_path_factory):
    """The shipped synthetic fit, given a covariance with one known correlation."""
    tmp = tmp_path_factory.mktemp("fit")
    doc = json.loads((REPO / "identification" / "synthetic" / "fitted_mfd3.json").read_text())
    unc = doc["uncertainty"]
    names = ["sigma0_0", "k3", "gamma1"]
    se = [unc[n]["stderr"] for n in names]
    cov = [[se[i] * se[j] * (1.0 if i == j else 0.0) for j in range(3)] for i in range(3)]
    cov[0][1] = cov[1][0] = -0.625 * se[0] * se[1]
    unc["covariance"] = {"names": names, "matrix": cov}
    params = tmp / "params.json"
    params.write_text(json.dumps(doc))
    fit_results = tmp / "fit.json"
    fit_results.write_text(json.dumps({"status": "converged", "success": True, "cost": 1234.5,
                                       "n_iterations": 7, "n_evaluations": 11,
                                       "n_jacobians": 8, "wall_s": 3.25, "parameters": {},
                                       "message": "hand-written account", "warnings": []}))
    tests = [str(SYNTH / f) for f in FIT_TESTS]
    res = nbk.render_report("identification", {"params": str(params), "tests": tests,
                                               "fit_results": str(fit_results)},
                            tmp / "fit.html")
    return params, tests, res


def test_identification_report_numbers(fit_report):
    params, tests, res = fit_report
    assert_self_contained(res.path)
    text = text_of(res.path)
    ps = load_parameter_set(params)
    for n in ("sigma0_0", "k3", "Cs_fwd"):
        u = ps.uncertainty[n]
        assert (f"{n} {fmt(ps.values[n])} {'N/m' if n != 'Cs_fwd' else 'N/u'} "
                f"{fmt(u['stderr'])} {fmt(u['ci95'][0])} {fmt(u['ci95'][1])}") in text, n
    # the per-test errors are those mfdopt predict computes
    from mfdopt.identification.joint import report_tests
    from mfdopt.identification.labdata import read_lab_csv

    for row in report_tests([read_lab_csv(f) for f in tests], ps):
        assert f"{row['file']} 2001" in text
        assert fmt(row["rmse_N"]) in text and fmt(row["trac"]) in text
    # the solver account and the correlation put in by hand
    assert "converged yes 1234.5 7 11 8 3.25 message: hand-written account" in text
    assert "largest correlation: sigma0_0 and k3: -0.625" in text
    # loops (one page of two tests), intervals, two residual figures, correlations
    assert res.figures == 5


# ---------------------------------------------------------------------------
# campaign report
# ---------------------------------------------------------------------------


def _row(i, building, hazard, control, J, seed=0, status="ok", scale="", message=""):
    return {"run_id": f"{i:016x}", "campaign": "hand", "building": building,
            "layout": "-" if control == "uncontrolled" else "building", "hazard": hazard,
            "scale": scale, "control": control, "seed": seed, "status": status,
            "message": message,
            **({} if J is None else dict(zip(("J1", "J2", "J3", "J4"), J, strict=True)))}


def hand_store(root: Path) -> Path:
    """Passive cases with hand-chosen indices (the averages are worked out in the tests)."""
    st = Store(root)
    for r in [
        _row(1, "short", "eq:a", "uncontrolled", (1, 1, 1, 0)),
        _row(2, "short", "eq:a", "passive-on", (0.8, 0.9, 0.7, 0.02), seed=0),
        _row(3, "short", "eq:a", "passive-on", (0.6, 0.7, 0.5, 0.04), seed=1),
        _row(4, "short", "eq:a", "viscous", (0.75, 0.6, 0.6, 0.01)),
        _row(5, "short", "eq:a", "passive-off", None, status="diverged",
             message="diverged at t = 1.5 s"),
        _row(6, "tall", "eq:a", "passive-off", (0.95, 0.99, 0.9, 0.001), scale="design"),
        _row(7, "tall", "eq:a", "viscous", (0.97, 0.5, 0.9, 0.002), scale="design"),
    ]:
        st.write_row(r)
    return root


@pytest.fixture(scope="module")
def campaign_report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("campaign")
    store = hand_store(tmp / "store")
    return nbk.render_report("campaign", {"store": str(store)}, tmp / "campaign.html")


def test_campaign_report_table_4_16_shape(campaign_report):
    assert_self_contained(campaign_report.path)
    text = text_of(campaign_report.path)
    assert "7 runs (1 diverged, 6 ok)" in text
    # J1 per control; passive-on is the mean of two seeds: (0.8 + 0.6) / 2
    assert "short / eq:a - 0.7 0.75 passive-on" in text
    assert "tall / eq:a (design) 0.95 - 0.97 passive-off" in text
    # every index: J1/J4 = 0.7 / 0.03, J2/J4 = 0.8 / 0.03, two runs averaged
    assert "short / eq:a passive-on 0.7 0.8 0.6 0.03 23.33 26.67 2 yes" in text
    assert "tall / eq:a (design) viscous 0.97 0.5 0.9 0.002 485 250 1 no" in text
    assert "diverged at t = 1.5 s" in text
    # two J1-J4 bar charts and the J1 map
    assert campaign_report.figures == 3


# ---------------------------------------------------------------------------
# the runner itself
# ---------------------------------------------------------------------------


def test_notebooks_are_jupytext_scripts_with_a_parameters_cell():
    for kind, name in nbk.NOTEBOOKS.items():
        p = nbk.notebook_path(kind)
        assert p == REPO / "notebooks" / name  # one source: the checkout's notebooks/
        nb = nbk.read_notebook(p)
        tagged = [i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", [])]
        assert len(tagged) == 1, kind
        assert p.read_text().count('# %% tags=["parameters"]') == 1


def test_injecting_an_unknown_parameter_is_one_line():
    from mfdopt.errors import InputError

    nb = nbk.read_notebook(nbk.notebook_path("campaign"))
    with pytest.raises(InputError, match="'stor' is not defined by the notebook"):
        nbk.inject_parameters(nb, {"stor": "x"})
    with pytest.raises(InputError, match="not a plain literal"):
        nbk.inject_parameters(nb, {"store": object()})


def test_a_failing_cell_names_the_cell_and_the_error(tmp_path):
    script = tmp_path / "broken.py"
    script.write_text('# %% tags=["parameters"]\nx = 1\n\n# %%\ny = x + 1\n\n'
                      '# %%\nraise ValueError(f"bad value {y}")\n')
    with pytest.raises(nbk.NotebookError) as e:
        nbk.render_report("campaign", {"x": 2}, tmp_path / "out.html", notebook=script)
    msg = str(e.value)
    assert msg == "report notebook broken.py cell 3 (line 8) failed: ValueError: bad value 3"
    assert not (tmp_path / "out.html").exists()


def test_the_kernel_is_the_python_of_a_fresh_venv(tmp_path):
    """A fresh venv runs the report in its own interpreter, whatever kernelspecs exist.

    The venv has no packages of its own (a .pth file points at this interpreter's
    site-packages and at src/), and a user-level ``python3`` kernelspec naming a
    missing interpreter is put first on the Jupyter path.
    """
    import site
    import sysconfig

    venv = tmp_path / "fresh"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=120)
    py = venv / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                              "['purelib'])"], capture_output=True, text=True,
                             check=True).stdout.strip()
    ours = [sysconfig.get_paths()["purelib"], *site.getsitepackages(), str(REPO / "src")]
    Path(purelib, "mfdopt_test_paths.pth").write_text("\n".join(dict.fromkeys(ours)) + "\n")
    bogus = tmp_path / "jupyter" / "kernels" / "python3"
    bogus.mkdir(parents=True)
    (bogus / "kernel.json").write_text(json.dumps({
        "argv": ["/nonexistent/python", "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "not this one", "language": "python"}))
    script = tmp_path / "where.py"
    script.write_text('# %% tags=["parameters"]\nx = 0\n\n# %%\nimport sys\n'
                      'print("kernel:", sys.executable)\n')
    code = ("import sys; from mfdopt.report.notebooks import render_report; "
            f"render_report('campaign', {{}}, {str(tmp_path / 'w.html')!r}, "
            f"notebook={str(script)!r}); print(sys.executable)")
    # the bogus kernelspec first; then this environment's share/jupyter for nbconvert's
    # templates, which a real fresh venv holds in its own prefix
    jpath = [str(tmp_path / "jupyter"), str(Path(sys.prefix) / "share" / "jupyter")]
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "JUPYTER_PATH": ":".join(jpath),
           "JUPYTER_DATA_DIR": str(tmp_path / "jupyter")}
    r = subprocess.run([str(py), "-c", code], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(py)
    assert f"kernel: {py}" in text_of(tmp_path / "w.html")



def test_a_dying_kernel_is_one_line(tmp_path):
    script = tmp_path / "dies.py"
    script.write_text('# %% tags=["parameters"]\nx = 1\n\n# %%\nimport os\n\nos._exit(3)\n')
    with pytest.raises(nbk.NotebookError) as e:
        nbk.render_report("campaign", {}, tmp_path / "out.html", notebook=script, timeout=120)
    assert str(e.value) == ("report notebook dies.py cell 2 (line 5) failed: the kernel died "
                            "(out of memory?)")
