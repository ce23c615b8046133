"""The [refine] table of a design study's config.toml (design/run_study.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from mfdopt.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


def _runner():
    spec = importlib.util.spec_from_file_location("run_study", ROOT / "design" / "run_study.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_refine_table_becomes_refine_options():
    rs = _runner()
    o = rs._refine_options({"max_wall_s": 60.0, "continuation": [], "aggregate": True,
                            "sharpness": [500, 2000]})
    assert o.max_wall_s == 60.0 and o.continuation == () and o.aggregate
    assert o.sharpness == (500.0, 2000.0)
    assert o.solver_options()["ipopt"]["max_wall_time"] == 60.0
    assert rs._refine_options(None) == rs._refine_options({})


def test_unknown_refine_key_is_an_input_error():
    rs = _runner()
    with pytest.raises(InputError, match="max_iters"):
        rs._refine_options({"max_iters": 3})
