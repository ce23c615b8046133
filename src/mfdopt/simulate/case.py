"""One case: a building with its devices, under one hazard, with one control case.

:func:`run_case` is the one runner every path uses (:func:`mfdopt.simulate`,
the ``simulate`` command, campaigns, the design report's control comparison
and the demo). It runs

1. the uncontrolled building under the same hazard, the reference of the J
   indices (unless the caller has it: a campaign reads its peaks from the
   store, a comparison shares one);
2. the cases the control case needs (:attr:`ControlCase.needs`: the viscous
   case takes its design strokes from the passive-on run), again unless the
   caller gives their peaks;
3. the case itself, with the sensors, control period and computation delay
   of the run;

and returns the engine's :class:`~mfdopt.simulate.results.SimulationResult`
of the case with its J1-J4 (against the reference), the reference's peaks,
the hazard's description and the devices driven past their capacity.

What a control case *is* (how the structure and the controller are made from
a control spec) is the business of the control layer
(:func:`mfdopt.control.cases.control_case`); this module only runs
:class:`ControlCase` objects, so ``simulate`` never imports ``control``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, MutableMapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mfdopt.errors import InputError, InputWarning, SolverError
from mfdopt.simulate.indices import ResponsePeaks, performance_indices, response_peaks
from mfdopt.simulate.results import SimulationResult
from mfdopt.simulate.scenarios import HazardScenario
from mfdopt.simulate.sensors import Sensors
from mfdopt.simulate.structure import Structure

__all__ = ["CAPACITY_MARGIN", "CaseSetup", "ControlCase", "case_setup", "over_capacity",
           "reference_options", "run_case"]


@dataclass(frozen=True)
class CaseSetup:
    """What a control case's ``make`` is told about the run.

    Attributes
    ----------
    sensors : Sensors or None
        The measured channels (None: the engine's full state).
    dt_control : float [s]
        Control period of the run.
    seed : int
        Seed of the run (sensor noise, wind phases).
    """

    sensors: Sensors | None
    dt_control: float
    seed: int = 0


#: make(structure, needed, setup) -> (structure to run, controller or None); ``needed`` maps
#: each name of ``ControlCase.needs`` to the ResponsePeaks of that run
MakeFn = Callable[[Structure, Mapping[str, ResponsePeaks], CaseSetup], tuple[Structure, Any]]


@dataclass(frozen=True)
class ControlCase:
    """How one control case is run (built by :func:`mfdopt.control.cases.control_case`).

    Attributes
    ----------
    name : str
        The control as the user named it (``"passive-on"``, ``"smc:1"``).
    uses_devices : bool
        False when the run ignores the layout and the devices (the
        uncontrolled building).
    needs : tuple of str
        Control cases whose peaks this case needs, run first on the same
        building, layout and hazard.
    make : callable
        ``make(structure, needed, setup) -> (structure, controller)``.
    sensors : tuple of str or None
        Sensor channels the case measures by default; None: the engine's
        default (the full state).
    settings : str or None
        The settings file the case reads (campaigns hash it into run ids).
    semiactive : bool
        The case commands devices from measurements: it takes sensors, a
        control rate and a computation delay.
    control_period : float or None [s]
        The period the case is designed for (a settings file's), used when
        the run gives no control rate.
    """

    name: str
    uses_devices: bool
    needs: tuple[str, ...]
    make: MakeFn
    sensors: tuple[str, ...] | None = None
    settings: str | None = None
    semiactive: bool = False
    control_period: float | None = None


#: a device's peak |force| may exceed its capacity by this fraction before a warning: the
#: bristle damping and the stage transitions of the 3-stage model add a little force on top
#: of the friction level; 10% is our choice of what is still "at capacity"
CAPACITY_MARGIN = 0.10


def over_capacity(result: SimulationResult, margin: float = CAPACITY_MARGIN) -> list[dict]:
    """Friction devices whose peak |force| exceeds their capacity by more than ``margin``.

    The capacity of a device is its largest steady friction level at maximum
    actuation (:func:`mfdopt.simulate.devices.device_capacity`); MR and
    viscous dampers have none and are not checked.

    Parameters
    ----------
    result : SimulationResult
    margin : float [-]
        Allowed excess over the capacity (0.10: 10%).

    Returns
    -------
    list of dict
        ``{"block", "story", "params", "peak_N", "capacity_N"}``, worst excess first.
    """
    from mfdopt.simulate.devices import device_capacity

    st = result.structure
    if not st.m or st.layout is None or result.device_force.shape[0] == 0:
        return []
    peaks = np.max(np.abs(np.asarray(result.device_force, float)), axis=0)
    out = []
    for j in np.asarray(st.nonlinear, int):
        ps = st.params[j]
        cap = device_capacity(ps) if ps is not None else None
        if cap and peaks[j] > (1.0 + margin) * cap:
            out.append({"block": int(j) + 1, "story": int(st.layout.placements[j].story),
                        "params": ps.name, "peak_N": float(peaks[j]), "capacity_N": cap})
    return sorted(out, key=lambda d: -d["peak_N"] / d["capacity_N"])


def _warn_over_capacity(label: str, over: list[dict], margin: float) -> None:
    if not over:
        return
    shown = "; ".join(
        f"story {d['story']} device {d['block']} ({d['params']}): peak "
        f"{d['peak_N'] / 1e3:.4g} kN vs capacity {d['capacity_N'] / 1e3:.4g} kN"
        for d in over[:3])
    more = f"; and {len(over) - 3} more" if len(over) > 3 else ""
    warnings.warn(
        f"{label}: {len(over)} device(s) exceed their capacity (largest friction level at "
        f"maximum actuation) by more than {100 * margin:g}%: {shown}{more}; the devices are "
        "undersized for this hazard", InputWarning, stacklevel=3)


def _period(rate_hz: float | None) -> float | None:
    if rate_hz is None:
        return None
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, int | float) \
            or not (math.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"control_rate = {rate_hz!r}: give a rate > 0 [Hz], e.g. 100")
    return 1.0 / float(rate_hz)


def case_setup(structure: Structure, case: ControlCase, sensors: Sensors | None = None,
               control_rate: float | None = None, options=None, seed: int = 0) -> CaseSetup:
    """Sensors and control period a case is designed and run with.

    Parameters
    ----------
    structure : Structure
    case : ControlCase
    sensors : Sensors, optional
        Default: ``case.sensors`` (None: the engine's default).
    control_rate : float [Hz], optional
        Default: ``case.control_period``, else the period of ``options``.
    options : EngineOptions, optional
    seed : int

    Returns
    -------
    CaseSetup
        The sensors (checked against the structure) and the control period
        [s] the engine realises: a whole number of integrator steps.
    """
    from mfdopt.simulate.engine import Engine, EngineOptions

    opts = options if options is not None else EngineOptions()
    sens = sensors if sensors is not None else (
        Sensors(case.sensors) if case.sensors is not None else None)
    if sens is not None:
        sens.expand(structure.n, structure.m)  # a bad channel spec fails here, one line
    dt = _period(control_rate) or case.control_period or opts.dt_control
    h, n_sub = Engine(structure, replace(opts, dt_control=dt), sens).step_sizes()
    return CaseSetup(sens, h * n_sub, seed)


def reference_options(structure: Structure, options):
    """Engine options of the uncontrolled reference (and dashpot equivalents) of ``structure``.

    The reference is integrated with the sub-step of the structure with its
    devices (the step their stiffness needs) rather than the bare
    building's: the indices then compare responses sampled at the same
    instants. A short load (a blast pulse of a few milliseconds) otherwise
    enters the case's absolute accelerations at its peak and the reference's
    between samples, and J2 compares the two samplings instead of the
    responses. Options that fix ``dt`` are kept.

    Parameters
    ----------
    structure : Structure
        The building with its devices (a bare one is returned unchanged).
    options : EngineOptions

    Returns
    -------
    EngineOptions
    """
    from mfdopt.simulate.engine import Engine

    if options.dt is not None or structure.m == 0:
        return options
    h, _ = Engine(structure, options).step_sizes()
    return replace(options, dt=h)


def _engine_run(structure: Structure, scenario: HazardScenario, controller, label: str,
                options, sensors: Sensors | None, progress: bool) -> SimulationResult:
    """One engine run with a labelled progress bar (sub-steps) when ``progress``."""
    from mfdopt.simulate.engine import Engine

    eng = Engine(structure, options, sensors)
    if progress:
        from mfdopt.progress import Progress, stage

        h, n_sub = eng.step_sizes()
        steps = int(math.ceil(scenario.duration / h))
        stage("simulate", f"{label}: {steps} steps of {h * 1e3:.3g} ms")
        bar = Progress("simulate", label, steps, enabled=True)
        opts = replace(options, progress=lambda done, total: bar.update(done * n_sub))
        with bar:
            r = Engine(structure, opts, sensors).run(scenario.excitation, controller,
                                                     duration=scenario.duration)
    else:
        r = eng.run(scenario.excitation, controller, duration=scenario.duration)
    return replace(r, controller=label)


def run_case(
    structure: Structure,
    scenario: HazardScenario,
    case: ControlCase,
    *,
    resolve: Callable[[str], ControlCase] | None = None,
    reference: SimulationResult | ResponsePeaks | None = None,
    needed: Mapping[str, ResponsePeaks] | None = None,
    sensors: Sensors | None = None,
    control_rate: float | None = None,
    computation_delay: int = 0,
    seed: int = 0,
    options=None,
    progress: bool = False,
    runs: MutableMapping[str, SimulationResult] | None = None,
    capacity_margin: float = CAPACITY_MARGIN,
) -> SimulationResult:
    """Run one control case with its uncontrolled reference (module docstring).

    Parameters
    ----------
    structure : Structure
        The building with its devices (the bare building for ``uncontrolled``).
    scenario : HazardScenario
        The hazard on this building.
    case : ControlCase
    resolve : callable, optional
        ``resolve(name) -> ControlCase`` for the cases ``case.needs`` and the
        uncontrolled reference; required when they are not given.
    reference : SimulationResult or ResponsePeaks, optional
        The uncontrolled run of the same building and hazard.
    needed : dict of str to ResponsePeaks, optional
        Peaks of the runs ``case.needs``.
    sensors : Sensors, optional
        Measured channels of a semi-active case (default ``case.sensors``).
    control_rate : float [Hz], optional
        Controller rate of a semi-active case (default: the engine's).
    computation_delay : int
        Whole control periods between a measurement and its command acting.
    seed : int
        Seed of the run (sensor noise).
    options : EngineOptions, optional
    progress : bool
        A labelled progress bar per engine run on stderr.
    runs : dict, optional
        Results by case name shared between calls on the same structure and
        hazard (the reference and the needed runs are taken from it and added
        to it).
    capacity_margin : float [-]
        Excess over a friction device's capacity that is warned about.

    Returns
    -------
    SimulationResult
        The case's run with ``case``, ``indices`` (None when it failed),
        ``reference`` (peaks), ``hazard`` (the scenario's info) and
        ``over_capacity`` set. A run that diverged is returned with its
        status and the history up to the failure.

    Raises
    ------
    ValueError
        Settings that do not apply to the case (sensors of a passive case), a
        case that needs devices on a bare building.
    SolverError
        The uncontrolled reference or a needed run failed.
    """
    from mfdopt.simulate.engine import EngineOptions

    opts = options if options is not None else EngineOptions()
    if not case.semiactive and (sensors is not None or control_rate is not None
                                or computation_delay):
        raise InputError("sensors, control_rate and computation_delay apply to the semi-active "
                         f"controllers only, not to control {case.name}")
    if isinstance(computation_delay, bool) or not isinstance(computation_delay, int) \
            or computation_delay < 0:
        raise InputError(f"computation_delay = {computation_delay!r}: give a whole number of "
                         "control periods >= 0")
    if case.uses_devices and structure.m == 0:
        raise InputError(f"control {case.name}: building {structure.building.name!r} has no "
                         "damper layout; give a layout or use control uncontrolled")
    runs = {} if runs is None else runs
    ref: ResponsePeaks | None = None

    def need(name: str) -> SimulationResult:
        if name not in runs:
            if resolve is None:
                raise InputError(f"control {case.name} needs the {name} run; give its peaks")
            runs[name] = run_case(structure, scenario, resolve(name), resolve=resolve,
                                  reference=ref, seed=seed, options=opts, progress=progress,
                                  runs=runs, capacity_margin=capacity_margin)
        r = runs[name]
        if not r.success:
            raise SolverError(f"the {name} run that control {case.name} needs failed: "
                              f"{r.message}")
        return r

    if case.name == "uncontrolled":
        ref = None
    elif reference is not None:
        ref = reference if isinstance(reference, ResponsePeaks) else response_peaks(reference)
    else:
        ref = need("uncontrolled").peaks
    got = dict(needed or {})
    # needs are runs of the model devices (passive-on for the viscous equivalents): a
    # structure of dashpots only runs as it is and needs none
    for name in case.needs if structure.n_nonlinear else ():
        if name not in got:
            got[name] = need(name).peaks
    setup = case_setup(structure, case, sensors, control_rate, opts, seed)
    sens = setup.sensors
    run_opts = replace(opts, dt_control=_period(control_rate) or case.control_period
                       or opts.dt_control, computation_delay=computation_delay)
    st, ctrl = case.make(structure, got, setup)
    if not case.uses_devices or st.n_nonlinear == 0 < structure.n_nonlinear:
        # the bare building and the dashpot equivalents at the devices' sub-step, as the
        # reference: the same sampling as the cases they are compared with
        run_opts = reference_options(structure, run_opts)
    if case.semiactive:
        run_opts = replace(run_opts, dt_control=setup.dt_control)
    res = _engine_run(st, scenario, ctrl, case.name, run_opts, sens if case.semiactive
                      else None, progress)
    over = over_capacity(res, capacity_margin) if res.success else []
    _warn_over_capacity(case.name, over, capacity_margin)
    indices = None
    if res.success:
        indices = performance_indices(res.peaks, ref if ref is not None else res.peaks)
    res = replace(res, case=case.name, indices=indices,
                  reference=ref if ref is not None else (res.peaks if res.success else None),
                  reference_run=runs.get("uncontrolled"), hazard=dict(scenario.info),
                  over_capacity=tuple(over),
                  sensors=tuple(sens.channels) if case.semiactive and sens is not None else ())
    runs.setdefault(case.name, res)
    return res
