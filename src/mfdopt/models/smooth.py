"""Smooth replacements of sign, abs, max, min and clip for CasADi expressions.

Gradient-based identification needs every branch of a model to be
differentiable. Each primitive takes a width ``eps`` in the units of its
argument; ``eps = 0`` returns the exact (sharp) function, so one model
definition yields both the smooth model and its sharp limit.

=============  =====================================  ===========================
function       smooth form                            error vs sharp
=============  =====================================  ===========================
``sgn``        ``tanh(x / eps)``                      < 0.01 for ``|x| > 2.7 eps``
``sabs``       ``sqrt(x^2 + eps^2)``                  at most ``eps`` (at x = 0)
``smax``       ``(a + b + sqrt((a-b)^2 + eps^2))/2``  at most ``eps / 2``
``smin``       ``(a + b - sqrt((a-b)^2 + eps^2))/2``  at most ``eps / 2``
=============  =====================================  ===========================
"""

from __future__ import annotations

import casadi as ca


def _is_zero(eps) -> bool:
    """True for a numeric zero width (symbolic widths are never zero)."""
    return isinstance(eps, (int, float)) and eps == 0


def sgn(x, eps: float):
    """Smooth sign: ``tanh(x/eps)``; exact ``sign`` when ``eps == 0``."""
    return ca.sign(x) if _is_zero(eps) else ca.tanh(x / eps)


def sabs(x, eps: float):
    """Smooth absolute value ``sqrt(x^2 + eps^2)``; exact when ``eps == 0``."""
    return ca.fabs(x) if _is_zero(eps) else ca.sqrt(x * x + eps * eps)


def smax(a, b, eps: float):
    """Smooth maximum of ``a`` and ``b`` (hyperbolic form); exact when ``eps == 0``."""
    return ca.fmax(a, b) if _is_zero(eps) else 0.5 * (a + b + ca.sqrt((a - b) ** 2 + eps * eps))


def smin(a, b, eps: float):
    """Smooth minimum of ``a`` and ``b`` (hyperbolic form); exact when ``eps == 0``."""
    return ca.fmin(a, b) if _is_zero(eps) else 0.5 * (a + b - ca.sqrt((a - b) ** 2 + eps * eps))


def sclip(x, lo, hi, eps: float):
    """Smooth clip of ``x`` to ``[lo, hi]``; exact when ``eps == 0``."""
    return smin(smax(x, lo, eps), hi, eps)
