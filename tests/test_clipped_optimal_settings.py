"""Clipped-optimal settings: today's design kept, TOML reading, weights, Dyke et al. (1996)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import warnings
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg

from mfdopt.control.clipped_optimal import (
    ClippedOptimalController,
    design_clipped_optimal,
    first_frequency,
    lqr_design,
    regulated_output,
)
from mfdopt.control.clipped_optimal_settings import (
    ClippedOptimalSettings,
    RegulatedOutput,
    load_clipped_optimal_settings,
)
from mfdopt.control.context import controller_context
from mfdopt.control.semiactive import reference_force
from mfdopt.errors import InputError, InputWarning
from mfdopt.models.building import modal_analysis
from mfdopt.models.building_io import load_building
from mfdopt.models.layout import uniform_layout
from mfdopt.simulate.sensors import Sensors, measurement_matrices
from mfdopt.simulate.structure import build_structure
from mfdopt.units import G0

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "design" / "controllers" / "dyke1996"
DT = 1e-3


@pytest.fixture(scope="module")
def mr_structure():
    """Dyke et al.'s plant: dyke3 with the MR damper at floor 1 (chevron)."""
    b = load_building("dyke3")
    return build_structure(b, uniform_layout([1], brace="chevron", params="mr-dyke1996"))


@pytest.fixture(scope="module")
def two_mfd_structure():
    """dyke3 with a full-size MFD at stories 1 and 2 (two commanded devices)."""
    b = load_building("dyke3")
    return build_structure(b, uniform_layout([1, 2], brace="chevron", params="mfd-200kN"))


# ---------------------------------------------------------------------------
# default settings = today's design, bit for bit
# ---------------------------------------------------------------------------


def _todays_design(ctx):
    """K and Lc as ``design_clipped_optimal(ctx)`` computed them at commit e96a211.

    The formulas of that commit written out (LQRWeights(1, 0, 1e-4), KalmanNoise()
    defaults, drift ratios and accelerations in g, forces over the reference force),
    operation for operation, so that equality is bit for bit.
    """
    n, k = ctx.n_floors, ctx.n_devices
    fs = np.array([reference_force(ps) for ps in ctx.params])
    D = np.eye(n) - np.eye(n, k=-1)
    Cd = np.hstack([D / ctx.heights[:, None], np.zeros((n, n))])
    BL = ctx.B @ ctx.Lam
    Cz = np.vstack([Cd, ctx.A[n:] / G0])
    Dz = np.vstack([np.zeros((n, k)), BL[n:] / G0])
    W = np.diag(np.r_[np.full(n, 1.0), np.full(n, 0.0)])
    Q = Cz.T @ W @ Cz
    Q = 0.5 * (Q + Q.T)
    N = Cz.T @ W @ Dz
    R = Dz.T @ W @ Dz + 1e-4 * np.diag(1.0 / fs**2)
    R = 0.5 * (R + R.T)
    K, _, _ = control.lqr(ctx.A, BL, Q, R, N)
    Nx = ctx.A.shape[0]
    M = np.zeros((Nx + k + 1, Nx + k + 1))
    M[:Nx, :Nx] = ctx.A
    M[:Nx, Nx:Nx + k] = BL
    M[:Nx, Nx + k] = ctx.E_ground
    Ad = scipy.linalg.expm(M * ctx.dt_control)[:Nx, :Nx]
    G = ctx.E_ground[:, None]
    Qd = G @ G.T * 1.0 * ctx.dt_control
    std = []
    for lab in ctx.sensor_labels:
        kind, j = lab.rsplit("_", 1)
        std.append({"accel": 0.05, "stroke": 1e-4}.get(kind, 0.01 * fs[int(j) - 1]
                                                        if kind == "force" else 1e-3))
    Rd = np.diag(np.square(std))
    C = ctx.Cy
    Qreg = Qd + 1e-12 * np.trace(Qd) * np.eye(Qd.shape[0]) / Qd.shape[0]
    P = scipy.linalg.solve_discrete_are(Ad.T, C.T, Qreg, Rd)
    Lc = P @ C.T @ np.linalg.inv(C @ P @ C.T + Rd)
    return np.asarray(K), Lc


