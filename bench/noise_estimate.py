"""Study: the lab-signal noise estimator against the ones it replaced, on the shipped data.

For every shipped lab-test file prints the force and stroke noise from

* ``d1``: robust scale of first differences / sqrt(2) (the old force weight);
* ``d2``: of second differences / sqrt(6) (the old stroke noise and smoothing
  window);
* ``d3``: of third differences / sqrt(20), :func:`mfdopt.identification.signals.noise_level`
  (now the only one);

and the number of turning points found on the smoothed stroke with the old
reversal threshold (6 x robust scale of raw minus smoothed) and the new one
(6 x ``d3`` of the raw stroke). The synthetic files have known noise: 10 um on
the stroke, 15 N white on the force. Not a speed benchmark: no timing.

    PYTHONPATH=src python bench/noise_estimate.py [--json]
"""

from __future__ import annotations

import argparse
import json
from math import comb

import numpy as np
from scipy.signal import savgol_filter

from mfdopt.identification.labdata import read_lab_csv
from mfdopt.identification.signals import (
    adaptive_window,
    find_reversals,
    noise_level,
    reversal_threshold,
)
from mfdopt.paths import data_dir


def _mad_differences(x: np.ndarray, order: int) -> float:
    d = np.diff(np.asarray(x, float), order)
    return 1.4826 * float(np.median(np.abs(d - np.median(d)))) / np.sqrt(comb(2 * order, order))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object at the end")
    args = ap.parse_args()
    data = data_dir()
    files = sorted((data / "synthetic_mfd").glob("*.csv"))
    files += sorted((data / "friction_tests").rglob("*.csv"))
    rows = []
    print(f"{'file':44s} {'F d1':>7s} {'F d2':>7s} {'F d3':>7s} [N] | {'x d2':>6s} {'x d3':>6s}"
          " [um] | reversals old new")
    for f in files:
        t = read_lab_csv(f)
        x = np.asarray(t.displacement, float)
        win = adaptive_window(np.asarray(t.time, float), x)
        xs = savgol_filter(x, win, 3) if x.size > win else x
        r = x - xs
        thr_old = max(6.0 * 1.4826 * float(np.median(np.abs(r - np.median(r)))), 5e-6)
        row = {
            "file": f.name,
            "force_d1_N": _mad_differences(t.force, 1),
            "force_d2_N": _mad_differences(t.force, 2),
            "force_d3_N": noise_level(t.force),
            "stroke_d2_m": _mad_differences(x, 2),
            "stroke_d3_m": noise_level(x),
            "reversals_old": find_reversals(xs, thr_old).count,
            "reversals_new": find_reversals(xs, reversal_threshold(x)).count,
        }
        rows.append(row)
        print(f"{f.name[:44]:44s} {row['force_d1_N']:7.2f} {row['force_d2_N']:7.2f} "
              f"{row['force_d3_N']:7.2f}     | {1e6 * row['stroke_d2_m']:6.2f} "
              f"{1e6 * row['stroke_d3_m']:6.2f}      | {row['reversals_old']:9d} "
              f"{row['reversals_new']:3d}")
    if args.json:
        print(json.dumps({"rows": rows}))


if __name__ == "__main__":
    main()
