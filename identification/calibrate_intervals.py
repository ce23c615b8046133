"""Check how well the 95% intervals of the joint fit are calibrated.

Regenerates the synthetic harmonic campaign with other noise seeds, refits,
and prints the z-scores ``(fitted - truth) / stderr`` of every identifiable
parameter. For calibrated intervals they scatter like a standard normal:
about 5% beyond +/-1.96.

    python identification/calibrate_intervals.py --seeds 1 2 3 4 5
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from mfdopt.identification.joint import FitOptions, fit
from mfdopt.identification.labdata import read_lab_csv
from mfdopt.identification.synthetic import write_campaign
from mfdopt.models.parameters import load_parameter_set


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--out", default=str(Path(__file__).parent / "synthetic" /
                                         "interval_calibration.json"))
    args = ap.parse_args()
    truth = load_parameter_set("mfd-prototype").values
    rows = {}
    for seed in args.seeds:
        with tempfile.TemporaryDirectory() as tmp:
            write_campaign(tmp, seed=seed, earthquakes={})
            files = [p for p in sorted(Path(tmp).glob("*harmonic*.csv"))
                     if "0.05Hz_0psi" not in p.name]
            res = fit([read_lab_csv(p) for p in files], "mfd3", options=FitOptions(n_starts=1))
        z = {n: (e.value - truth[n]) / e.stderr for n, e in res.estimates.items()
             if e.free and e.identifiable}
        rows[seed] = z
        print(seed, " ".join(f"{n}:{v:+.1f}" for n, v in z.items()), flush=True)
    allz = np.array([v for z in rows.values() for v in z.values()])
    summary = {"seeds": args.seeds, "z": rows, "n": int(allz.size),
               "fraction_beyond_1.96": float(np.mean(np.abs(allz) > 1.96)),
               "std_of_z": float(np.std(allz))}
    print(f"{summary['n']} z-scores: std {summary['std_of_z']:.2f}, "
          f"{100 * summary['fraction_beyond_1.96']:.1f}% beyond 1.96 (5% expected)")
    Path(args.out).write_text(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
