"""Semi-active control cases: a control spec string turned into a controller.

The forms (:data:`SEMIACTIVE_KINDS`), shared by ``mfdopt simulate --control``
(:mod:`mfdopt.report.semiactive_cases`) and the campaign registry
(:mod:`mfdopt.campaign.controls`):

* ``clipped-optimal``: :func:`mfdopt.control.clipped_optimal.design_clipped_optimal`
  with its default weights;
* ``smc:1`` .. ``smc:5`` (the shipped weight sets ``smc1`` .. ``smc5``) or
  ``smc:FILE.toml``: the observer-based sliding mode law of
  :func:`mfdopt.control.smc.design_smc`;
* ``mdc:FILE``, ``vmdc:FILE``, ``isdc:FILE``: the delay-feedback laws of
  :func:`mfdopt.control.isdc.controller_from_spec`, settings from the TOML
  file; a missing ``force_capacity`` is the largest device capacity
  (:func:`device_capacity`);
* bare ``mdc``, ``vmdc``, ``isdc``: settings chosen from the structure
  (:func:`default_delay_controller`), with a warning naming them.

Each is designed from the :class:`~mfdopt.control.context.ControllerContext`
of the run (structure, sensors, control period); a controller with
``set_context`` gets the same context before the run.

Default sensors (:func:`default_sensors`): the model-based laws measure
``accel:all``, ``stroke:all``, ``force:all`` (Kalman filter and measured
forces); the delay-feedback laws ``stroke:all`` (bare ``mdc``, ``vmdc``,
``isdc`` also ``stroke_rate:all``, for the semi-active rule).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mfdopt.errors import InputError

__all__ = ["SEMIACTIVE_KINDS", "default_delay_controller", "default_sensors", "device_capacity",
           "is_semiactive", "semiactive_controller", "settings_file"]

#: the ``--control`` forms of the semi-active controllers
SEMIACTIVE_KINDS = ("clipped-optimal", "smc:1..5", "smc:FILE.toml", "mdc[:FILE]",
                    "vmdc[:FILE]", "isdc[:FILE]")

_MODEL_SENSORS = ("accel:all", "stroke:all", "force:all")
_DELAY_SENSORS = ("stroke:all",)
_DELAY = ("mdc", "vmdc", "isdc")


def _kind(spec: str) -> str:
    return str(spec).partition(":")[0].strip().lower()


def is_semiactive(spec: str) -> bool:
    """True when ``spec`` names a semi-active controller (not checked further)."""
    return spec == "clipped-optimal" or _kind(spec) in ("smc", *_DELAY)


def default_sensors(spec: str) -> tuple[str, ...]:
    """Sensor channels a controller needs by default (module docstring)."""
    if str(spec).strip().lower() in _DELAY:  # bare: the semi-active rule needs stroke rates
        return (*_DELAY_SENSORS, "stroke_rate:all")
    return _DELAY_SENSORS if _kind(spec) in _DELAY else _MODEL_SENSORS


def settings_file(spec: str) -> str | None:
    """The settings file a control spec names (``smc:FILE``, ``mdc:FILE`` ...), else None.

    ``smc:1`` .. ``smc:5`` and ``smc:NAME`` of a shipped weight set
    (:func:`mfdopt.control.smc.available_smc_sets`) name no file.
    """
    from mfdopt.control.smc import available_smc_sets

    kind, _, arg = str(spec).partition(":")
    kind, arg = kind.strip().lower(), arg.strip()
    if not arg or kind not in ("smc", *_DELAY):
        return None
    if kind == "smc" and (arg.isdigit() or arg in available_smc_sets()):
        return None
    return arg


def semiactive_controller(spec: str, structure, sensors, dt_control: float):
    """Controller of ``--control spec``, designed for this structure, sensors and period.

    Parameters
    ----------
    spec : str
        One of :data:`SEMIACTIVE_KINDS`.
    structure : Structure
        Building with its model devices.
    sensors : Sensors
    dt_control : float [s]
        Control period of the run.

    Returns
    -------
    controller
        A symbolic (clipped-optimal, SMC) or Python (MDC, VMDC, ISDC) controller,
        its context set.

    Raises
    ------
    InputError
        Unknown controller, bad settings file, or sensors the controller cannot use.
    """
    from mfdopt.control.context import controller_context

    sensors.expand(structure.n, structure.m)  # bad channel specs fail here, one line
    ctx = controller_context(structure, sensors, dt_control)
    if ctx.n_devices == 0:
        raise InputError(f"--control {spec}: the building has no model devices to command")
    kind, _, arg = str(spec).partition(":")
    kind, arg = kind.strip().lower(), arg.strip()
    if spec == "clipped-optimal":
        from mfdopt.control.clipped_optimal import (
            ClippedOptimalController,
            design_clipped_optimal,
        )

        return ClippedOptimalController(design_clipped_optimal(ctx))
    if kind == "smc":
        from mfdopt.control.smc import SMCController, design_smc

        if not arg:
            raise InputError(f"--control {spec}: write smc:1 .. smc:5 or smc:FILE.toml")
        weights = f"smc{arg}" if arg.isdigit() else arg
        return SMCController(design_smc(ctx, weights), name=f"smc:{arg}")
    if kind in _DELAY:
        from mfdopt.control.isdc import controller_from_spec

        if not arg:
            if ":" in str(spec):
                raise InputError(f"--control {spec}: write {kind} (settings from the structure) "
                                 f"or {kind}:FILE (TOML settings: tau, gains, channels, ...)")
            ctrl = default_delay_controller(kind, ctx, dt_control)
        else:
            ctrl = controller_from_spec(f"{kind}:{arg}", ctx)
        if ctrl.settings.force_capacity is None and ctrl._realise_arg is None:
            cap = max(device_capacity(ps) for ps in ctx.params)
            ctrl.settings = replace(ctrl.settings, force_capacity=cap)
        ctrl.set_context(ctx)
        return ctrl
    raise InputError(f"unknown control {spec!r}; use a passive case or one of "
                     f"{', '.join(SEMIACTIVE_KINDS)}")


def _stroke_rate_channels(ctx) -> tuple[int, ...] | None:
    """The measured stroke-velocity channel of each device, or None when one is missing."""
    n = ctx.n_floors
    out = []
    for j in range(ctx.n_devices):
        row = np.r_[np.zeros(n), ctx.S[j]]
        hit = np.flatnonzero(np.all(np.isclose(ctx.Cy, row, rtol=0, atol=1e-12), axis=1)
                             & np.all(ctx.DyF == 0, axis=1) & np.all(ctx.Dyp == 0, axis=1)
                             & (ctx.Dyg == 0))
        if hit.size == 0:
            return None
        out.append(int(hit[0]))
    return tuple(out)


def default_delay_controller(kind: str, ctx, dt_control: float):
    """MDC, VMDC or ISDC with settings chosen from the structure, with one warning.

    :func:`mfdopt.control.mdc.structure_defaults`: ``tau = T1/4``, ``d = 2``,
    gains ``(0, c_eq omega_1)`` for 5% added damping of the first mode, the
    device strokes as channels; VMDC and ISDC also ``window`` (2 T1),
    ``recompute_every`` (T1/4), ``tau_min = T1/16``, ``tau_max = T1/2``; ISDC
    ``target_force`` half the largest device capacity and ``gain_max``
    ``10 c_eq`` [OURS]. Commands: the semi-active inverse rule of the device
    model (:class:`~mfdopt.control.semiactive.SemiActiveRealiser`) when every
    device is a friction device and the stroke rates are measured (the
    default sensors of a bare delay law), else the linear
    :class:`~mfdopt.control.mdc.ClippingRealiser`. The warning
    (:class:`~mfdopt.errors.InputWarning`) names every value assumed.
    """
    import warnings

    from mfdopt.control.isdc import ISDC, ISDCSettings
    from mfdopt.control.mdc import MDC, VMDC, MDCSettings, VMDCSettings, structure_defaults
    from mfdopt.control.semiactive import SemiActiveRealiser
    from mfdopt.errors import InputWarning
    from mfdopt.models.parameters import MODEL_PARAMS

    d = structure_defaults(ctx)
    cap = max(device_capacity(ps) for ps in ctx.params)
    rates = _stroke_rate_channels(ctx)
    realise = None
    if rates is not None and all(ps.model in MODEL_PARAMS for ps in ctx.params):
        realise = SemiActiveRealiser(ctx.params)
        how = "the semi-active inverse rule of the device model"
    else:
        how = f"the linear clipping realiser, force_capacity = {cap:.4g} N"
    base = {"tau": d.tau, "gains": (0.0, d.gain), "channels": d.channels,
            "force_capacity": cap, "stroke_rate_channels": rates}
    said = (f"tau = {d.tau:.4g} s (T1/4, T1 = {d.T1:.4g} s), d = 2, gains = [0, {d.gain:.4g}] "
            f"(c_eq = {d.c_eq:.4g} N s/m per device for {100 * d.damping_target:g}% added "
            f"damping of mode 1), channels = the device strokes, commands by {how}")
    if kind == "mdc":
        ctrl = MDC(MDCSettings(**base), ctx, realise)
    else:
        more = {"window": d.window, "recompute_every": d.recompute_every,
                "tau_min": d.tau_min, "tau_max": d.tau_max}
        said += (f", window = {d.window} samples (2 T1), recompute_every = "
                 f"{d.recompute_every}, tau in [{d.tau_min:.4g}, {d.tau_max:.4g}] s")
        if kind == "vmdc":
            ctrl = VMDC(VMDCSettings(**base, **more), ctx, realise)
        else:
            isdc = {"target_force": 0.5 * cap, "gain_max": 10 * d.c_eq}
            said += (f", target_force = {0.5 * cap:.4g} N, gain_max = {10 * d.c_eq:.4g} "
                     "N s/m")
            ctrl = ISDC(ISDCSettings(**base, **more, **isdc), ctx, realise)
    warnings.warn(f"--control {kind}: no settings file, assumed {said}; give {kind}:FILE to "
                  "choose", InputWarning, stacklevel=2)
    return ctrl



_CAPACITY: dict = {}


def device_capacity(ps) -> float:
    """Capacity of a device [N]: its largest steady friction level at maximum actuation.

    The largest of the forward and backward Coulomb and static levels of the
    model's own actuation law (:meth:`mfdopt.models.friction.DeviceModel.levels`)
    at ``ps.actuation_max``; for ``mfd-200kN`` the static forward level, 200 kN.

    Parameters
    ----------
    ps : ParameterSet
    """
    import casadi as ca

    from mfdopt.models.friction import DeviceModel

    if ps.model not in _CAPACITY:
        model = DeviceModel(ps.model)
        th, u = ca.SX.sym("theta", model.np), ca.SX.sym("u")
        lv = model.levels(th, u)
        levels = [lv[k] for k in ("Fc_fwd", "Fc_bwd", "Fs_fwd", "Fs_bwd") if k in lv]
        _CAPACITY[ps.model] = ca.Function("capacity", [th, u], [ca.vertcat(*levels)])
    return float(np.max(np.abs(np.asarray(
        _CAPACITY[ps.model](ps.vector(), float(ps.actuation_max))))))
