"""Why ISDC's stability check rejects every sensor-1 candidate of the 3DOF study: the evidence.

    python design/controllers/threedof/stability_check.py [--json]

The check (:meth:`mfdopt.control.isdc.ISDC.check`) computes the rightmost characteristic roots
of the delayed loop ``u = sum_i g_i y(t - i tau)`` closed on the linear ``dyke3`` structure
driven by the desired force itself (an ideal actuator at floor 1), ``y`` the floor-1
(sensor 1) or floor-3 (sensor 3) displacement. This script prints:

1. the plant of the check against one built here from the building's M, K, C (sign and
   units of the force input);
2. the roots of the study's initial setting (tau 0.046 s, gains [0, 3e5] N/m) by the
   check (Chebyshev degree 12, as the study runs it, and 24, 40, 80);
3. the same loop by independent methods: the eigenvalues of its sampled-data model (zero-
   order hold at 0.1 ms and at the 1 ms control period, delays in whole steps), the growth
   rate of a time simulation of that model, and the argument principle on ``det Delta(s)``
   (number of roots with Re > 0);
4. the first-order modal prediction (a delayed displacement ``g y(t - tau)`` adds the
   decay rate ``-phi_k1 phi_ks g sin(w_k tau) / (2 w_k)`` to mode ``k``): for the collocated
   sensor 1 the delay T1/4 is 0.73 T2 and mode 2 gets negative damping;
5. the critical equivalent damping ``c_eq`` (gain magnitude of ISDC's gain shape) over the
   delay range, for d = 2 and d = 4, against the magnitudes the candidates can have;
6. the candidates of the El Centro x0.2 run (rerun here) with their magnitude over the
   critical one along their own gain shape;
7. the loop that is actually run: the MR damper with the clipping realiser, frozen at the
   initial setting (MDC), in free vibration from a mode-2 displacement, in the engine.

The figures are written to ``stability_check.json`` here (the study's report quotes them,
``run.py --report-only``) and, with ``--json``, printed as the last line. About 35 s.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import run  # noqa: E402  (the study's set-up: structure, engine, ISDC controller)

TAU0, G0 = 0.046, 3.0e5  # the study's initial setting (isdc.toml)
DT = 1e-3  # control period [s]


def config() -> dict:
    from mfdopt.textio import read_toml

    cfg = dict(read_toml(HERE / "config.toml", "3DOF study config"))
    cfg.pop("tiny", None)
    return cfg


def independent_plant(b, sensor_floor: int):
    """``z' = A z + B u``, ``y = C z`` from M, K, C: ``u`` [N] pushes floor 1, ``y`` [m]."""
    M, K, C = (np.asarray(m, float) for m in (b.M, b.K, b.C))
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    B = np.r_[np.zeros(n), Mi[:, 0]][:, None]
    Cy = np.zeros((1, 2 * n))
    Cy[0, sensor_floor - 1] = 1.0
    return A, B, Cy


def sampled_loop(A, B, Cy, gains, lag: int, h: float) -> np.ndarray:
    """Transition matrix of the loop sampled at ``h`` (zero-order hold of ``u``).

    ``u_k = sum_i g_i y_{k - i lag}``; state ``[z_k, y_{k-1}, .., y_{k-L}]``, ``L = (d-1) lag``.
    """
    import scipy.linalg

    n = A.shape[0]
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, n + 1))]]) * h)
    Ad, Bd = E[:n, :n], E[:n, n:]
    d = len(gains)
    L = (d - 1) * lag
    T = np.zeros((n + L, n + L))
    # u_k = g_0 C z_k + sum_{i>=1} g_i y_{k - i lag}
    T[:n, :n] = Ad + g_(gains, 0) * (Bd @ Cy)
    for i in range(1, d):
        T[:n, n + i * lag - 1] += gains[i] * Bd[:, 0]
    if L:
        T[n, :n] = Cy[0]  # y_k enters the shift register as the newest delayed sample
        T[n + 1:, n:n + L - 1] = np.eye(L - 1)
    return T


def g_(gains, i):
    return float(gains[i]) if i < len(gains) else 0.0


