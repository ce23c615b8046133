"""Benchmark: worst cost of one MDC / VMDC / ISDC control period against a 200 Hz period (5 ms).

Every controller is driven, outside any simulation, by the same recorded
signal (a 1 Hz SDOF's response to a harmonic load plus 5 % noise, 200 Hz,
``--periods`` periods) and every ``command`` call is timed, wall clock
(``perf_counter``) and CPU time of the thread (``thread_time``), in
``--runs`` identical runs. Only periods with a full observation window count
(200 or 1000 samples). Per controller and window:

* ``worst_ms``: the slowest period of the run, each period's time being its
  median over the runs (wall clock): **the figure of the goal**. The median over
  the repeats of the same run keeps a preemption by another process (a shared
  machine) out, unless it hits the same period in most runs; a cost that
  belongs to a period (an update slice) is in every run and stays;
  ``worst_cpu_ms`` the same in CPU time of the thread;
* ``worst_run_ms``: each run's slowest period, median over the runs (wall
  clock; preemptions included), ``worst_run_cpu_ms`` the same in CPU time;
* ``period_ms``: median period without update work (the law only);
  ``update_ms``: median of the periods that do update work; ``amortised_ms``:
  mean over all periods.

ISDC runs its anytime schedule (:mod:`mfdopt.control.isdc`): every
``--every`` periods one sequential update starts, and each following period
runs one bounded slice of it (the MI curve or the gain law; one FNN tree or
``fnn_chunk`` FNN queries; the checked loop; its generator; its eigenvalues; the Newton
refinement and the verdict). ``isdc_oneshot`` is the same controller with
``anytime = false`` (the whole update in its due period, the previous
behaviour) as the baseline of the same run.

Also the parts alone (median and minimum of ``--repeat`` calls, wall clock):
the MI curve, the FNN fractions (lag 50, d_max 5, or 3 on the 200-sample
window) and one stability check of the ISDC check plant, now
(``stability_check``: history-only generator, refinement from the right) and
as before this change (``stability_check_baseline``: full ``(N + 1) n``
generator, 4 eigenvalues refined); and, outside the goal, one check on the
``"context"`` plant of a CLI run (short building, 7 devices, 4 modes, 24
nodes: a generator of size 8 + 24 x 7), which no slicing splits.

Goal: ``worst_update_fraction`` = the largest ``worst_ms`` over the controllers
except the one-shot baseline, divided by 5 ms, <= 0.1. The machine load
(``uptime``) is printed before and after. One JSON object on the last line
with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import time

import numpy as np
from scipy.linalg import expm

from mfdopt.control.delay_stability import (
    _generator,
    delay_stability,
    refine_root,
    sdof_delay_system,
)
from mfdopt.control.embedding import false_nearest_neighbours, mutual_information
from mfdopt.control.isdc import ISDC, ISDCSettings
from mfdopt.control.mdc import MDC, VMDC, MDCSettings, VMDCSettings

DT = 0.005
W = 2 * np.pi
M, K, C = 1.0, W**2, 2 * 0.02 * W


def _signal(n: int) -> np.ndarray:
    A = np.array([[0.0, 1.0], [-K / M, -C / M]])
    Ad = expm(A * DT)
    Bd = np.linalg.solve(A, Ad - np.eye(2)) @ np.array([0.0, 1.0 / M])
    z = np.zeros(2)
    out = np.zeros((n, 2))
    for i in range(n):
        out[i] = z
        z = Ad @ z + Bd * np.sin(W * i * DT)
    rng = np.random.default_rng(0)
    return out + 0.05 * out.std(axis=0) * rng.standard_normal(out.shape)


def _load() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "load average: " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def _median_time(f, repeat: int) -> tuple[float, float]:
    """Median and minimum time of ``repeat`` calls after a warm-up [s]."""
    f()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), min(ts)


def _drive(ctrl, y: np.ndarray, every: int, window: int, runs: int) -> dict:
    wall = np.empty((runs, len(y)))
    cpu = np.empty((runs, len(y)))
    for r in range(runs):
        ctrl.reset(1, DT)
        for i, yy in enumerate(y):
            c0 = time.thread_time()
            t0 = time.perf_counter()
            ctrl.command(i * DT, yy)
            wall[r, i] = time.perf_counter() - t0
            cpu[r, i] = time.thread_time() - c0
    k = np.arange(len(y))
    steady = k >= window  # updates start once the window is full
    due = steady & (k % every == 0)
    med = np.median(wall, axis=0)
    med_cpu = np.median(cpu, axis=0)
    # periods with update work: those whose median time is well above the law alone
    law = float(np.median(med[steady & ~due]))
    work = steady & (med > 3.0 * law)
    return {
        "worst_ms": 1e3 * float(np.max(med[steady])),
        "worst_cpu_ms": 1e3 * float(np.max(med_cpu[steady])),
        "worst_period": int(np.argmax(np.where(steady, med, -np.inf))),
        "worst_run_ms": 1e3 * float(np.median(wall[:, steady].max(axis=1))),
        "worst_run_cpu_ms": 1e3 * float(np.median(cpu[:, steady].max(axis=1))),
        "period_ms": 1e3 * law,
        "update_ms": 1e3 * float(np.median(med[work])) if work.any() else 1e3 * law,
        "amortised_ms": 1e3 * float(np.mean(med[steady])),
    }


def _ms(f, repeat: int) -> dict:
    med, low = _median_time(f, repeat)
    return {"median": 1e3 * med, "min": 1e3 * low}


def _baseline_check(system, n_nodes: int = 24, n_roots: int = 4) -> float:
    """The check as before: full ``(N + 1) n`` generator, ``n_roots`` eigenvalues refined."""
    ev = np.linalg.eigvals(_generator(system, n_nodes))
    ev = ev[np.argsort(-ev.real)][:n_roots]
    return max(refine_root(system, e)[0].real for e in ev if e.imag >= 0)


def _context_isdc():
    """ISDC with the ``"context"`` check on the short building (stroke channels), reset."""
    from mfdopt.control.context import controller_context
    from mfdopt.models.building_io import load_building
    from mfdopt.simulate.sensors import Sensors
    from mfdopt.simulate.structure import build_structure

    b = load_building("short")
    lay = b.layout
    st = build_structure(b, lay)
    ctx = controller_context(st, Sensors(("stroke:all",)), DT)
    m = ctx.n_devices
    s = ISDCSettings(
        tau=0.25,
        gains=(0.0, 1e6),
        channels=tuple(f"stroke_{j + 1}" for j in range(m)),
        force_capacity=2e5,
        stability="context",
    )
    c = ISDC(s, ctx)
    c.reset(m, DT)
    return c, int(round(0.25 / DT))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=3000, help="control periods per run")
    ap.add_argument("--every", type=int, default=20, help="periods between online updates")
    ap.add_argument("--repeat", type=int, default=21)
    ap.add_argument("--runs", type=int, default=11, help="runs of the same signal per controller")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    load_before = _load()
    print(f"machine load before: {load_before}")
    y = _signal(args.periods)
    budget = 1e3 * DT
    rows: dict[str, dict] = {}
    parts: dict[str, dict] = {}
    for window in (200, 1000):
        x = y[:window, 0]
        parts[f"mi_{window}_ms"] = _ms(
            lambda x=x, w=window: mutual_information(x, w // 4), args.repeat
        )
        d_fnn = min(5, (window - 2) // 50)
        parts[f"fnn_{window}_ms"] = _ms(
            lambda x=x, d=d_fnn: false_nearest_neighbours(x, 50, d), args.repeat
        )
        common = dict(tau=0.25, gains=(0.0, 0.5), window=window, recompute_every=args.every)
        isdc = dict(
            **common,
            tau_max=0.6,
            target_force=0.05,
            stability="sdof",
            sdof_mass=M,
            sdof_stiffness=K,
            sdof_damping=C,
        )
        ctrls = {
            "mdc": MDC(MDCSettings(tau=0.25, gains=(0.0, 0.5)), realise=lambda f, v: f),
            "vmdc": VMDC(VMDCSettings(**common, tau_max=0.6), realise=lambda f, v: f),
            "isdc": ISDC(ISDCSettings(**isdc), realise=lambda f, v: f),
            "isdc_oneshot": ISDC(ISDCSettings(**isdc, anytime=False), realise=lambda f, v: f),
        }
        for name, c in ctrls.items():
            rows[f"{name}_{window}"] = _drive(c, y, args.every, window, args.runs)
    for d, gains in ((2, [0.0, 0.5]), (5, [0.1, 0.5, -0.2, 0.3, 0.1])):
        sys_ = sdof_delay_system(M, C, K, 0.25, gains)
        parts[f"stability_check_d{d}_ms"] = _ms(
            lambda s=sys_: delay_stability(s, n_nodes=24, n_roots=4, rightmost_only=True),
            args.repeat,
        )
        parts[f"stability_check_baseline_d{d}_ms"] = _ms(
            lambda s=sys_: _baseline_check(s), args.repeat
        )
    # the "context" check plant of a CLI run: short building, 7 devices, 4 modes (not in the goal)
    ctx_ctrl, lag = _context_isdc()
    parts["stability_check_context_short_ms"] = _ms(
        lambda: ctx_ctrl.check(lag, np.array([0.0, 1e6])), max(3, args.repeat // 4)
    )
    load_after = _load()

    print(f"budget: one control period = {budget:.1f} ms (200 Hz); updates every {args.every}")
    print(
        f"{'controller':<19}{'worst':>9}{'worst cpu':>11}{'run worst':>11}{'period':>9}"
        f"{'update':>9}{'amortised':>11}{'worst/5ms':>11}"
    )
    for k, r in rows.items():
        print(
            f"{k:<19}{r['worst_ms']:>8.3f}m{r['worst_cpu_ms']:>10.3f}m"
            f"{r['worst_run_ms']:>10.3f}m{r['period_ms']:>8.3f}m{r['update_ms']:>8.3f}m"
            f"{r['amortised_ms']:>10.3f}m{r['worst_ms'] / budget:>11.3f}"
        )
    for k, v in parts.items():
        print(
            f"{k:<30}{v['median']:>8.3f} ms median ({v['median'] / budget:.3f} of the period), "
            f"min {v['min']:.3f} ms"
        )
    goal_rows = {k: r for k, r in rows.items() if not k.startswith("isdc_oneshot")}
    worst = max(r["worst_ms"] for r in goal_rows.values()) / budget
    worst_cpu = max(r["worst_cpu_ms"] for r in goal_rows.values()) / budget
    worst_run = max(r["worst_run_ms"] for r in goal_rows.values()) / budget
    base = max(r["worst_ms"] for k, r in rows.items() if k.startswith("isdc_oneshot")) / budget
    worst_amort = max(r["amortised_ms"] for r in goal_rows.values()) / budget
    print(
        f"worst update fraction {worst:.3f} (CPU time {worst_cpu:.3f}; slowest period of each "
        f"run {worst_run:.3f}; one-shot ISDC baseline {base:.3f}), worst amortised fraction "
        f"{worst_amort:.3f} (goal <= 0.1)"
    )
    print(f"machine load after: {load_after}")
    if args.json:
        print(
            json.dumps(
                {
                    "periods": args.periods,
                    "every": args.every,
                    "runs": args.runs,
                    "budget_ms": budget,
                    "load_before": load_before,
                    "load_after": load_after,
                    "controllers": rows,
                    "parts": parts,
                    "worst_update_fraction": worst,
                    "worst_update_fraction_cpu": worst_cpu,
                    "worst_update_fraction_run": worst_run,
                    "worst_update_fraction_oneshot_baseline": base,
                    "worst_amortised_fraction": worst_amort,
                }
            )
        )


if __name__ == "__main__":
    main()
