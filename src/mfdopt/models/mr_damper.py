"""Symbolic MR damper: the modified Bouc-Wen model with its voltage filter.

Spencer, Dyke, Sain and Carlson (1997), "Phenomenological model for
magnetorheological dampers", J. Eng. Mech. 123(3), 230-238; used for control
by Dyke, Spencer, Sain and Carlson (1996), Smart Mater. Struct. 5, 565-575
[PUB]. Written once, as CasADi expressions, for the device step of
:mod:`mfdopt.simulate.mr_step` and for its scipy reference.

Model
-----
State ``q = [y, z, u]``: internal displacement ``y`` [m] of the dashpot
``c1``, Bouc-Wen evolutionary variable ``z`` [m], filtered voltage ``u`` [V].
Inputs: stroke ``x`` [m], stroke velocity ``xdot`` [m/s], command voltage
``v`` [V]::

    ydot = (alpha z + c0 xdot + k0 (x - y)) / (c0 + c1)
    zdot = -gamma |xdot - ydot| z |z|^(n-1) - beta (xdot - ydot) |z|^n + A (xdot - ydot)
    udot = -eta (u - v)
    f    = c1 ydot + k1 (x - x0)
    alpha = alpha_a + alpha_b u,  c0 = c0a + c0b u,  c1 = c1a + c1b u

The force has the sign of the stroke velocity while the damper dissipates
(the engine's convention: positive when it resists a growing stroke).

The accumulator offset ``-k1 x0`` [decision]
--------------------------------------------
``k1 (x - x0)`` carries a constant ``-k1 x0`` (-71.5 N for ``mr-dyke1996``):
the preload of the damper's gas accumulator, present whatever the motion. In
a building the state is measured from the static equilibrium under every
static load; a preload acting before the excitation belongs to that static
equilibrium (the brace and the structure carry it as a constant), so it is no
part of the dynamic force that a simulation or a controller sees. The building
force is therefore ``f = c1 ydot + k1 x`` (:meth:`MRDamperModel.force` with
``offset=False``, the default). The lab loops of Spencer et al. are drawn with
the offset, ``offset=True``. Keeping the offset in a building would also
make a damper at rest push its floors with a force no command can change,
which the semi-active logic would read as a force it produced.

Parameter vector order: :data:`mfdopt.models.parameters.MR_MODEL_PARAMS`.
"""

from __future__ import annotations

import casadi as ca

from mfdopt.models.parameters import MR_MODEL_PARAMS

__all__ = ["MR_MODEL", "MRDamperModel"]

#: name of the model in parameter sets
MR_MODEL = "mr-bouc-wen"


