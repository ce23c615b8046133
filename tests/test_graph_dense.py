"""The dense sub-step of large structures (mfdopt.simulate.graph_dense) against the SX one."""

from __future__ import annotations

import numpy as np
import pytest

from mfdopt.control.passive import PassiveController
from mfdopt.models.building_io import load_building
from mfdopt.models.layout import uniform_layout
from mfdopt.models.parameters import load_parameter_set
from mfdopt.simulate import compile as compile_mod
from mfdopt.simulate import graph, graph_dense
from mfdopt.simulate.engine import Engine, EngineOptions
from mfdopt.simulate.gradients import gradient
from mfdopt.simulate.sensors import sensors_of
from mfdopt.simulate.structure import build_structure, viscous_structure

HISTORIES = ("displacement", "velocity", "acceleration", "device_force", "stroke",
             "stroke_rate", "actuation", "measurements")
PEAKS = ("ks_drift_ratio", "max_drift_ratio", "max_acceleration", "max_device_force",
         "max_stroke", "energy")


def _building(tmp_path, n: int):
    """An ``n``-story shear building (1,000 t floors, stiffness 2:1, T1 = 0.1 n s)."""
    profile = ", ".join(f"{2.0 - i / max(n - 1, 1):.4f}" for i in range(n))
    p = tmp_path / f"b{n}.toml"
    p.write_text(f'[building]\nname = "b{n}"\ntarget_T1_s = {0.1 * n}\n[stories]\n'
                 f"masses_kg = [{', '.join(['1.0e6'] * n)}]\n"
                 f"story_heights_m = [{', '.join(['3.5'] * n)}]\n"
                 f"stiffness_profile = [{profile}]\n"
                 '[damping]\ntype = "rayleigh"\nratio = 0.02\nmodes = [1, 3]\n')
    return load_building(p)


def _structure(tmp_path, n: int, mixed: bool = False):
    """Two 200 kN MFDs in a chevron brace per story; ``mixed``: every third an MR damper
    instead (two device groups whose indices interleave)."""
    b = _building(tmp_path, n)
    lay = uniform_layout(range(1, n + 1), count=2, brace="chevron")
    params = {j: load_parameter_set("mr-dyke1996") for j in range(1, n, 3)} if mixed else None
    return build_structure(b, lay, params=params)


def _run(monkeypatch, st, exc, dense: bool, *, jit: bool = False, sensors=None,
         controller=True):
    monkeypatch.setattr(graph_dense, "DENSE_MIN_STORIES", 1 if dense else 10**6)
    ctrl = PassiveController(st.actuation_max) if controller else None
    return Engine(st, EngineOptions(jit=jit), sensors=sensors).run(exc, ctrl)


def _agree(a, b, rtol=1e-10):
    assert a.success and b.success
    for k in HISTORIES:
        x, y = getattr(a, k), getattr(b, k)
        np.testing.assert_allclose(x, y, rtol=rtol, atol=rtol * max(np.abs(y).max(), 1e-300),
                                   err_msg=k)
    for k in PEAKS:
        np.testing.assert_allclose(getattr(a.measures, k), getattr(b.measures, k),
                                   rtol=rtol, atol=1e-300, err_msg=k)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("MFDOPT_CACHE", str(tmp_path / "cache"))


def test_dense_path_is_taken_from_the_threshold(tmp_path, monkeypatch):
    st = _structure(tmp_path, 4)
    monkeypatch.setattr(graph_dense, "DENSE_MIN_STORIES", 5)
    assert not graph_dense.use_dense(st)
    monkeypatch.setattr(graph_dense, "DENSE_MIN_STORIES", 4)
    assert graph_dense.use_dense(st)
    sub = graph_dense.substep_dense(st, 0.005, float("inf"))[0]
    assert sub.is_a("MXFunction")
    # the cost estimate stands for the SX path's size (for jit="auto" and FLAT_MAX)
    sx = graph.substep_function(st, 0.005, float("inf"))[0]
    assert 0.2 < graph_dense.instructions(sub) / graph_dense.instructions(sx) < 5


def test_dense_substep_code_does_not_grow_with_the_stories(tmp_path):
    counts = []
    for n in (6, 12, 24):
        sub = graph_dense.substep_dense(_structure(tmp_path, n), 0.005, float("inf"))[0]
        counts.append(sub.n_instructions())
    assert counts[0] == counts[1] == counts[2]
    sx = [graph.substep_function(_structure(tmp_path, n), 0.005, float("inf"))[0]
          .n_instructions() for n in (6, 12)]
    assert sx[1] > 2 * sx[0]  # the unrolled SX code grows faster than the stories


def test_twenty_stories_both_paths_agree(tmp_path, monkeypatch, broadband):
    st = _structure(tmp_path, 20)
    exc = broadband(T=0.6, amp=15.0)
    sx = _run(monkeypatch, st, exc, dense=False)
    dn = _run(monkeypatch, st, exc, dense=True)
    assert np.abs(sx.device_force).max() > 1e5  # the devices slide: a nonlinear run
    _agree(dn, sx)


def test_mixed_device_groups_and_acceleration_sensors_agree(tmp_path, monkeypatch, broadband):
    st = _structure(tmp_path, 7, mixed=True)
    assert [g.index.tolist() for g in st.groups] == [[0, 2, 3, 5, 6], [1, 4]]
    exc = broadband(T=0.4, amp=4.0)
    sens = sensors_of("accel:all,stroke:all,force:all")
    _agree(_run(monkeypatch, st, exc, dense=True, sensors=sens),
           _run(monkeypatch, st, exc, dense=False, sensors=sens))


def test_dashpot_structure_agrees(tmp_path, monkeypatch, broadband):
    st = viscous_structure(_structure(tmp_path, 8), 0.01)
    exc = broadband(T=0.4, amp=4.0)
    _agree(_run(monkeypatch, st, exc, dense=True, controller=False),
           _run(monkeypatch, st, exc, dense=False, controller=False))


@pytest.mark.skipif(compile_mod.find_compiler() is None, reason="no C compiler")
def test_compiled_dense_path_agrees(tmp_path, monkeypatch, broadband, cache):
    st = _structure(tmp_path, 10)
    exc = broadband(T=0.4, amp=4.0)
    native = _run(monkeypatch, st, exc, dense=True, jit=True)
    assert native.compiled_c
    _agree(native, _run(monkeypatch, st, exc, dense=False))


def test_gradients_through_the_dense_path_agree(tmp_path, monkeypatch, broadband):
    st = _structure(tmp_path, 5)
    exc = broadband(T=0.3, amp=4.0)
    wrt = ["capacity[0]", "capacity[3]", "theta[2].sigma0_0"]
    out = {}
    for dense in (False, True):
        monkeypatch.setattr(graph_dense, "DENSE_MIN_STORIES", 1 if dense else 10**6)
        eng = Engine(st, EngineOptions(jit=False))
        for mode in ("reverse", "forward"):
            g = gradient(eng, exc, PassiveController(st.actuation_max),
                         measures=["ks_drift_ratio", "energy[1]"], wrt=wrt, mode=mode)
            assert g.success
            out[dense, mode] = g
    ref = out[False, "reverse"].jacobian
    assert np.abs(ref).max() > 0
    for key, g in out.items():
        np.testing.assert_allclose(g.value, out[False, "reverse"].value, rtol=1e-10)
        np.testing.assert_allclose(g.jacobian, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max(),
                                   err_msg=str(key))
