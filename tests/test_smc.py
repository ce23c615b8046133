"""Sliding mode control: Riccati surface, independent 2-DOF design, reaching, weight sets."""

from __future__ import annotations

import casadi as ca
import control
import numpy as np
import pytest
import scipy.linalg

from mfdopt.control.context import controller_context
from mfdopt.control.passive import passive_case
from mfdopt.control.smc import (
    SMCController,
    SMCOptions,
    SMCWeights,
    available_smc_sets,
    design_smc,
    load_smc_weights,
    sliding_surface,
    smc_force_expression,
    smc_state_weight,
)
from mfdopt.errors import InputError
from mfdopt.hazards import load_shipped
from mfdopt.simulate.engine import Engine, EngineOptions, Excitation
from mfdopt.simulate.sensors import Sensors

DT = 0.001


@pytest.fixture(scope="module")
def dyke(lab_structure):
    """dyke3 with one scaled MFD at story 1 (tests/conftest.py)."""
    return lab_structure



def _two_dof():
    """2-DOF shear building, one force in story 2 (between floors 1 and 2).

    The force acts on both floors, so the regular form mixes the velocities and
    the transformed weight has a cross term Q12 (the test needs it).
    """
    m1, m2, k1, k2, c1, c2 = 1.0e3, 0.8e3, 2.0e6, 1.5e6, 2.0e3, 1.0e3
    M = np.diag([m1, m2])
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    C = np.array([[c1 + c2, -c2], [-c2, c2]])
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ C]])
    Bf = np.r_[0.0, 0.0, Mi @ np.array([1.0, -1.0])][:, None]
    Q = np.diag([1e4, 2e4, 1.0, 3.0])
    return A, Bf, Q


def test_surface_matrix_satisfies_its_riccati_equation():
    A, Bf, Q = _two_dof()
    sf = sliding_surface(A, Bf, Q)
    P, A11, A12, Q11, Q12, Q22 = (sf[k] for k in ("P", "A11", "A12", "Q11", "Q12", "Q22"))
    Qi = np.linalg.inv(Q22)
    At = A11 - A12 @ Qi @ Q12.T
    Qt = Q11 - Q12 @ Qi @ Q12.T
    assert np.abs(Q12).max() > 0.1 * np.abs(Q22).max()  # the cross term matters here
    res = At.T @ P + P @ At - P @ A12 @ Qi @ A12.T @ P + Qt
    assert np.abs(res).max() < 1e-9 * np.abs(Qt).max()
    # regular form: the control enters only the last block, and Lambda Bf = B2
    np.testing.assert_allclose((sf["T"] @ Bf)[:-1], 0.0, atol=1e-15)
    np.testing.assert_allclose(sf["Lambda"] @ Bf, sf["B2"], rtol=1e-12)
    # the sliding motion is stable
    assert np.all(np.linalg.eigvals(A11 - A12 @ sf["K1"]).real < 0)


def test_design_matches_an_independent_two_dof_computation():
    """Hand-built regular form (keep x, rotate the velocities) and python-control's lqr."""
    A, Bf, Q = _two_dof()
    b = Bf[2:, 0]
    nb = np.linalg.norm(b)
    T = np.zeros((4, 4))
    T[0, 0] = T[1, 1] = 1.0
    T[2, 2:] = [b[1] / nb, -b[0] / nb]
    T[3, 2:] = b / nb
    At, Qt = T @ A @ T.T, T @ Q @ T.T
    K1, _, _ = control.lqr(At[:3, :3], At[:3, 3:], Qt[:3, :3], Qt[3:, 3:], Qt[:3, 3:])
    lam_ref = np.hstack([K1, np.eye(1)]) @ T
    lam = sliding_surface(A, Bf, Q)["Lambda"]
    # a sliding surface is defined up to a nonsingular factor: normalise by Lambda Bf
    np.testing.assert_allclose(lam / (lam @ Bf), lam_ref / (lam_ref @ Bf), rtol=1e-7)


def test_sliding_variable_reaches_the_boundary_layer_within_the_bound(dyke):
    """Linear plant, ideal forces, bounded ground motion: |S| <= delta by (|S0| - delta)/eta.

    The ground acceleration is the worst case the switching gain covers,
    ``ag = ag_max sign(Lambda E S)``, which pushes S away from the surface as
    hard as allowed: the bound is then reached (not only respected).
    """
    st = dyke
    ctx = controller_context(st, Sensors(("state",)), DT)
    o = SMCOptions(boundary_layer=0.002, reaching_rate=0.5, ag_max=2.0, observer=False)
    d = design_smc(ctx, "smc2", o)
    k, N = d.Lambda.shape
    Z = ca.SX.sym("Z", N)
    f_des, S = smc_force_expression(Z, ca.DM(d.gains), k, N)
    law = ca.Function("f", [Z], [f_des, S])
    h = 2e-5
    Bf = ctx.B @ ctx.Lam
    M = np.zeros((N + 2, N + 2))
    M[:N, :N], M[:N, N], M[:N, N + 1] = ctx.A, Bf[:, 0], ctx.E_ground
    E = scipy.linalg.expm(M * h)
    Phi, GF, Gg = E[:N, :N], E[:N, N], E[:N, N + 1]
    z = d.Lambda[0] / np.linalg.norm(d.Lambda[0]) ** 2 * 0.05  # S(0) = 0.05 m/s = 25 delta
    s0 = float((d.Lambda @ z)[0])
    bound = (abs(s0) - o.boundary_layer) / o.reaching_rate
    lam_e = float((d.Lambda @ ctx.E_ground)[0])
    t_reach, s_after = None, []
    for i in range(int(1.5 * bound / h)):
        t = i * h
        f, s = law(z)
        s = float(s)
        if t_reach is None and abs(s) <= o.boundary_layer:
            t_reach = t
        elif t_reach is not None:
            s_after.append(abs(s))
        ag = o.ag_max * np.sign(lam_e * s)  # worst case with |ag| <= ag_max
        z = Phi @ z + GF * float(f) + Gg * ag
    assert t_reach is not None and t_reach <= bound + 2 * h
    assert t_reach > 0.98 * bound  # the worst case takes the whole bound
    assert max(s_after) <= 1.01 * o.boundary_layer  # and it stays in the layer