class MRDamperModel:
    """Symbolic definition of the modified Bouc-Wen MR damper.

    Methods take CasADi expressions and return expressions; nothing numeric
    is built here. The attributes mirror :class:`mfdopt.models.friction.DeviceModel`
    where the engine reads them: ``name``, ``nz`` (continuous states: 3),
    ``nlatch`` (0: no reversal latch), ``np``.
    """

    name = MR_MODEL
    state_names = ("y", "z", "u")
    latch_names: tuple[str, ...] = ()
    nz = 3
    nlatch = 0

    def __init__(self) -> None:
        self.param_names = MR_MODEL_PARAMS[MR_MODEL]
        self.np = len(self.param_names)

    def __repr__(self) -> str:
        return "MRDamperModel()"

    def unpack(self, theta) -> dict:
        """Named entries of the parameter vector ``theta`` (model order)."""
        return {n: theta[i] for i, n in enumerate(self.param_names)}

    def coefficients(self, theta, u) -> dict:
        """Voltage laws: ``alpha`` [N/m], ``c0``, ``c1`` [N s/m] at filtered voltage ``u`` [V]."""
        p = self.unpack(theta)
        return {
            "alpha": p["alpha_a"] + p["alpha_b"] * u,
            "c0": p["c0a"] + p["c0b"] * u,
            "c1": p["c1a"] + p["c1b"] * u,
        }

    def ydot(self, q, x, xdot, theta):
        """Rate of the internal displacement ``y`` [m/s]."""
        p = self.unpack(theta)
        c = self.coefficients(theta, q[2])
        return (c["alpha"] * q[1] + c["c0"] * xdot + p["k0"] * (x - q[0])) / (c["c0"] + c["c1"])

    def zdot(self, q, x, xdot, theta):
        """Rate of the evolutionary variable ``z`` [m/s]."""
        p = self.unpack(theta)
        z = q[1]
        r = xdot - self.ydot(q, x, xdot, theta)
        az = ca.fabs(z)
        return (-p["gamma"] * ca.fabs(r) * z * az ** (p["n"] - 1)
                - p["beta"] * r * az ** p["n"] + p["A"] * r)

    def udot(self, q, v, theta):
        """Rate of the filtered voltage [V/s] towards the command ``v`` [V]."""
        return -self.unpack(theta)["eta"] * (q[2] - v)

    def rhs(self, q, x, xdot, v, theta):
        """``qdot = [ydot, zdot, udot]``."""
        return ca.vertcat(self.ydot(q, x, xdot, theta), self.zdot(q, x, xdot, theta),
                          self.udot(q, v, theta))

    def force(self, q, x, xdot, theta, offset: bool = False):
        """Damper force [N]: ``c1 ydot + k1 x`` (building) or ``c1 ydot + k1 (x - x0)`` (lab).

        Parameters
        ----------
        q : SX/MX (3,)
            State ``[y [m], z [m], u [V]]``.
        x : SX/MX [m]
            Stroke.
        xdot : SX/MX [m/s]
            Stroke velocity.
        theta : SX/MX
            Parameters in model order [SI].
        offset : bool
            Include the accumulator preload ``-k1 x0`` (see the module docstring).
        """
        p = self.unpack(theta)
        c = self.coefficients(theta, q[2])
        f = c["c1"] * self.ydot(q, x, xdot, theta) + p["k1"] * x
        return f - p["k1"] * p["x0"] if offset else f

    def z_saturation(self, theta):
        """Saturation level of ``z`` [m] under steady sliding: ``(A / (gamma + beta))^(1/n)``.

        Where ``zdot = 0`` with ``xdot - ydot`` and ``z`` of one sign.
        """
        p = self.unpack(theta)
        return (p["A"] / (p["gamma"] + p["beta"])) ** (1 / p["n"])

    def post_yield_force(self, theta, xdot, u):
        """Force scale in steady sliding [N]: ``c0 xdot + alpha z_sat`` at voltage ``u`` [V].

        The force once ``z`` has saturated and ``c1`` carries the flow, with
        the spring terms left out; a scale for controllers, not the model force.
        """
        c = self.coefficients(theta, u)
        return c["c0"] * xdot + c["alpha"] * self.z_saturation(theta)

    def preyield_stiffness(self, theta, u):
        """Stiffest force-displacement slope of the damper [N/m] at filtered voltage ``u`` [V].

        At ``z = 0`` the evolutionary variable follows the relative stroke at
        rate ``A`` (``zdot = A (xdot - ydot)``), so the Bouc-Wen branch acts
        as a spring ``alpha A`` in parallel with ``k0``; both reach the
        force through the dashpot split ``c1 / (c0 + c1)``, and ``k1`` adds
        directly: ``(alpha A + k0) c1 / (c0 + c1) + k1``. The step of the
        closed-loop engine is sized from it
        (:meth:`mfdopt.simulate.structure.Structure.device_stiffness_rate`).
        """
        p = self.unpack(theta)
        c = self.coefficients(theta, u)
        return ((c["alpha"] * p["A"] + p["k0"]) * c["c1"] / (c["c0"] + c["c1"])
                + p["k1"])

    def initial_state(self, x0, u0):
        """State at rest at stroke ``x0`` [m] with filtered voltage ``u0`` [V]: ``[x0, 0, u0]``.

        At rest ``ydot = 0`` needs ``alpha z + k0 (x - y) = 0``; ``y = x0``,
        ``z = 0`` is the undeformed damper.
        """
        return ca.vertcat(x0, 0 * x0, u0)
