"""A bounded Levenberg-Marquardt solver for small-parameter, many-residual problems.

Identification problems here have tens of parameters and up to a few hundred
thousand residuals. ``scipy.optimize.least_squares`` (``trf``) takes an SVD of
the full Jacobian at every iteration, which dominates the run time at that
shape. This solver works on the normal equations instead (``J^T J`` is only
p x p), with Marquardt's diagonal scaling, a multiplicative damping update and
projection onto the bounds, so one iteration costs one residual-and-Jacobian
evaluation plus a few p x p solves.

Convergence (any of): relative cost decrease below ``ftol`` on an accepted
step *and* a Gauss-Newton decrement (the decrease the linearised model still
promises from the best step within the bounds, :func:`gauss_newton_decrement`,
the same measure callers check convergence with) below ``ftol`` too,
relative step below ``xtol``, projected scaled gradient below ``gtol``.
A relative cost decrease below ``stall_tol`` over the last ``stall_window``
accepted steps is reported as a *stall* (status 4, not success: a flat
valley, where the cost no longer changes at the precision that matters
although the step test is not met, or slow crawling far from the minimum;
the caller's optimality check, :func:`gauss_newton_decrement`, tells the
two apart). Hitting ``max_iter`` (iterations) or ``max_evaluations``
(residual evaluations) is reported as *not* converged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass
class LMResult:
    """Outcome of :func:`levenberg_marquardt`.

    Attributes
    ----------
    x : array
        Final point.
    cost : float
        ``0.5 |r|^2`` at ``x``.
    success : bool
        Stopped on a convergence test (1, 2 or 3). A stall (4) is not
        convergence by itself; the caller's optimality check decides.
    status : int
        1 ftol (confirmed by the Gauss-Newton decrement), 2 xtol, 3 gtol,
        4 stalled in a flat valley, 0 iteration limit, 5 evaluation limit,
        -1 damping blew up (no descent step found).
    message : str
    nfev : int
        Residual evaluations (each Jacobian evaluation computes one too).
    njev : int
        Jacobian evaluations.
    nit : int
        Iterations (accepted steps).
    """

    x: np.ndarray
    cost: float
    success: bool
    status: int
    message: str
    nfev: int
    njev: int = 0
    nit: int = 0


def gauss_newton_decrement(r: np.ndarray, J: np.ndarray, x: np.ndarray, lower: np.ndarray,
                           upper: np.ndarray) -> float:
    """Decrease of ``0.5 |r|^2`` that the best Gauss-Newton step within the bounds promises.

    The linearised cost ``0.5 |r + J s|^2`` is minimised over steps ``s`` that
    keep ``x + s`` inside ``[lower, upper]`` (a box-constrained linear least
    squares problem, solved on the diagonally scaled normal equations; the
    directions the data do not determine, eigenvalues below 1e-12 of the
    largest, are left out). At a bound whose gradient pushes outwards the step
    is therefore zero (the projected gradient), and a direction that is
    nearly free in the data cannot promise a decrease by an unbounded step.
    Near a minimum this is about the distance to it, in cost; any solver's
    claim of convergence can be checked against it.
    """
    from scipy.optimize import lsq_linear

    g = J.T @ r
    A = J.T @ J
    ds = np.sqrt(np.diag(A))
    ds = np.where(ds > 0, ds, 1.0)
    As = A / np.outer(ds, ds)
    gs = g / ds
    w, V = np.linalg.eigh(0.5 * (As + As.T))
    keep = w > max(float(w[-1]), 0.0) * 1e-12 if w.size else np.zeros(0, bool)
    if not keep.any():
        return 0.0
    R = np.sqrt(w[keep])[:, None] * V[:, keep].T
    b = -(V[:, keep].T @ gs) / np.sqrt(w[keep])
    lo = (np.asarray(lower, float) - x) * ds
    hi = (np.asarray(upper, float) - x) * ds
    lo = np.minimum(lo, 0.0)
    hi = np.maximum(hi, lo + 1e-300)
    step = lsq_linear(R, b, bounds=(lo, hi), method="bvls").x
    return max(0.0, -float(gs @ step + 0.5 * step @ (As @ step)))


def levenberg_marquardt(
    fun_jac: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    fun: Callable[[np.ndarray], np.ndarray] | None = None,
    max_iter: int = 100,
    max_evaluations: int | None = None,
    ftol: float = 1e-9,
    xtol: float = 1e-9,
    gtol: float = 1e-9,
    stall_tol: float = 1e-6,
    stall_window: int = 10,
    callback: Callable[[int, float], None] | None = None,
) -> LMResult:
    """Minimise ``0.5 |r(x)|^2`` within box bounds.

    Variables at a bound whose gradient pushes outwards are held (an active
    set), so the step is taken in the remaining ones and is not spoiled by
    clipping. Trial points are scored with ``fun`` (residual only) when given;
    the Jacobian is computed only at accepted points.

    Parameters
    ----------
    fun_jac : callable
        ``x -> (r, J)``.
    x0, lower, upper : arrays
        Start and bounds (``lower <= x0 <= upper``).
    fun : callable, optional
        ``x -> r``, cheaper than ``fun_jac``.
    max_iter : int
        Limit on iterations (accepted steps, one Jacobian each).
    max_evaluations : int, optional
        Limit on residual evaluations (trial points and accepted points);
        default ``10 * max_iter + 1``.
    ftol, xtol, gtol : float
        Convergence tolerances.
    stall_tol, stall_window : float, int
        Flat-valley test (see module docstring).
    callback : callable, optional
        Called with (evaluation count, cost) after each residual evaluation.
    """
    max_evaluations = 10 * max_iter + 1 if max_evaluations is None else max_evaluations
    x = np.clip(np.asarray(x0, float), lower, upper)
    r, J = fun_jac(x)
    nfev, njev, nit = 1, 1, 0
    cost = 0.5 * float(r @ r)
    lam = 1e-3
    dscale = np.zeros(x.size)
    if callback:
        callback(nfev, cost)
    status, message = 0, "iteration limit reached before convergence"
    score = fun if fun is not None else (lambda z: fun_jac(z)[0])
    history = [cost]
    small_decrease = False
    while True:
        g = J.T @ r
        A = J.T @ J
        dscale = np.maximum(dscale, np.sqrt(np.diag(A)))
        ds = np.where(dscale > 0, dscale, 1.0)
        held = ((x <= lower) & (g > 0)) | ((x >= upper) & (g < 0))
        act = ~held
        if np.max(np.abs(g[act] / ds[act]), initial=0.0) <= gtol * max(1.0, np.sqrt(2 * cost)):
            status, message = 3, "projected gradient below gtol"
            break
        Aa = A[np.ix_(act, act)]
        ga = g[act]
        if small_decrease:
            # a small decrease alone is no proof: a heavily damped step is small
            # too, far from the minimum; ask the undamped linear model as well
            # the decrement exactly as a caller's post-check computes it
            if gauss_newton_decrement(r, J, x, lower, upper) < ftol * max(cost, 1e-300):
                status, message = 1, "relative cost decrease below ftol"
                break
            small_decrease = False
        if nit >= max_iter:
            status, message = 0, f"iteration limit ({max_iter}) reached before convergence"
            break
        accepted = False
        while lam < 1e16:
            if nfev >= max_evaluations:
                status, message = 5, (f"evaluation limit ({max_evaluations}) reached "
                                      "before convergence")
                break
            step = np.zeros(x.size)
            try:
                step[act] = -np.linalg.solve(Aa + lam * np.diag(ds[act] ** 2), ga)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            x_new = np.clip(x + step, lower, upper)
            r_new = score(x_new)
            nfev += 1
            cost_new = 0.5 * float(r_new @ r_new)
            if callback:
                callback(nfev, cost_new)
            if np.isfinite(cost_new) and cost_new < cost:
                rel_df = (cost - cost_new) / max(cost, 1e-300)
                rel_dx = np.linalg.norm((x_new - x) * ds) / max(np.linalg.norm(x * ds), 1e-300)
                x, cost = x_new, cost_new
                r, J = fun_jac(x)
                nfev += 1 if fun is not None else 0
                njev += 1
                nit += 1
                lam = max(lam / 3.0, 1e-12)
                accepted = True
                history.append(cost)
                small_decrease = rel_df < ftol
                if small_decrease:
                    pass  # confirmed (or not) by the decrement at the top of the loop
                elif rel_dx < xtol:
                    status, message = 2, "relative step below xtol"
                elif (len(history) > stall_window
                      and history[-stall_window - 1] - cost
                      < stall_tol * history[-stall_window - 1]):
                    status, message = 4, (f"cost changed by less than {stall_tol:g} (relative) "
                                          f"over {stall_window} steps: stalled")
                break
            lam *= 4.0
        if status:
            break
        if not accepted:
            if lam >= 1e16:
                status, message = -1, "damping grew without a decrease: no descent step found"
            break
    return LMResult(x, cost, status in (1, 2, 3), status, message, nfev, njev, nit)