def test_five_shipped_weight_sets_are_distinct_plain_data(dyke):
    names = available_smc_sets()
    assert names == ["smc1", "smc2", "smc3", "smc4", "smc5"]
    ctx = controller_context(dyke, Sensors(("state",)), DT)
    sets = [load_smc_weights(n) for n in names]
    assert all(s.provenance == "ours" for s in sets)
    Qs = [smc_state_weight(ctx, s) for s in sets]
    for i in range(5):
        assert np.all(np.linalg.eigvalsh(Qs[i]) > 0)
        for j in range(i):
            assert not np.allclose(Qs[i], Qs[j])
    dominant = {int(np.argmax([s.drift, s.velocity, s.accel])) for s in sets}
    assert dominant == {0, 1, 2}  # drift-, velocity- and acceleration-weighted designs


def test_user_toml_and_one_line_errors(tmp_path):
    good = tmp_path / "mine.toml"
    good.write_text('[smc]\nname = "mine"\ndrift = 2.0\naccel = 0.5\n', encoding="utf-8")
    w = load_smc_weights(good)
    assert (w.name, w.drift, w.velocity, w.accel) == ("mine", 2.0, 0.0, 0.5)
    cases = {
        "syntax": ('[smc\nname = "x"\n', "TOML syntax error"),
        "table": ('name = "x"\n', "missing [smc]"),
        "unknown": ('[smc]\nname = "x"\ndrfit = 1.0\n', "unknown key(s) drfit"),
        "negative": ('[smc]\nname = "x"\ndrift = -1.0\n', "drift"),
        "text": ('[smc]\nname = "x"\nvelocity = "high"\n', "velocity"),
        "noname": ("[smc]\ndrift = 1.0\n", "needs a name"),
    }
    for stem, (text, msg) in cases.items():
        p = tmp_path / f"{stem}.toml"
        p.write_text(text, encoding="utf-8")
        with pytest.raises(InputError) as exc:
            load_smc_weights(p)
        assert msg in str(exc.value) and str(p) in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(InputError, match="smc1"):
        load_smc_weights("smc9")


def test_full_state_variant_needs_the_state(dyke):
    ctx = controller_context(dyke, Sensors(("accel:all", "force:1")), DT)
    with pytest.raises(InputError, match="state"):
        design_smc(ctx, "smc1", SMCOptions(observer=False))


@pytest.mark.parametrize("observer", [True, False])
def test_closed_loop_reduces_peak_drift_below_passive_off(dyke, observer):
    """dyke3 with the scaled MFD under El Centro time-compressed to 20%, 1 ms control.

    Measured peak story drift (smc2): 1.67 mm observer-based, 1.68 mm
    full-state; passive-off 3.17 mm.
    """
    st = dyke
    sens = Sensors(("accel:all", "stroke:1", "force:1")) if observer else Sensors(("state",))
    ctx = controller_context(st, sens, DT)
    gm = load_shipped("elcentro1940_ns")
    exc = Excitation((gm.time - gm.time[0]) * 0.2, ground_accel=gm.accel, name="elcentro x0.2")
    eng = Engine(st, EngineOptions(jit=False, dt_control=DT), sens)
    r = eng.run(exc, SMCController(design_smc(ctx, "smc2", SMCOptions(observer=observer))),
                duration=6.0)
    _, off = passive_case("passive-off", st)
    r_off = eng.run(exc, off, duration=6.0)

    def peak_drift(res):
        x = res.displacement
        return np.abs(np.diff(np.hstack([np.zeros((x.shape[0], 1)), x]), axis=1)).max()

    assert peak_drift(r) < 0.7 * peak_drift(r_off)
    u = r.commands[:, 0]
    assert np.all((u >= 0) & (u <= st.actuation_max[0]))


def test_weights_validation():
    with pytest.raises(InputError, match="regularization"):
        SMCWeights("x", regularization=0.0)
    with pytest.raises(InputError, match="boundary_layer"):
        SMCOptions(boundary_layer=0.0)
