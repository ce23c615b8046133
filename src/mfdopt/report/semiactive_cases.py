"""Semi-active controllers of ``mfdopt simulate --control``.

``--control`` takes, beside the passive cases of
:data:`mfdopt.simulate.scenarios.PASSIVE_CASES`:

* ``clipped-optimal``: :func:`mfdopt.control.clipped_optimal.design_clipped_optimal`
  with its default weights;
* ``smc:1`` .. ``smc:5`` (the shipped weight sets ``smc1`` .. ``smc5``) or
  ``smc:FILE.toml``: the observer-based sliding mode law of
  :func:`mfdopt.control.smc.design_smc`;
* ``mdc:FILE``, ``vmdc:FILE``, ``isdc:FILE``: the delay-feedback laws of
  :func:`mfdopt.control.isdc.controller_from_spec`, settings from the TOML
  file; a missing ``force_capacity`` is the largest device capacity
  (:func:`mfdopt.report.commands_sim.device_capacity`);
* bare ``mdc``, ``vmdc``, ``isdc``: settings chosen from the structure
  (:func:`default_delay_controller`), with a warning naming them.

Each is designed from the :class:`~mfdopt.control.context.ControllerContext`
of the run (structure, sensors, control period), built here in the report
layer: the engine (``simulate``) never imports ``control``; a controller with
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

__all__ = ["SEMIACTIVE_KINDS", "default_delay_controller", "default_sensors", "history_columns",
           "is_semiactive", "semiactive_controller"]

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


def parse_sensors(text: str | None, spec: str):
    """:class:`~mfdopt.simulate.sensors.Sensors` of ``--sensors a,b,...`` (or the default)."""
    from mfdopt.simulate.sensors import Sensors

    if text is None:
        return Sensors(default_sensors(spec))
    chans = tuple(c.strip() for c in text.split(",") if c.strip())
    if not chans:
        raise InputError(f"--sensors {text!r}: give channels such as accel:all,stroke:all")
    return Sensors(chans)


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
        from mfdopt.report.commands_sim import device_capacity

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
    from mfdopt.report.commands_sim import device_capacity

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


def history_columns(result) -> dict[str, np.ndarray]:
    """Controller history as extra columns of the time table, NaN between control times.

    Names: ``ctrl_tau_s``, ``ctrl_d``, ``ctrl_force{j}_N`` (desired device
    forces), ``ctrl_command{j}``, ``ctrl_gain{i}``, ``ctrl_sliding{j}_m_s``
    (SMC's sliding variables), ``ctrl_applied{j}`` (the actuation the device
    had when the delay-feedback law ran) and ``ctrl_{name}{j}`` for any other internal
    output of a symbolic law (1-based), the value of period ``k`` on the
    sample at its start time. Every controller has ``force`` and ``command``
    (clipped-optimal and SMC through their law's internal outputs, MDC, VMDC
    and ISDC through their history). Empty when the result has no
    ``controller_history``.
    """
    h = result.controller_history
    if not h or "t" not in h or np.asarray(h["t"]).size == 0:
        return {}
    t = np.asarray(result.time, float)
    rows = np.clip(np.searchsorted(t, np.asarray(h["t"], float) - 1e-9 * max(result.dt, 1e-12)),
                   0, t.size - 1)
    out: dict[str, np.ndarray] = {}

    def put(name, values):
        col = np.full(t.size, np.nan)
        col[rows] = values
        out[name] = col

    for key, name in (("tau", "ctrl_tau_s"), ("d", "ctrl_d")):
        if key in h:
            put(name, np.asarray(h[key], float))
    named = {"force": "ctrl_force{}_N", "command": "ctrl_command{}", "gains": "ctrl_gain{}",
             "sliding": "ctrl_sliding{}_m_s", "applied": "ctrl_applied{}"}
    for key in h:
        if key in ("t", "tau", "d"):
            continue
        name = named.get(key, f"ctrl_{key}{{}}")
        a = np.asarray(h[key], float).reshape(rows.size, -1)
        for j in range(a.shape[1]):
            put(name.format(j + 1), a[:, j])
    return out
