"""Check how well the 95% intervals of the joint fit are calibrated.

Regenerates the synthetic harmonic campaign with other noise seeds, refits,
and collects the z-scores ``(fitted - truth) / stderr`` of every identifiable
parameter. For calibrated intervals they scatter like a standard normal: a
standard deviation of 1 and about 5% beyond +/-1.96.

Cases (noise model, fit options):

* ``full``: the sensor model of the shipped campaign, default fit;
* ``white_force_only``: white force noise alone (no drift, no stroke noise,
  no quantisation): tests the covariance formula itself;
* ``white_force_and_drift`` / ``white_force_and_stroke``: one more source;
* ablations, to show what each part of the method does:
  ``white_force_and_stroke_no_input_mc`` (stroke treated as exact in the
  covariance) and ``white_force_only_first_sample_f0`` (first force sample
  taken as the held initial force instead of estimating it).

    python identification/calibrate_intervals.py --seeds 1 2 3 4 5 6 7 8 --jobs 2
"""

from __future__ import annotations

import argparse
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from mfdopt.identification.joint import FitOptions, fit
from mfdopt.identification.labdata import read_lab_csv
from mfdopt.identification.synthetic import NoiseModel, write_campaign
from mfdopt.models.parameters import load_parameter_set, write_json_atomic

WHITE = NoiseModel(displacement_rms=0.0, force_drift_rms=0.0, bits=48)
STROKE = NoiseModel(force_drift_rms=0.0, bits=48)
CASES = {
    "full": (NoiseModel(), {}),
    "white_force_only": (WHITE, {}),
    "white_force_and_drift": (NoiseModel(displacement_rms=0.0, bits=48), {}),
    "white_force_and_stroke": (STROKE, {}),
    "white_force_and_stroke_no_input_mc": (STROKE, {"input_noise_draws": 0}),
    "white_force_only_first_sample_f0": (WHITE, {"initial_force": "measured"}),
}


def one_fit(case: str, seed: int) -> dict:
    """z-scores of one refit of the harmonic campaign with noise ``seed``."""
    noise, extra = CASES[case]
    truth = load_parameter_set("mfd-prototype").values
    with tempfile.TemporaryDirectory() as tmp:
        write_campaign(tmp, seed=seed, noise=noise, earthquakes={})
        files = [p for p in sorted(Path(tmp).glob("*harmonic*.csv"))
                 if "0.05Hz_0psi" not in p.name]
        res = fit([read_lab_csv(p) for p in files], "mfd3",
                  options=FitOptions(n_starts=1, **extra))
    z = {n: (e.value - truth[n]) / e.stderr for n, e in res.estimates.items()
         if e.free and e.identifiable}
    print(case, seed, res.status, " ".join(f"{n}:{v:+.1f}" for n, v in z.items()), flush=True)
    return {"status": res.status, "z": z}


def summarise(runs: dict) -> dict:
    allz = np.array([v for r in runs.values() for v in r["z"].values()])
    return {"seeds": [int(s) for s in runs], "runs": runs, "n": int(allz.size),
            "fraction_beyond_1.96": float(np.mean(np.abs(allz) > 1.96)),
            "std_of_z": float(np.std(allz)),
            "all_converged": all(r["status"] == "converged" for r in runs.values())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6, 7, 8])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--jobs", type=int, default=2, help="fits run in parallel")
    ap.add_argument("--out", default=str(Path(__file__).parent / "synthetic" /
                                         "interval_calibration.json"))
    args = ap.parse_args()
    jobs = [(c, s) for c in args.cases for s in args.seeds]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(one_fit, *zip(*jobs, strict=True)))
    summary = {}
    for case in args.cases:
        runs = {str(s): r for (c, s), r in zip(jobs, results, strict=True) if c == case}
        summary[case] = summarise(runs)
        s = summary[case]
        print(f"{case}: {s['n']} z-scores, std {s['std_of_z']:.2f}, "
              f"{100 * s['fraction_beyond_1.96']:.1f}% beyond 1.96 (5% expected)", flush=True)
    write_json_atomic(summary, Path(args.out))


if __name__ == "__main__":
    main()
