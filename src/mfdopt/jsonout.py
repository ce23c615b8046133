"""Strict JSON for every ``--json`` printer: valid JSON or a one-line error.

``json.dumps`` writes ``NaN``, ``Infinity`` and ``-Infinity`` for non-finite
floats, which no JSON parser accepts, and fails with a traceback on numpy
scalars and arrays. :func:`dumps` converts numpy values to plain Python and
refuses a non-finite number with one line naming the key that holds it, so
a bad value is an error before it reaches stdout.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from mfdopt.errors import SolverError

__all__ = ["dumps", "plain", "require_finite"]


def _key(path: str, k: object) -> str:
    return f"{path}.{k}" if path else str(k)


def plain(obj: Any, path: str = "") -> Any:
    """JSON-ready copy of ``obj``: numpy scalars/arrays to Python, tuples to lists.

    Parameters
    ----------
    obj : any
        Dicts, lists, tuples, numbers, strings, None, bools, numpy values,
        dataclass-free plain data.
    path : str
        Key of ``obj`` in the enclosing object (for the messages).

    Returns
    -------
    any
        The same data with only JSON types.

    Raises
    ------
    SolverError
        A number is NaN or infinite; the message names its key
        (``tests[2].rmse_N``).
    """
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist(), path)
    if isinstance(obj, np.generic):
        return plain(obj.item(), path)
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return obj
    if isinstance(obj, float):
        if not math.isfinite(obj):
            where = path or "value"
            raise SolverError(
                f"{where} is {obj!r}, not a finite number; the input that produced it is "
                "damaged or the run diverged, so no JSON is printed"
            )
        return obj
    if isinstance(obj, Mapping):
        return {str(k): plain(v, _key(path, k)) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [plain(v, f"{path}[{i}]") for i, v in enumerate(obj)]
    raise TypeError(f"{path or 'value'}: {type(obj).__name__} is not JSON data")


def require_finite(obj: Any, where: str) -> Any:
    """Raise if any number in ``obj`` is NaN or infinite.

    For text printers of metrics (``simulate-test``, ``predict``): call it on
    the row before formatting, so ``inf`` or ``nan`` is never printed as a
    result.

    Parameters
    ----------
    obj : any
        Plain data as for :func:`plain`.
    where : str
        The input the numbers came from (a test file), first word of the message.

    Returns
    -------
    any
        ``obj`` itself, unchanged.

    Raises
    ------
    SolverError
        ``"{where}: rmse_N is inf, not a finite number; ..."``.
    """
    try:
        plain(obj)
    except SolverError as exc:
        raise SolverError(f"{where}: {exc}") from None
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` that only writes valid JSON.

    Parameters
    ----------
    obj : any
        Plain data, numpy scalars and arrays allowed.
    **kwargs
        Passed to :func:`json.dumps` (``indent``, ``sort_keys``, ...).

    Returns
    -------
    str

    Raises
    ------
    SolverError
        A number is NaN or infinite (the message names its key).
    """
    return json.dumps(plain(obj), allow_nan=False, **kwargs)
