"""Recovery from sharp reference data (mfdopt.identification.recovery).

Data from the sharp model integrated by ``solve_ivp`` with events, fitted by
the smooth model on the fixed-step integrator: the fit's own model did not
make them, so this recovery is not circular.
"""

from __future__ import annotations

from mfdopt.identification.joint import FitOptions, fit
from mfdopt.identification.recovery import harmonic_tests, lab_tests, recovery_table
from mfdopt.models.parameters import load_parameter_set

#: bound on the noise-free bias of the identifiable parameters on the small case
#: below (measured 2026-12-15: vs 0.40%, the static-friction gains 0.10%, the rest
#: under 0.05%), except the bristle damping sigma1
BOUND = 0.02
#: sigma1 acts only in the first micrometres after a reversal, where the smooth and
#: the sharp model differ most: measured bias 5.7% (4.9 standard errors) on this case
BOUND_SIGMA1 = 0.10


def test_sharp_reference_data_recovered_by_smooth_fit():
    truth = load_parameter_set("mfd-prototype")
    data = harmonic_tests(truth, generator="sharp", harmonic=((0.5, 500.0), (0.5, 1500.0)),
                          cycles=2)
    res = fit(lab_tests(data), "mfd3", options=FitOptions(n_starts=1))
    assert res.success, res.message
    rows = recovery_table(res, truth.values)
    ident = [r for r in rows if r["identifiable"]]
    assert len(ident) >= 13, [r["name"] for r in rows if not r["identifiable"]]
    rest = [r for r in ident if r["name"] != "sigma1"]
    worst = max(rest, key=lambda r: abs(r["rel_error"]))
    assert abs(worst["rel_error"]) < BOUND, worst
    for r in ident:
        if r["name"] == "sigma1":
            assert abs(r["rel_error"]) < BOUND_SIGMA1, r