def growth_rate(T: np.ndarray, n: int, cy: np.ndarray, h: float, t_end: float):
    """Slope [1/s] of log max|y| over T2-long windows in the second half of a simulation."""
    z = np.zeros(T.shape[0])
    z[0] = 1e-3  # 1 mm at floor 1, everything else at rest
    steps = int(round(t_end / h))
    y = np.empty(steps)
    for k in range(steps):
        z = T @ z
        y[k] = cy @ z[:n]
    win = max(1, int(round(0.0632 / h)))  # T2 = 63 ms
    peaks = [np.max(np.abs(y[i:i + win])) for i in range(steps // 2, steps - win + 1, win)]
    tt = h * (steps // 2 + win * np.arange(len(peaks)))
    return float(np.polyfit(tt, np.log(peaks), 1)[0])


def argument_principle(sys_, re_max=200.0, im_max=1000.0, n=400_000) -> int:
    """Zeros of ``det Delta(s)`` in the box ``0 < Re s < re_max``, ``|Im s| < im_max``."""
    from mfdopt.control.delay_stability import characteristic_matrix

    corners = [complex(0, -im_max), complex(re_max, -im_max), complex(re_max, im_max),
               complex(0, im_max), complex(0, -im_max)]
    pts = np.concatenate([np.linspace(a, b, n // 4, endpoint=False)
                          for a, b in zip(corners[:-1], corners[1:], strict=True)]
                         + [[corners[0]]])
    dets = np.array([np.linalg.det(characteristic_matrix(sys_, s)[0]) for s in pts])
    return int(round(np.sum(np.diff(np.unwrap(np.angle(dets)))) / (2 * math.pi)))


def critical_ceq(ctrl, lag: int, d: int, hi: float) -> float:
    """Largest magnitude ``c_eq`` [N s/m] of ISDC's gain shape with abscissa < 0 (bisection)."""
    from mfdopt.control.isdc import damping_gain_shape

    shape = damping_gain_shape(d, lag, DT)
    if ctrl.check(lag, hi * shape) < 0:
        return math.inf
    lo = 0.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ctrl.check(lag, mid * shape) < 0 else (lo, mid)
    return lo


def _ranges(values) -> str:
    """``[5, 6, 7, 9]`` -> ``"5-7, 9"`` (``"none"`` when empty)."""
    v = [int(x) for x in values]
    if not v:
        return "none"
    parts, start = [], v[0]
    for a, b in zip(v, v[1:] + [None], strict=True):
        if b != a + 1:
            parts.append(f"{start}" if start == a else f"{start}-{a}")
            start = b
    return ", ".join(parts)


def ceq_of(gains, tau: float) -> float:
    """ISDC's magnitude: ``c_eq = sum g_i sin(i w tau) / w`` at ``w = pi / (2 tau)``."""
    w = math.pi / (2 * tau)
    g = np.asarray(gains, float)
    return float(np.sum(g * np.sin(np.arange(g.size) * w * tau)) / w)


def free_decay(st, cfg, controller, x0, duration=1.5):
    """Decay rate [1/s] of the floor-1 displacement envelope in the engine from ``x0``."""
    from mfdopt.simulate.loads import Excitation

    eng = run.engine(st, cfg, getattr(controller, "_sensors", None))
    exc = Excitation(np.array([0.0, duration]), ground_accel=np.zeros(2), name="free")
    res = eng.run(exc, controller, duration=duration, initial_state=np.r_[x0, 0 * x0])
    t, y = np.asarray(res.time), np.asarray(res.displacement)[:, 0]
    win = 0.0632
    edges = np.arange(0.0, duration - win + 1e-9, win)
    peaks = np.array([np.max(np.abs(y[(t >= a) & (t < a + win)])) for a in edges])
    rate = float(np.polyfit(edges + win / 2, np.log(peaks), 1)[0])
    return rate, float(peaks[0]), float(peaks[-1]), res.status


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="figures as JSON on the last line")
    args = ap.parse_args(argv)

    from mfdopt.control.delay_stability import delay_stability
    from mfdopt.control.mdc import MDC, MDCSettings
    from mfdopt.simulate.devices import device_force_scale

    cfg = config()
    b, st = run.structure()
    out: dict = {}
    ctrls = {}
    for fl in (1, 3):
        c, _ = run.isdc_controller(st, cfg, fl)
        c.reset(1, DT)
        ctrls[fl] = c

    # 1. the plant of the check against M, K, C
    print("1. plant of the check (ideal actuator, F = -u) against M, K, C")
    for fl in (1, 3):
        A, BF, Cy = ctrls[fl]._plant
        Ai, Bi, Ci = independent_plant(b, fl)
        e = max(np.abs(A - Ai).max() / np.abs(Ai).max(), np.abs(-BF - Bi).max()
                / np.abs(Bi).max(), np.abs(Cy - Ci).max())
        print(f"   sensor {fl}: relative difference {e:.1e} (input of u = -F: 1/m1 = "
              f"{Bi[3, 0]:.5f} 1/kg)")
        out[f"plant_difference_s{fl}"] = float(e)
    A0 = ctrls[1]._plant[0]
    lam = np.linalg.eigvals(A0)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(lam.imag)]
    w = lam.imag
    print("   modes: f " + ", ".join(f"{x / 2 / math.pi:.2f}" for x in w) + " Hz, zeta "
          + ", ".join(f"{-z.real / abs(z) * 100:.2f}" for z in lam) + " %")
    out["modes_Hz"] = (w / 2 / math.pi).tolist()

    # 2. roots by the check
    gains0 = np.array([0.0, G0])
    lag0 = round(TAU0 / DT)
    print(f"2. initial setting tau {TAU0} s, gains {gains0.tolist()} N/m: rightmost roots "
          "by the check")
    for fl in (1, 3):
        sys_ = ctrls[fl]._check_system(lag0, gains0)
        for N in (12, 24, 40, 80):
            r = delay_stability(sys_, n_nodes=N, n_roots=12)
            z = r.roots[0]
            print(f"   sensor {fl}, N = {N:2d}: abscissa {r.abscissa:+.4f} 1/s at "
                  f"{abs(z.imag) / 2 / math.pi:.3f} Hz ({r.status})")
        out[f"abscissa_s{fl}"] = float(r.abscissa)
        out[f"rightmost_Hz_s{fl}"] = float(abs(z.imag) / 2 / math.pi)

    # 3. independent: sampled-data eigenvalues, time simulation, argument principle
    print("3. the same loop by independent methods (plant from M, K, C)")
    for fl in (1, 3):
        Ai, Bi, Ci = independent_plant(b, fl)
        row = {}
        for h in (1e-4, 1e-3):
            T = sampled_loop(Ai, Bi, Ci, gains0, round(TAU0 / h), h)
            mu = np.linalg.eigvals(T)
            k = int(np.argmax(np.abs(mu)))
            s = np.log(mu[k]) / h
            row[h] = (float(s.real), float(abs(s.imag) / 2 / math.pi))
        T = sampled_loop(Ai, Bi, Ci, gains0, round(TAU0 / 1e-4), 1e-4)
        gr = growth_rate(T, 6, Ci[0], 1e-4, 3.0)
        nrhp = argument_principle(ctrls[fl]._check_system(lag0, gains0))
        print(f"   sensor {fl}: sampled-data (ZOH) rightmost root {row[1e-4][0]:+.4f} 1/s at "
              f"{row[1e-4][1]:.3f} Hz (h = 0.1 ms), {row[1e-3][0]:+.4f} 1/s at "
              f"{row[1e-3][1]:.3f} Hz (h = 1 ms, the control period); time simulation "
              f"(3 s, h = 0.1 ms) envelope growth {gr:+.4f} 1/s; argument principle: {nrhp} "
              "roots with Re > 0")
        out[f"zoh_0.1ms_s{fl}"] = row[1e-4][0]
        out[f"zoh_1ms_s{fl}"] = row[1e-3][0]
        out[f"time_sim_growth_s{fl}"] = gr
        out[f"rhp_roots_s{fl}"] = nrhp

    # 4. modal explanation
    print("4. first-order modal prediction of each mode's real part, "
          "-zeta w - phi_k1 phi_ks g sin(w tau) / (2 w)")
    M, K = np.asarray(b.M, float), np.asarray(b.K, float)
    import scipy.linalg

    w2, phi = scipy.linalg.eigh(K, M)  # mass-normalised
    for fl in (1, 3):
        pred = []
        for k in range(3):
            wk = math.sqrt(w2[k])
            zeta_w = -lam[k].real
            p = phi[0, k] * phi[fl - 1, k]
            pred.append(-zeta_w - p * G0 * math.sin(wk * TAU0) / (2 * wk))
        print(f"   sensor {fl}: " + ", ".join(
            f"mode {k + 1} (w tau = {math.sqrt(w2[k]) * TAU0:.2f} rad = "
            f"{math.sqrt(w2[k]) * TAU0 / (2 * math.pi):.2f} T{k + 1}, phi_1 phi_s "
            f"{phi[0, k] * phi[fl - 1, k]:+.5f} 1/kg): {pred[k]:+.3f} 1/s" for k in range(3)))
        out[f"modal_prediction_s{fl}"] = pred

    # 5. critical magnitude over the delay range
    c0 = ceq_of(gains0, TAU0)
    print(f"5. critical c_eq (largest stable magnitude of the gain shape) against the initial "
          f"c_eq = {c0:.0f} N s/m")
    out["initial_ceq"] = c0
    taus = np.arange(5, 151, 1)
    crits = {}
    for fl in (1, 3):
        for d in (2, 4):
            crit = np.array([critical_ceq(ctrls[fl], int(t), d, 64 * c0) for t in taus])
            i = int(np.argmax(crit))
            j = int(np.argmin(np.abs(taus - lag0)))
            print(f"   sensor {fl}, d = {d}: at tau = 46 ms {crit[j]:.0f} N s/m "
                  f"({crit[j] / c0:.3f} x initial); largest over tau in [5, 150] ms "
                  f"{crit[i]:.0f} N s/m ({crit[i] / c0:.3f} x initial) at {taus[i]} ms")
            out[f"crit_ceq_46ms_s{fl}_d{d}"] = float(crit[j])
            out[f"crit_ceq_max_s{fl}_d{d}"] = float(crit[i])
            out[f"crit_ceq_max_tau_ms_s{fl}_d{d}"] = int(taus[i])
            ok = taus[crit > c0]
            print(f"     delays where the initial c_eq is stable: {_ranges(ok)} ms")
            out[f"stable_tau_ms_at_initial_ceq_s{fl}_d{d}"] = _ranges(ok)
            crits[(fl, d)] = dict(zip(taus.tolist(), crit.tolist(), strict=True))

    # 6. the El Centro candidates
    exc, T_ec, _ = run.elcentro(cfg)
    ctrl, sens = run.isdc_controller(st, cfg, 1)
    run.engine(st, cfg, sens).run(exc, ctrl, duration=T_ec)
    ratios, qs, same = [], {}, 0
    for u in ctrl.updates:
        lag = round(u.candidate_tau / DT)
        g = np.asarray(u.candidate_gains)
        cq = ceq_of(g, u.candidate_tau)
        crit = critical_ceq(ctrl, lag, g.size, 64 * c0)
        ratios.append(cq / crit)
        qs.setdefault(u.quantity, []).append(cq / c0)
        # a candidate whose loop is the initial one (d 2 -> 3 pads a zero gain)
        same += bool(lag == lag0 and abs(u.abscissa - out["abscissa_s1"]) < 1e-9)
    tc = sorted({round(1e3 * u.candidate_tau) for u in ctrl.updates if u.quantity == "tau"})
    span = [t for t in crits[(1, 2)] if tc[0] <= t <= tc[-1]]
    cmax = max(crits[(1, 2)][t] for t in span)
    print(f"6. El Centro x0.2, sensor 1, {T_ec:g} s: {len(ctrl.updates)} candidates, "
          f"{sum(u.accepted for u in ctrl.updates)} accepted, {same} of them the initial loop "
          f"itself; candidate c_eq / initial: "
          + ", ".join(f"{q} {min(v):.2f}-{max(v):.2f}" for q, v in qs.items())
          + f"; MI delays {tc[0]}-{tc[-1]} ms, where the critical c_eq (d = 2) is at most "
          f"{cmax:.0f} N s/m ({cmax / c0:.3f} x initial); candidate c_eq / critical c_eq along "
          f"its own shape: {min(ratios):.2f} to {max(ratios):.2f}")
    out["candidates"] = len(ctrl.updates)
    out["candidates_accepted"] = int(sum(u.accepted for u in ctrl.updates))
    out["candidates_initial_loop"] = same
    out["candidate_tau_ms"] = [tc[0], tc[-1]]
    out["crit_ceq_max_over_candidate_taus_s1_d2"] = float(cmax)
    out["candidate_ceq_over_initial"] = {q: [min(v), max(v)] for q, v in qs.items()}
    out["candidate_over_critical"] = [float(min(ratios)), float(max(ratios))]

    # 7. the loop that is run: semi-active, frozen at the initial setting
    x0 = phi[:, 1] / phi[0, 1] * 1e-3  # mode 2, 1 mm at floor 1
    mdc = MDC(MDCSettings(tau=TAU0, gains=(0.0, G0), channels=("displacement_1",),
                          stroke_rate_channels=("stroke_rate_1",),
                          force_capacity=device_force_scale(ctrls[1].context.params[0])),
              ctrls[1].context)
    mdc._sensors = run.isdc_controller(st, cfg, 1)[1]
    from mfdopt.control.passive import PassiveController

    rate_sa, p0, p1, status = free_decay(st, cfg, mdc, x0)
    rate_off, *_ = free_decay(st, cfg, PassiveController(0.0, name="passive-off"), x0)
    print(f"7. engine, free vibration from mode 2 (1 mm at floor 1), 1.5 s: MR damper with the "
          f"clipping realiser at the initial setting (MDC frozen, sensor 1): envelope rate "
          f"{rate_sa:+.2f} 1/s (peak {1e3 * p0:.3f} -> {1e3 * p1:.4f} mm, {status}); "
          f"passive-off {rate_off:+.2f} 1/s; the ideal-actuator loop of the check "
          f"{out['abscissa_s1']:+.2f} 1/s")
    out["semiactive_free_decay_rate"] = rate_sa
    out["passive_off_free_decay_rate"] = rate_off
    from mfdopt.fileio import write_json_atomic

    write_json_atomic(out, HERE / "stability_check.json")
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
