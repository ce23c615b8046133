"""TOML integers are unbounded: a number beyond the float range is a one-line input error in
every TOML reader that checks numbers, never an OverflowError."""

from __future__ import annotations

import math

import pytest

from mfdopt.campaign.spec import load_spec
from mfdopt.control.smc import load_smc_weights
from mfdopt.design.limits import read_limits
from mfdopt.errors import InputError
from mfdopt.textio import finite_number

HUGE = "9" * 400  # about 1e400: an int in Python, beyond the largest float


def test_finite_number():
    assert finite_number(3) == 3.0 and finite_number(-2.5) == -2.5
    for bad in (True, "1", None, math.nan, math.inf, int(HUGE), [1.0]):
        assert finite_number(bad) is None, bad


def test_limits_file(tmp_path):
    p = tmp_path / "d.toml"
    p.write_text(f'[[limit]]\nhazard = "*"\ndrift_ratio = {HUGE}\n', encoding="utf-8")
    with pytest.raises(InputError, match="must be a positive number"):
        read_limits(p)


def test_smc_weights_file(tmp_path):
    p = tmp_path / "w.toml"
    p.write_text(f'[smc]\nname = "w"\ndrift = {HUGE}\nvelocity = 0.0\naccel = 0.0\n'
                 "regularization = 1e-4\n", encoding="utf-8")
    with pytest.raises(InputError, match="must be a number"):
        load_smc_weights(p)


def test_campaign_duration(tmp_path):
    p = tmp_path / "spec.toml"
    p.write_text(f'[campaign]\nname = "t"\nduration_s = {HUGE}\n\n[[grid]]\n'
                 'buildings = ["short"]\nhazards = ["eq:elcentro1940_ns"]\n'
                 'controls = ["passive-on"]\n', encoding="utf-8")
    with pytest.raises(InputError, match="positive number of seconds"):
        load_spec(p)
