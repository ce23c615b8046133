"""Benchmark: cost of one MDC / VMDC / ISDC control period against a 200 Hz period (5 ms).

Each controller is driven, outside any simulation, by the same recorded
signal (a 1 Hz SDOF's response to a harmonic load plus 5 % noise, 200 Hz);
every ``command`` call is timed, in ``--runs`` identical runs, and each
period's time is the median over the runs (this keeps preemptions of the
process on a shared machine out of the figures; ``update_max`` still
contains what is left of them). Reported per controller and observation
window (200 and 1000 samples):

* ``period``: median time of a period without an online update (the law only);
* ``update``: median time of the periods that run an online update (VMDC: MI;
  ISDC: one of MI, FNN or the gain law, each followed by the delay-stability
  check on the SDOF check plant); ``update_max`` the slowest of them;
* ``amortised``: mean time over all periods (updates every ``--every`` periods).

Also the parts alone (median and minimum of ``--repeat`` calls): the MI curve, the FNN
fractions (lag 50, d_max 5, or 3 on the 200-sample window) and one stability
check. Ratios are to the 5 ms period.
Goal: ``worst_update_fraction`` (the largest ``update`` median over
controllers and windows, divided by 5 ms) <= 0.1. One JSON object on the last
line with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
from scipy.linalg import expm

from mfdopt.control.delay_stability import delay_stability, sdof_delay_system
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
    # the same run `runs` times; per period the median over runs, so that a
    # preemption of the process (a shared machine) does not count as the update
    all_ts = np.empty((runs, len(y)))
    for r in range(runs):
        ctrl.reset(1, DT)
        for i, yy in enumerate(y):
            t0 = time.perf_counter()
            ctrl.command(i * DT, yy)
            all_ts[r, i] = time.perf_counter() - t0
    ts = np.median(all_ts, axis=0)
    k = np.arange(len(y))
    due = (k % every == 0) & (k >= window)  # updates start once the window is full
    steady = k >= window
    upd = ts[due] if due.any() else ts[steady]
    return {
        "period_ms": 1e3 * float(np.median(ts[steady & ~due])),
        "update_ms": 1e3 * float(np.median(upd)),
        "update_max_ms": 1e3 * float(np.max(upd)),
        "amortised_ms": 1e3 * float(np.mean(ts[steady])),
    }


def _ms(f, repeat: int) -> dict:
    med, low = _median_time(f, repeat)
    return {"median": 1e3 * med, "min": 1e3 * low}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=3000, help="control periods per run")
    ap.add_argument("--every", type=int, default=20, help="periods between online updates")
    ap.add_argument("--repeat", type=int, default=21)
    ap.add_argument("--runs", type=int, default=3, help="runs per controller (median per period)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    y = _signal(args.periods)
    budget = 1e3 * DT
    rows: dict[str, dict] = {}
    parts: dict[str, float] = {}
    for window in (200, 1000):
        x = y[:window, 0]
        parts[f"mi_{window}_ms"] = _ms(
            lambda x=x, w=window: mutual_information(x, w // 4), args.repeat
        )
        d_fnn = min(5, (window - 2) // 50)
        parts[f"fnn_{window}_ms"] = _ms(
            lambda x=x, d=d_fnn: false_nearest_neighbours(x, 50, d),
            args.repeat,
        )
        common = dict(tau=0.25, gains=(0.0, 0.5), window=window, recompute_every=args.every)
        ctrls = {
            "mdc": MDC(MDCSettings(tau=0.25, gains=(0.0, 0.5)), realise=lambda f, v: f),
            "vmdc": VMDC(VMDCSettings(**common, tau_max=0.6), realise=lambda f, v: f),
            "isdc": ISDC(
                ISDCSettings(
                    **common,
                    tau_max=0.6,
                    target_force=0.05,
                    stability="sdof",
                    sdof_mass=M,
                    sdof_stiffness=K,
                    sdof_damping=C,
                ),
                realise=lambda f, v: f,
            ),
        }
        for name, c in ctrls.items():
            rows[f"{name}_{window}"] = _drive(c, y, args.every, window, args.runs)
    sys_ = sdof_delay_system(M, C, K, 0.25, [0.0, 0.5])
    parts["stability_check_ms"] = _ms(
        lambda: delay_stability(sys_, n_nodes=24, n_roots=4), args.repeat
    )

    print(f"budget: one control period = {budget:.1f} ms (200 Hz); updates every {args.every}")
    print(
        f"{'controller':<12}{'period':>10}{'update':>10}{'upd max':>10}{'amortised':>11}"
        f"{'update/5ms':>12}{'amort/5ms':>11}"
    )
    for k, r in rows.items():
        print(
            f"{k:<12}{r['period_ms']:>9.3f}m{r['update_ms']:>9.3f}m{r['update_max_ms']:>9.3f}m"
            f"{r['amortised_ms']:>10.3f}m{r['update_ms'] / budget:>12.3f}"
            f"{r['amortised_ms'] / budget:>11.3f}"
        )
    for k, v in parts.items():
        print(
            f"{k:<22}{v['median']:>9.3f} ms median ({v['median'] / budget:.3f} of the period), "
            f"min {v['min']:.3f} ms"
        )
    worst = max(r["update_ms"] for r in rows.values()) / budget
    worst_amort = max(r["amortised_ms"] for r in rows.values()) / budget
    print(
        f"worst update fraction {worst:.3f}, worst amortised fraction {worst_amort:.3f} "
        f"(goal <= 0.1)"
    )
    if args.json:
        print(
            json.dumps(
                {
                    "periods": args.periods,
                    "every": args.every,
                    "budget_ms": budget,
                    "controllers": rows,
                    "parts": parts,
                    "worst_update_fraction": worst,
                    "worst_amortised_fraction": worst_amort,
                }
            )
        )


if __name__ == "__main__":
    main()