@pytest.mark.parametrize("which", ["mr", "two_mfd"])
def test_default_settings_give_todays_gains_bit_for_bit(which, mr_structure, two_mfd_structure):
    st = mr_structure if which == "mr" else two_mfd_structure
    s = ClippedOptimalSettings()
    assert s.measured == ("accel:all", "stroke:all", "force:all")
    ctx = controller_context(st, s.sensors, DT)
    K0, Lc0 = _todays_design(ctx)
    for d in (design_clipped_optimal(ctx, s), design_clipped_optimal(ctx)):
        assert np.array_equal(d.K, K0)
        assert np.array_equal(d.Lc, Lc0)
        assert np.array_equal(d.u_max, ctx.actuation_max)
        assert d.rules == ("clipped",) * ctx.n_devices and not d.smooth
    # and the law carries those gains
    law, c0 = ClippedOptimalController(design_clipped_optimal(ctx, s)).build_law(
        ctx.n_devices, ctx.n_measurements, DT)
    assert np.array_equal(c0[ctx.A.shape[0]:],
                          np.concatenate([K0.ravel(order="F"), Lc0.ravel(order="F")]))


# ---------------------------------------------------------------------------
# regulated outputs against the sensors' independent rows
# ---------------------------------------------------------------------------


def test_regulated_rows_are_the_sensor_rows_over_their_scales(two_mfd_structure):
    st = two_mfd_structure
    specs = ("drift:2", "drift_ratio:3", "displacement:3", "velocity:1", "accel:2", "force:2")
    s = ClippedOptimalSettings(outputs=tuple(RegulatedOutput.parse(x, 1.0) for x in specs))
    ctx = controller_context(st, s.sensors, DT)
    Cz, Dz, W = regulated_output(ctx, s)
    sens = Sensors(("drift:2", "drift:3", "displacement:3", "velocity:1", "accel:2", "force:2"))
    Cy, DyF, _, _ = measurement_matrices(st, sens)
    h = np.asarray(st.building.heights, float)
    w1 = 2 * np.pi / modal_analysis(st.building).periods[0]  # bare building = plant (MFDs)
    scales = [h[1], h[2], h.sum(), h[0] * w1, G0, reference_force(ctx.params[1])]
    np.testing.assert_allclose(Cz * np.array(scales)[:, None], Cy, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Dz * np.array(scales)[:, None], DyF, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(W, np.eye(6))
    assert first_frequency(ctx) == pytest.approx(w1, rel=1e-9)


def test_output_out_of_range_is_one_line(mr_structure):
    s = ClippedOptimalSettings(outputs=(RegulatedOutput("force", 2, 1.0),),
                               measured=("accel:all", "stroke:all", "force:all"))
    ctx = controller_context(mr_structure, s.sensors, DT)
    with pytest.raises(InputError, match=r"force:2: device 2 is out of range 1..1") as e:
        design_clipped_optimal(ctx, s)
    assert "\n" not in str(e.value)


# ---------------------------------------------------------------------------
# physics of a weight: the floor-3 displacement
# ---------------------------------------------------------------------------


def _stationary_variances(ctx, K):
    """Variances of x3 and of the force under unit white ground acceleration (Lyapunov)."""
    Bf = ctx.B @ ctx.Lam
    Acl = ctx.A - Bf @ K
    X = scipy.linalg.solve_continuous_lyapunov(Acl, -np.outer(ctx.E_ground, ctx.E_ground))
    return X[2, 2], float((K @ X @ K.T)[0, 0]), Acl


def test_weight_on_floor3_displacement_damps_mode1_and_lowers_its_variance(mr_structure):
    """More weight on x3: less x3 variance (an LQR theorem), more force, more mode-1 damping.

    For w1 < w2 the optimal gains satisfy J_w1(K1) <= J_w1(K2) and J_w2(K2) <= J_w2(K1),
    whose sum gives (w2 - w1) (var_x3(K2) - var_x3(K1)) <= 0 under any white input, here
    the ground acceleration. x3 is carried by the first mode, whose damping must rise.
    """
    ctx = controller_context(mr_structure, ClippedOptimalSettings().sensors, DT)
    wn, _ = np.linalg.eig(ctx.A)
    var, force, zeta1 = [], [], []
    for w in (0.0, 1.0, 10.0, 100.0):
        s = ClippedOptimalSettings(outputs=(RegulatedOutput("drift_ratio", "all", 1.0),
                                            RegulatedOutput("displacement", 3, w)))
        K, _, _, _ = lqr_design(ctx, s)
        vx3, vf, Acl = _stationary_variances(ctx, K)
        lam = np.linalg.eigvals(Acl)
        lam1 = lam[np.argmin(np.abs(lam))]
        var.append(vx3)
        force.append(vf)
        zeta1.append(-lam1.real / abs(lam1))
    assert np.all(np.diff(var) < 0)
    assert var[-1] < 0.5 * var[0]
    assert np.all(np.diff(force) > 0)
    assert np.all(np.diff(zeta1) > 0)
    open_loop = np.min(-wn.real / np.abs(wn))
    assert zeta1[0] > open_loop  # the drift-ratio design already damps it


# ---------------------------------------------------------------------------
# TOML
# ---------------------------------------------------------------------------

GOOD = """
[clipped_optimal]
name = "t"
control_weight = 1e-4
sensors = ["accel:all", "stroke:all", "force:all"]
control_period_s = 0.001
outputs = [{ output = "drift_ratio:all", weight = 1.0 }, { output = "accel:3", weight = 0.5 }]

[clipped_optimal.kalman]
ground_intensity_m2_s3 = 2.0
accel_noise_m_s2 = 0.05
stroke_noise_m = 1e-4
force_noise_rel = 0.01
other_noise_si = 1e-3

[clipped_optimal.semiactive]
rule = "clipped"
smooth = false
command_min_si = 0.0
command_max_si = 2.0
"""


def _write(tmp_path, text, name="co.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_reads_a_complete_file_without_warning(tmp_path, mr_structure):
    p = _write(tmp_path, GOOD)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = load_clipped_optimal_settings(p)
    assert s.outputs == (RegulatedOutput("drift_ratio", "all", 1.0),
                         RegulatedOutput("accel", 3, 0.5))
    assert s.noise.ground == 2.0 and s.command_max == 2.0 and s.control_period == 0.001
    assert s.sensors.channels == ("accel:all", "stroke:all", "force:all")
    d = design_clipped_optimal(controller_context(mr_structure, s.sensors, DT), s)
    assert d.u_max.tolist() == [2.0] and d.settings is s


@pytest.mark.parametrize("old, new, where", [
    ('name = "t"', 'name = "t"\nfoo = 1', r"\[clipped_optimal\] unknown key 'foo'"),
    ('weight = 0.5', 'weight = -0.5', r"\[clipped_optimal.outputs\[2\]\] weight = -0.5 must"),
    ('"accel:3"', '"acceleration:3"', r"\[clipped_optimal.outputs\[2\]\] output 'acceleration:3'"
                                      r": unknown kind"),
    ('"accel:3"', '"accel:x"', r"index 'x' is not an integer"),
    ('"stroke:all"', '"strok:all"', r"\[clipped_optimal\] sensors: sensor 'strok:all': unknown"),
    ('"stroke:all"', '"stroke:0"', r"\[clipped_optimal\] sensors: sensor 'stroke:0': index"),
    ('control_weight = 1e-4', 'control_weight = 0', r"\[clipped_optimal\] control_weight = 0"),
    ('control_weight = 1e-4', 'control_weight = "small"', r"control_weight = 'small' must be"),
    ('ground_intensity_m2_s3 = 2.0', 'ground_intensity_m2_s3 = -1',
     r"\[clipped_optimal.kalman\] ground_intensity_m2_s3 = -1 must be a number > 0"),
    ('stroke_noise_m', 'stroke_noise_mm', r"\[clipped_optimal.kalman\] unknown key "
                                          r"'stroke_noise_mm'"),
    ('rule = "clipped"', 'rule = "bang"', r"\[clipped_optimal.semiactive\] rule = 'bang'"),
    ('smooth = false', 'smooth = 0', r"\[clipped_optimal.semiactive\] smooth = 0 must be true"),
    ('command_max_si = 2.0', 'command_max_si = -2.0', r"command_max_si = -2.0 must be"),
    ('outputs = [{ output = "drift_ratio:all", weight = 1.0 }, '
     '{ output = "accel:3", weight = 0.5 }]', 'outputs = [{ output = "accel:3", weight = 0.0 }]',
     r"every output weight is 0"),
    ('{ output = "accel:3", weight = 0.5 }', '{ output = "accel:3" }',
     r"\[clipped_optimal.outputs\[2\]\] needs a weight"),
    ('{ output = "accel:3", weight = 0.5 }', '{ output = "accel:3", weight = 0.5, scale = 2 }',
     r"\[clipped_optimal.outputs\[2\]\] unknown key 'scale'"),
    ('sensors = ["accel:all", "stroke:all", "force:all"]', '', r"needs sensors"),
    ('[clipped_optimal]', '[clipped-optimal]', r"unknown table or key 'clipped-optimal' at "
                                               r"the top level"),
])
def test_reading_errors_are_one_line_naming_file_table_and_key(tmp_path, old, new, where):
    assert old in GOOD
    p = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(InputError, match=where) as e:
        load_clipped_optimal_settings(p)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(str(p))


def test_a_file_without_the_table_is_one_line(tmp_path):
    p = _write(tmp_path, "# nothing here\n")
    with pytest.raises(InputError, match=r"missing \[clipped_optimal\] table") as e:
        load_clipped_optimal_settings(p)
    assert "\n" not in str(e.value) and str(e.value).startswith(str(p))


def test_missing_optional_keys_warn_once_naming_the_defaults(tmp_path):
    text = GOOD.split("[clipped_optimal.kalman]")[0]
    with pytest.warns(InputWarning) as rec:
        s = load_clipped_optimal_settings(_write(tmp_path, text))
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "kalman.ground_intensity_m2_s3 = 1" in msg and "semiactive.rule = clipped" in msg
    assert "\n" not in msg
    assert s.noise.ground == 1.0 and s.semiactive.rule == "clipped"


def test_design_refuses_other_sensors_period_or_limits(tmp_path, mr_structure):
    s = load_clipped_optimal_settings(_write(tmp_path, GOOD))
    ctx = controller_context(mr_structure, Sensors(("accel:all", "force:1")), DT)
    with pytest.raises(InputError, match="run the engine with settings.sensors"):
        design_clipped_optimal(ctx, s)
    with pytest.raises(InputError, match="control period of 0.001 s"):
        design_clipped_optimal(controller_context(mr_structure, s.sensors, 2 * DT), s)
    text = GOOD.replace("command_max_si = 2.0", "command_max_si = 3.0")
    s3 = load_clipped_optimal_settings(_write(tmp_path, text, "c3.toml"))
    with pytest.raises(InputError, match=r"command_max = 3 is outside the device limits"):
        design_clipped_optimal(controller_context(mr_structure, s3.sensors, DT), s3)
    with pytest.raises(InputError, match="not both"):
        design_clipped_optimal(controller_context(mr_structure, s.sensors, DT), s,
                               noise=s.noise)


# ---------------------------------------------------------------------------
# Dyke, Spencer, Sain, Carlson (1996), Table 2
# ---------------------------------------------------------------------------

#: largest |simulated / published - 1| of any peak of Table 2, and of each case's rms over its
#: row. Measured (design/controllers/dyke1996/README.md): 27% (passive-off d3 and a3) and
#: 14.3% (passive-off and passive-on); clipped-optimal 18% and 12%. The gap is mostly the
#: record (the 0.02 s digitisation, PGA 0.319 g, against the paper's unknown version): the
#: passive rows, which involve no controller choice, are as far off as the controlled one.
MAX_TOL_PCT = 30.0
RMS_TOL_PCT = 16.0


def _study():
    spec = importlib.util.spec_from_file_location("dyke1996_run", STUDY / "run.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_dyke_settings_file_is_the_published_setup():
    s = load_clipped_optimal_settings(STUDY / "clipped_optimal.toml")
    assert s.measured == ("accel:1", "accel:2", "accel:3", "stroke:1", "force:1")
    assert s.control_period == pytest.approx(1e-3)
    assert (s.semiactive.rule, s.semiactive.smooth) == ("clipped", False)
    assert (s.command_min, s.command_max) == (0.0, 2.25)


def test_dyke1996_table2_reproduced_within_the_measured_tolerance():
    run = _study()
    bare, st = run.structure()
    exc, T, rec = run.excitation()
    assert rec.dt == pytest.approx(0.004) and rec.pga_g == pytest.approx(0.319, abs=1e-3)
    s = run.settings()
    pub = run.published()
    h = np.asarray(st.building.heights, float)
    rows = {}
    for name in run.CASES:
        r = run.simulate(name, bare, st, exc, T, s)
        assert r.success, r.message
        rows[name] = run.peak_row(r, h)
        diff = run.differences(rows[name], pub[name])
        f = run.fit(diff)
        assert f["max_abs_pct"] < MAX_TOL_PCT, (name, diff)
        assert f["rms_pct"] < RMS_TOL_PCT, (name, diff)
    # the paper's findings: clipped-optimal has the smallest top-floor displacement, its
    # first-story drift lies between passive-on's and passive-off's, and it is bang-bang
    x3 = {c: rows[c]["x_cm"][2] for c in run.CASES[1:]}
    assert x3["clipped-optimal"] < x3["passive-on"] < x3["passive-off"]
    d1 = {c: rows[c]["d_cm"][0] for c in run.CASES[1:]}
    assert d1["passive-on"] < d1["clipped-optimal"] < d1["passive-off"]
    assert rows["clipped-optimal"]["commands_V"] == [0.0, 2.25]
    # the story drifts are consistent with the floor displacements (d1 = x1)
    assert rows["uncontrolled"]["d_cm"][0] == pytest.approx(rows["uncontrolled"]["x_cm"][0])


@pytest.mark.slow
def test_dyke1996_peaks_converged_in_the_step_and_study_runs(tmp_path):
    """The engine step of the study (0.2 ms) against 0.1 ms; and run.py --tiny writes."""
    run = _study()
    bare, st = run.structure()
    exc, T, _ = run.excitation()
    s = run.settings()
    h = np.asarray(st.building.heights, float)
    for name in run.CASES:
        a = run.peak_row(run.simulate(name, bare, st, exc, T, s), h)
        run.STEP_S = 1e-4
        b = run.peak_row(run.simulate(name, bare, st, exc, T, s), h)
        run.STEP_S = 2e-4
        for k in ("x_cm", "d_cm", "a_cm_s2"):
            np.testing.assert_allclose(a[k], b[k], rtol=0.02, err_msg=f"{name} {k}")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([sys.executable, str(STUDY / "run.py"), "--tiny", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=900, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    text = (tmp_path / "README.md").read_text()
    assert "| clipped-optimal | Table 2 |" in text and "Generated by" in text
