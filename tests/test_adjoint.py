"""The compiled reverse sweep (simulate/adjoint.py) against the virtual machine's chunk reverse
and central differences: stored period states and checkpoints, seeds, dashpots (load adjoints),
the fallback without C."""

from __future__ import annotations

import numpy as np
import pytest

from mfdopt.control.passive import PassiveController
from mfdopt.simulate import adjoint, graph
from mfdopt.simulate.compile import find_compiler
from mfdopt.simulate.engine import Engine, EngineOptions, Excitation
from mfdopt.simulate.gradients import gradient
from mfdopt.simulate.structure import viscous_structure

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")

MEASURES = ["ks_drift_ratio[0]", "ks_acceleration[2]", "ks_device_force[0]", "energy[0]"]
WRT = ["theta[0].sigma0_0", "capacity[0]", "gains[0]"]


def _keys(st, kind):
    return [k for k in graph.CHUNKS._data if k.kind.startswith(kind) and k.config.h == 0.002
            and k.config.shape == graph.shape_key(st)]


@pytest.fixture(scope="module")
def engines(lab_structure):
    """The same run compiled (jit) and on the virtual machine, chunks of 7 periods."""
    opt = dict(dt=0.002, chunk=7)
    return (Engine(lab_structure, EngineOptions(jit=True, **opt)),
            Engine(lab_structure, EngineOptions(jit=False, **opt)))


def test_compiled_sweep_matches_the_virtual_machine_stored_and_checkpointed(engines,
                                                                            lab_structure,
                                                                            broadband):
    ec, ev = engines
    exc, ctrl = broadband(1.0), PassiveController(3e5)
    gv = gradient(ev, exc, ctrl, measures=MEASURES, wrt=WRT)
    sizes = graph.chunk_sizes(100, 7)
    assert gv.checkpoints == len(sizes) == 15
    # every period state stored (the default budget), then a budget that holds none
    gs = gradient(ec, exc, ctrl, measures=MEASURES, wrt=WRT)
    gc = gradient(ec, exc, ctrl, measures=MEASURES, wrt=WRT, store_bytes=0)
    assert gs.checkpoints == 100 and gc.checkpoints == 15 and gs.chunks == gc.chunks == 15
    assert gs.message == "reverse sweep: compiled, 100 period states stored"
    assert gc.message == "reverse sweep: compiled, 15 checkpoints"
    assert gv.message == "reverse sweep: virtual machine, 15 checkpoints"
    # the compiled sweep ran: its chunks are cached, no virtual-machine reverse was built
    assert [graph.CHUNKS.peek(k) for k in _keys(lab_structure, "adjoint")]
    assert not [k for k in _keys(lab_structure, "ad:") if k.config.jit]
    for g in (gs, gc):
        assert g.success
        np.testing.assert_allclose(g.value, gv.value, rtol=1e-12)
        np.testing.assert_allclose(g.jacobian, gv.jacobian, rtol=1e-9, atol=1e-14)
    assert np.all(np.abs(gv.jacobian[:, [0, 1]]) > 0)
    # and central differences through the compiled engine (as tests/test_gradients.py)
    p0 = ec.parameters(ctrl)
    for q in (0, 1):
        v = p0.value(WRT[q], lab_structure)
        d = 1e-6 * abs(v)
        m = [ec.run(exc, ctrl, params=p0.with_value(WRT[q], v + s * d, lab_structure)).measures
             for s in (1.0, -1.0)]
        fd = np.array([(getattr(m[0], k.split("[")[0])[int(k[-2])]
                        - getattr(m[1], k.split("[")[0])[int(k[-2])]) / (2 * d)
                       for k in MEASURES])
        np.testing.assert_allclose(gs.jacobian[:, q], fd, rtol=1e-4)


def test_compiled_sweep_with_seeds(engines, broadband):
    ec, ev = engines
    exc, ctrl = broadband(0.6, seed=5), PassiveController(2e5)
    W = np.array([[1.0, 0.5], [0.0, -2.0], [3.0, 0.0], [0.25, 1.0]])
    gs = gradient(ec, exc, ctrl, measures=MEASURES, wrt=WRT, seeds=W, store_bytes=0)
    gv = gradient(ev, exc, ctrl, measures=MEASURES, wrt=WRT)
    assert gs.jacobian.shape == (2, 3)
    np.testing.assert_allclose(gs.jacobian, W.T @ gv.jacobian, rtol=1e-9, atol=1e-14)


def test_compiled_sweep_of_dashpot_coefficients_under_wind(lab_structure):
    """Dashpots move Phi, Cy and the load increments: the load adjoints are needed."""
    vs = viscous_structure(lab_structure, 1e-3)
    rng = np.random.default_rng(1)
    t = np.arange(0, 0.6, 0.002)
    f = np.cumsum(rng.standard_normal((t.size, vs.n)), axis=0) * 5.0
    exc = Excitation.forces(0.002, f, name="wind-like")
    meas = ["ks_drift_ratio[0]", "ks_acceleration[2]", "energy[0]", "rms_acceleration[1]"]
    out = []
    for jit in (True, False):
        eng = Engine(vs, EngineOptions(jit=jit, dt=0.002, chunk=20))
        out.append(gradient(eng, exc, None, measures=meas, wrt=["viscous_c[0]"]))
    assert out[0].checkpoints == 60 and out[1].checkpoints == 3
    assert np.all(np.abs(out[1].jacobian) > 0)
    np.testing.assert_allclose(out[0].jacobian, out[1].jacobian, rtol=1e-9)


def test_without_c_the_virtual_machine_sweeps(engines, lab_structure, monkeypatch,
                                                broadband):
    ec, ev = engines
    exc, ctrl = broadband(0.3, seed=7), PassiveController(3e5)
    ref = gradient(ev, exc, ctrl, measures=MEASURES[:2], wrt=WRT)
    for k in _keys(lab_structure, "adjoint"):
        del graph.CHUNKS._data[k]

    def failed(functions, flags=()):
        return functions, False

    monkeypatch.setattr(adjoint, "compile_functions", failed)
    g = gradient(ec, exc, ctrl, measures=MEASURES[:2], wrt=WRT)
    assert g.checkpoints == g.chunks == 5 and g.message.startswith("reverse sweep: virtual")
    vm = gradient(ec, exc, ctrl, measures=MEASURES[:2], wrt=WRT, sweep="vm")
    np.testing.assert_allclose(vm.jacobian, ref.jacobian, rtol=1e-9, atol=1e-14)
    assert [k for k in _keys(lab_structure, "ad:reverse") if k.config.jit]
    np.testing.assert_allclose(g.jacobian, ref.jacobian, rtol=1e-9, atol=1e-14)
    for k in _keys(lab_structure, "adjoint"):  # the failure is remembered, not retried
        assert graph.CHUNKS._data[k] is False
        del graph.CHUNKS._data[k]


def test_store_budget():
    # 600 s of the tall building at 10 ms periods (662 states, 78 channels): checkpointed
    assert not adjoint.stores_states(60_000, 662 + 78)
    # El Centro on the short building (1559 periods, 220 + 20 numbers): stored
    assert adjoint.stores_states(1559, 240)
    assert adjoint.stores_states(10, 100, budget=8000) and not adjoint.stores_states(
        10, 100, budget=7999)
