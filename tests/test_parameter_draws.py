"""Parameter sets drawn from a fit's covariance (models/parameter_draws.py), shared by campaigns."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace

import numpy as np
import pytest

from mfdopt.errors import InputError, InputWarning
from mfdopt.models.parameter_draws import covariance_of, draw_parameter_sets, transfer_draws
from mfdopt.models.parameters import load_parameter_set

NAMES = ["Cc_fwd", "sigma0_0", "sigma2"]


def _fitted(rel_sd=(0.05, 0.1, 0.2), corr=0.7):
    ps = load_parameter_set("mfd-200kN")
    sd = np.array(rel_sd) * np.array([ps.values[n] for n in NAMES])
    R = np.array([[1.0, corr, 0.0], [corr, 1.0, -0.4 * corr], [0.0, -0.4 * corr, 1.0]])
    cov = R * np.outer(sd, sd)
    return replace(ps, name="fit", uncertainty={
        "covariance": {"names": NAMES, "matrix": cov.tolist()}}), cov


def test_sample_covariance_matches_the_stored_one():
    fit, cov = _fitted()
    sets = draw_parameter_sets(fit, 3000, 7)
    x = np.array([[s.values[n] for n in NAMES] for s in sets])
    mean = np.array([fit.values[n] for n in NAMES])
    sd = np.sqrt(np.diag(cov))
    # 3000 draws: standard errors of a variance ~2.6 %, of a correlation ~0.02
    np.testing.assert_allclose(np.std(x, axis=0, ddof=1) / sd, 1.0, atol=0.08)
    np.testing.assert_allclose(np.corrcoef(x.T), cov / np.outer(sd, sd), atol=0.06)
    np.testing.assert_allclose((x.mean(axis=0) - mean) / sd, 0.0, atol=0.08)
    # parameters without uncertainty keep their value; names carry the index
    assert all(s.values["k3"] == fit.values["k3"] for s in sets)
    assert sets[5].name == "fit-draw5"
    # same set, n and seed: the same draws
    again = draw_parameter_sets(fit, 3000, 7)
    assert all(a.values == b.values for a, b in zip(sets[:10], again[:10], strict=True))


def test_degenerate_covariance_gives_the_fitted_values():
    fit, cov = _fitted()
    tiny = replace(fit, uncertainty={"covariance": {"names": NAMES,
                                                    "matrix": (cov * 1e-24).tolist()}})
    for s in draw_parameter_sets(tiny, 20, 0):
        for n in NAMES:
            assert s.values[n] == pytest.approx(fit.values[n], rel=1e-9)


def test_draws_respect_the_bounds_or_say_they_cannot():
    fit, _ = _fitted(rel_sd=(0.05, 0.1, 1.0))
    lo = 0.8 * fit.values["sigma2"]
    b = replace(fit, bounds={"sigma2": (lo, 1e7)})
    x = [s.values["sigma2"] for s in draw_parameter_sets(b, 200, 3)]
    assert min(x) >= lo
    impossible = replace(fit, bounds={"sigma2": (10 * fit.values["sigma2"], 1e7)},
                         values={**fit.values, "sigma2": 10 * fit.values["sigma2"]})
    impossible = replace(impossible, bounds={"sigma2": (10.0 * fit.values["sigma2"],
                                                        10.0 * fit.values["sigma2"])})
    with pytest.raises(InputError, match="outside the parameter bounds"):
        draw_parameter_sets(impossible, 2, 0)


def test_standard_errors_only_warn_and_no_uncertainty_is_an_error():
    ps = load_parameter_set("mfd-200kN")
    se = replace(ps, uncertainty={"sigma2": {"stderr": 0.1 * ps.values["sigma2"]}})
    names, cov, full = covariance_of(se, "x.json")
    assert names == ["sigma2"] and not full
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        draw_parameter_sets(se, 3, 0, where="x.json")
    assert any(issubclass(x.category, InputWarning) and "correlations ignored" in str(x.message)
               for x in w)
    with pytest.raises(InputError, match="no standard errors or covariance"):
        draw_parameter_sets(ps, 3, 0)
    with pytest.raises(InputError, match="draws; give an integer"):
        draw_parameter_sets(se, 0, 0)


def test_transfer_carries_relative_deviations():
    fit, _ = _fitted()
    raw = draw_parameter_sets(fit, 30, 1)
    # onto the fitted set itself: the draws
    same, kept = transfer_draws(fit, raw, fit)
    assert kept == []
    for a, b in zip(same, raw, strict=True):
        for n in NAMES:
            assert a.values[n] == pytest.approx(b.values[n], rel=1e-14)
    # onto a device with other values: the same ratios to its own values
    other = load_parameter_set("mfd-prototype")
    moved, _ = transfer_draws(fit, raw, other)
    for a, b in zip(moved, raw, strict=True):
        for n in NAMES:
            assert a.values[n] / other.values[n] == pytest.approx(
                b.values[n] / fit.values[n], rel=1e-12)
        assert a.values["k3"] == other.values["k3"]
    # a parameter fitted at 0 has no relative deviation: kept, and named
    z = replace(fit, values={**fit.values, "Fc0_fwd": 0.0})
    zraw = [replace(r, values={**r.values, "Fc0_fwd": 5.0}) for r in raw[:3]]
    out, kept = transfer_draws(z, zraw, other)
    assert kept == ["Fc0_fwd"] and all(o.values["Fc0_fwd"] == other.values["Fc0_fwd"]
                                       for o in out)
    with pytest.raises(InputError, match="same model"):
        transfer_draws(fit, raw, load_parameter_set("mr-dyke1996"))


def test_campaign_draws_are_the_models_draws(tmp_path):
    from mfdopt.campaign.draws import draw_parameter_sets as campaign_draws

    fit, _ = _fitted()
    p = tmp_path / "fit.json"
    p.write_text(json.dumps(fit.to_dict()), encoding="utf-8")
    a = campaign_draws(p, 5, 11)
    b = draw_parameter_sets(load_parameter_set(p), 5, 11)
    assert [s.values for s in a] == [s.values for s in b]
