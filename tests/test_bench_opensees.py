"""The OpenSees peer of bench/simulation.py integrates the same model as the engine.

Tiny case: a 3-story shear building under the first 6 s of El Centro 1940 NS,
both tools at 1 ms. Skipped without openseespy (the optional ``bench`` extra).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("openseespy.opensees")

from mfdopt.control.passive import PassiveController  # noqa: E402
from mfdopt.errors import InputError  # noqa: E402
from mfdopt.hazards import load_shipped  # noqa: E402
from mfdopt.models.building import RayleighDamping, scale_to_period, shear_building  # noqa: E402
from mfdopt.models.layout import uniform_layout  # noqa: E402
from mfdopt.models.parameters import load_parameter_set  # noqa: E402
from mfdopt.simulate.engine import Engine, EngineOptions, Excitation  # noqa: E402
from mfdopt.simulate.structure import build_structure  # noqa: E402


def _load_peer():
    path = Path(__file__).resolve().parents[1] / "bench" / "opensees_model.py"
    spec = importlib.util.spec_from_file_location("opensees_model", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


om = _load_peer()
H = 1e-3  # step of both tools [s]
T = 6.0  # duration [s]


@pytest.fixture(scope="module")
def case():
    masses = np.full(3, 9e5)
    k = scale_to_period(masses, np.array([3.0, 2.5, 2.0]), 0.4)
    b = shear_building("tiny3", masses, k, np.full(3, 4.0), RayleighDamping(0.02, (1, 2)))
    rec = load_shipped("elcentro1940_ns")
    exc = Excitation(rec.time - rec.time[0], ground_accel=rec.accel, name=rec.name)
    ps = om.lugre_equivalent(load_parameter_set("mfd-200kN"))
    lay = uniform_layout([1, 2, 3], count=3, brace="diagonal", theta=np.radians(35.0),
                         params=ps.name)
    st = build_structure(b, lay, params={j: ps for j in range(3)})
    return b, exc, st


def _engine(st, exc, h=H):
    ctrl = PassiveController(st.actuation_max, "passive-on") if st.n_nonlinear else None
    return Engine(st, EngineOptions(dt=h)).run(exc, ctrl, duration=T)


def _peer(st, exc, devices=True, h=H):
    return om.run(st, h, T, devices=devices, time=exc.time, ground_accel=exc.ground_accel)


def _history_diff(a, b):
    k = min(a.shape[0], b.shape[0])
    return float(np.abs(a[:k] - b[:k]).max() / np.abs(b[:k]).max())


def test_linear_histories_agree(case):
    b, exc, _ = case
    bare = build_structure(b)
    d = []
    for h in (H, H / 2):
        r = _peer(bare, exc, devices=False, h=h)
        e = _engine(bare, exc, h=h)
        assert r.displacement.shape == e.displacement.shape
        d.append(_history_diff(r.displacement, e.displacement))
    # the difference is Newmark's discretisation error (the engine's building
    # update is exact): small, and second order in the step
    assert d[0] < 1e-3
    assert d[1] < d[0] / 3


def test_bouc_wen_devices_agree(case):
    b, exc, st = case
    r = _peer(st, exc)
    e = _engine(st, exc)
    bare = _engine(build_structure(b), exc)
    pk_r, pk_e = np.abs(r.drift).max(0), np.abs(e.drift).max(0)
    # the devices matter: they cut the peak drifts by more than 10%
    assert np.all(pk_e < 0.9 * np.abs(bare.drift).max(0))
    # same model in both tools: peak drifts within 0.5%, whole histories within 1% of the peak
    # (measured: 0.21% and 0.23% at 1 ms)
    assert np.max(np.abs(pk_r / pk_e - 1)) < 5e-3
    assert _history_diff(r.displacement, e.displacement) < 1e-2


def test_bouc_wen_mapping(case):
    _, _, st = case
    ps = st.params[0]
    f = st.layout.placements[0].magnification
    bw = om.bouc_wen_story(ps, 0.0, f, 2)
    fc = ps.values["Fc0_fwd"]
    assert bw["ko"] / bw["beta"] == pytest.approx(2 * f * fc, rel=1e-12)
    assert bw["beta"] == pytest.approx(f * ps.values["sigma0_0"] / fc, rel=1e-12)
    with pytest.raises(InputError, match="lugre"):
        om.bouc_wen_story(load_parameter_set("mfd-200kN"), 0.0, f, 1)
