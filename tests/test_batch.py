"""Batches: several parameter sets or hazards in one compiled call agree with sequential runs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mfdopt.control.passive import PassiveController
from mfdopt.errors import InputError
from mfdopt.simulate.engine import Engine, EngineOptions, Excitation
from mfdopt.simulate.measures import MEASURE_NAMES


def _quake(amp, f, T=0.3):
    t = np.arange(0, T, 0.001)
    return Excitation(t, ground_accel=amp * np.sin(2 * np.pi * f * t) * np.minimum(t / 0.1, 1))


def _agree(a, b, rtol=1e-12):
    for name in MEASURE_NAMES:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=rtol, atol=1e-300,
                                   err_msg=name)


@pytest.fixture(scope="module")
def eng(lab_structure):
    return Engine(lab_structure, EngineOptions(jit=False, dt=0.001))


def test_parameter_sets_in_one_call_agree_with_sequential_runs(eng, lab_structure):
    ctrl = PassiveController(3e5)
    exc = _quake(2.0, 4.0)
    p0 = eng.parameters(ctrl)
    sets = [replace(p0, capacity=np.array([s])) for s in (0.5, 1.0, 1.5)]
    sets.append(p0.with_value("theta[0].sigma0_0", 2 * p0.value("theta[0].sigma0_0",
                                                                 lab_structure), lab_structure))
    sets.append(replace(p0, gains=np.array([6e5])))
    out = eng.run_batch(exc, ctrl, params=sets)
    assert out.success and len(out.measures) == 5
    for m, p in zip(out.measures, sets, strict=True):
        _agree(m, eng.run(exc, ctrl, params=p).measures)
    # the members differ
    assert len({float(m.max_device_force[0]) for m in out.measures}) == 5


def test_hazards_in_one_call_agree_with_sequential_runs(eng):
    ctrl = PassiveController(3e5)
    exs = [_quake(a, f) for a, f in ((1.0, 3.0), (2.0, 5.0), (3.0, 2.0))]
    out = eng.run_batch(exs, ctrl)
    for m, e in zip(out.measures, exs, strict=True):
        _agree(m, eng.run(e, ctrl).measures)


def test_batch_flags_a_diverging_member(eng):
    ctrl = PassiveController(0.0)
    o = replace(eng.options, drift_ratio_limit=1e-4)
    e2 = Engine(eng.structure, o)
    out = e2.run_batch([_quake(0.01, 3.0), _quake(5.0, 3.0)], ctrl)
    assert out.status == ["ok", "diverged"] and not out.success


def test_batch_sizes_must_match(eng):
    with pytest.raises(InputError, match="batch of 3"):
        eng.run_batch([_quake(1, 2)] * 3, params=[eng.parameters()] * 2)
