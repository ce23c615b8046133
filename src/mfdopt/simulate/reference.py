"""Reference solutions of the device models with scipy ``solve_ivp``.

Used to check the fixed-step integrators. The right-hand side, the force and
the reversal update are the model's own CasADi Functions (nothing is
re-derived): only the time stepping differs. Reversals are located as events
(zero crossings of the analytic velocity); the latch is updated there and the
integration restarts.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from mfdopt.errors import SolverError
from mfdopt.models.friction import DeviceModel
from mfdopt.simulate.device import build_initial_state


def _functions(model: DeviceModel) -> tuple[ca.Function, ca.Function, ca.Function]:
    z = ca.SX.sym("z", model.nz)
    latch = ca.SX.sym("latch", model.nlatch)
    x, v, u, nd = (ca.SX.sym(n) for n in ("x", "v", "u", "nd"))
    th = ca.SX.sym("theta", model.np)
    zdot = ca.Function("zdot", [z, v, th, u], [model.zdot(z, v, th, u)])
    force = ca.Function("force", [z, x, v, latch, th, u], [model.force(z, x, v, latch, th, u)])
    new_latch = model.on_reversal(z, x, v, latch, th, u, nd)
    rev = ca.Function("rev", [z, x, v, latch, th, u, nd], [new_latch])
    return zdot, force, rev


def reference_device_response(
    model: DeviceModel,
    theta: np.ndarray,
    displacement: Callable[[np.ndarray], np.ndarray],
    velocity: Callable[[np.ndarray], np.ndarray],
    times: np.ndarray,
    actuation: float,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-14,
    method: str = "Radau",
    f0: float = 0.0,
) -> np.ndarray:
    """Force [N] at ``times`` from a tight ``solve_ivp`` integration.

    Parameters
    ----------
    model : DeviceModel
    theta : array
        Parameters in model order [SI].
    displacement, velocity : callables [m], [m/s]
        Analytic stroke and velocity.
    times : array [s]
        Output times (the first is the start).
    actuation : float [Pa or N]
        Constant actuation.
    rtol, atol : float
        Tolerances of ``solve_ivp``.
    method : str
        ``solve_ivp`` method.
    f0 : float [N]
        Force held at the start.
    """
    zdot_f, force_f, rev_f = _functions(model)
    theta = np.asarray(theta, float)
    t0, tend = float(times[0]), float(times[-1])
    v0 = float(velocity(np.array([t0]))[0])
    d = 1.0 if v0 >= 0 else -1.0
    # same initial state as the fixed-step simulator
    init = build_initial_state(model)
    x_start = float(displacement(np.array([t0]))[0])
    state0 = np.asarray(init(x_start, f0, d, actuation, theta)).ravel()
    nz = model.nz
    z = state0[:nz]
    latch = state0[nz:]
    out = np.empty(times.size)

    def rhs(t, zz):
        return np.asarray(zdot_f(zz, float(velocity(np.array([t]))[0]), theta, actuation)).ravel()

    def event(t, zz):
        return float(velocity(np.array([t]))[0])

    event.terminal = True
    t = t0
    k = 0
    while True:
        # output samples up to the next reversal
        if nz:
            sol = solve_ivp(
                rhs, (t, tend), z, method=method, rtol=rtol, atol=atol,
                events=event, dense_output=True,
            )
            if sol.status < 0:
                raise SolverError(f"reference integration failed: {sol.message}")
            t_stop = sol.t_events[0][0] if sol.status == 1 else tend
        else:
            sol = None
            t_stop = tend
        # skip an event at the very start of a segment (velocity just crossed 0)
        if sol is not None and sol.status == 1 and t_stop - t < 1e-12:
            t_stop = t
        while k < times.size and times[k] <= t_stop + 1e-15:
            zk = sol.sol(times[k]) if sol is not None else z
            xk = float(displacement(np.array([times[k]]))[0])
            vk = float(velocity(np.array([times[k]]))[0])
            out[k] = float(force_f(zk, xk, vk, latch, theta, actuation))
            k += 1
        if k >= times.size or t_stop >= tend:
            break
        z_e = sol.sol(t_stop) if sol is not None else z
        x_e = float(displacement(np.array([t_stop]))[0])
        d = -d
        latch = np.asarray(rev_f(z_e, x_e, 0.0, latch, theta, actuation, d)).ravel()
        z = z_e
        # step just past the event so it does not fire again at once
        t = t_stop + 1e-12
    return out
