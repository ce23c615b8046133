"""Former home of the native compiler; kept as a re-export of :mod:`mfdopt.simulate.compile`."""

from __future__ import annotations

from mfdopt.simulate.compile import cache_dir, compile_function, compile_functions

__all__ = ["cache_dir", "compile_function", "compile_functions"]
