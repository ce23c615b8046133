"""An objective evaluated in Python as a CasADi Function with its gradient (for IPOPT).

``objective_function(name, at, n)``: ``at(x) -> dict`` with ``"f"`` (float)
and ``"grad_x"`` (ndarray (n,)), called once per point (the caller caches);
the returned Function ``f(x)`` has a Jacobian Function that reads
``grad_x``, so ``casadi.nlpsol`` gets exact first derivatives without
differentiating Python code. Used by the clairvoyant bound and the gradient
tuning of controllers.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

__all__ = ["objective_function"]


class _Gradient(ca.Callback):
    def __init__(self, name: str, at: Callable, n: int, opts: dict) -> None:
        ca.Callback.__init__(self)
        self.at, self.n = at, n
        self.construct(name, opts)

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.n, 1) if i == 0 else ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, self.n)

    def eval(self, arg):
        return [ca.DM(self.at(np.asarray(arg[0]).ravel())["grad_x"]).T]


class _Objective(ca.Callback):
    def __init__(self, name: str, at: Callable, n: int) -> None:
        ca.Callback.__init__(self)
        self.at, self.n = at, n
        self._jac = None  # CasADi does not own Python callbacks: keep a reference
        self.construct(name, {})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.n, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, 1)

    def eval(self, arg):
        return [ca.DM(self.at(np.asarray(arg[0]).ravel())["f"])]

    def has_jacobian(self) -> bool:
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _Gradient(name, self.at, self.n, opts)
        return self._jac


def objective_function(name: str, at: Callable[[np.ndarray], dict], n: int) -> ca.Function:
    """``f(x)`` (module docstring); keep the returned object alive while it is used."""
    return _Objective(name, at, n)
