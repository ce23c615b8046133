"""Tuning a controller's design parameters over a training set of hazards.

The objective is the mean over the training hazards of ``w1 J1 + w2 J2``
(true peak ratios against each hazard's uncontrolled run,
:mod:`mfdopt.simulate.indices`), each run through
:func:`mfdopt.simulate.case.run_case` exactly as ``mfdopt simulate`` runs
the settings. The parameters are searched in decades (``log10``) within
bounds, from the shipped default, by scipy's bounded Nelder-Mead with an
evaluation budget; the result is the best point evaluated.

Parameters tuned, per kind (:data:`SPACES`):

* ``smc``: the weights of the sliding-surface design (:class:`~mfdopt.control.smc.SMCWeights`:
  ``drift``, ``velocity``, ``accel``; ``regularization`` stays 1e-4), start ``smc:1``
  (velocity and accel weights 0: a weight at its lower bound, 1e-4, is 0);
* ``clipped-optimal``: the control weight ``r``, the weight of the floor accelerations next
  to the drift ratios (weight 1) and the Kalman filter's accelerometer noise, start the
  package default (:class:`~mfdopt.control.clipped_optimal_settings.ClippedOptimalSettings`,
  semi-active rule ``auto``; an acceleration weight at its lower bound, 1e-6, is 0).

Why derivative-free [decision]: these parameters enter the controller
through its design (a Riccati solution in numpy for both kinds), not
through the law the engine differentiates, so the closed-loop gradient with
respect to them is not available; the engine's reverse gradient serves the
clairvoyant bound (:mod:`mfdopt.control.bound`), whose decisions enter the
loop directly. With three parameters a simplex costs a few tens of runs per
hazard.

The result is written as the settings file the ``--control KIND:FILE``
option reads (:func:`write_settings`), with the training set, objective and
values in its description.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from mfdopt.control.bound import parse_objective
from mfdopt.errors import InputError
from mfdopt.fileio import write_text_atomic

__all__ = ["SPACES", "TuneOptions", "TuneResult", "tune_controller", "write_settings"]


@dataclass(frozen=True)
class _Space:
    names: tuple[str, ...]
    start: tuple[float, ...]  # log10
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    units: tuple[str, ...]
    # weights that are 0 at their lower bound, so that the default (a zero weight) is a point
    zero_at_lower: tuple[bool, ...]


#: tuned parameters per controller kind (log10 of the values, bounds in decades)
SPACES = {
    "smc": _Space(("drift", "velocity", "accel"), (0.0, -4.0, -4.0), (-4.0, -4.0, -4.0),
                  (2.0, 2.0, 2.0), ("-", "-", "-"), (False, True, True)),
    "clipped-optimal": _Space(("control_weight", "accel_weight", "accel_noise_m_s2"),
                              (-4.0, -6.0, math.log10(0.05)), (-9.0, -6.0, -3.0),
                              (0.0, 2.0, 0.0), ("-", "-", "m/s^2"), (False, True, False)),
}


def _settings(kind: str, values: Mapping[str, float], name: str):
    if kind == "smc":
        from mfdopt.control.smc import SMCWeights

        return SMCWeights(name=name, drift=values["drift"], velocity=values["velocity"],
                          accel=values["accel"], regularization=1e-4,
                          description="tuned by mfdopt control tune", provenance="ours")
    from mfdopt.control.clipped_optimal_settings import (
        ClippedOptimalSettings,
        KalmanNoise,
        RegulatedOutput,
    )
    from mfdopt.control.semiactive import SemiActiveOptions

    return ClippedOptimalSettings(
        outputs=(RegulatedOutput("drift_ratio", "all", 1.0),
                 RegulatedOutput("accel", "all", values["accel_weight"])),
        control_weight=values["control_weight"],
        noise=replace(KalmanNoise(), accel=values["accel_noise_m_s2"]),
        semiactive=SemiActiveOptions(rule="auto"), name=name,
        description="tuned by mfdopt control tune", provenance="ours")


@dataclass(frozen=True)
class TuneOptions:
    """Options of :func:`tune_controller`.

    Parameters
    ----------
    max_evaluations : int
        Objective evaluations (each one run per training hazard).
    xatol : float [decades]
        Nelder-Mead ``xatol``.
    fatol : float [-]
        Nelder-Mead ``fatol``.
    step : float [decades]
        Size of the initial simplex.
    """

    max_evaluations: int = 40
    xatol: float = 0.05
    fatol: float = 1e-4
    step: float = 1.0

    def __post_init__(self) -> None:
        if self.max_evaluations < 2:
            raise InputError(f"tune max_evaluations {self.max_evaluations!r}: need >= 2")
        for k in ("xatol", "fatol", "step"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"tune {k} {v!r}: give a positive number")


@dataclass(frozen=True, eq=False)
class TuneResult:
    """Outcome of :func:`tune_controller` (also when the budget ended the search).

    Attributes
    ----------
    status : str
        ``converged`` (Nelder-Mead's tolerances met) or ``max_evaluations``.
    message : str
    success : bool
        The tuned objective is at most the start's (always true: the best point is kept).
    kind : str
    objective_text : str
    objective, start_objective : float [-]
        Mean of ``w1 J1 + w2 J2`` over the training hazards.
    parameters, start_parameters : dict
        Values (not logarithms) of :data:`SPACES`.
    settings : object
        The tuned settings object (``control_case`` takes it).
    hazards : list of dict
        Per training hazard: ``hazard``, start and tuned ``J1``, ``J2``.
    evaluations : int
    runs : int
        Engine runs (evaluations times hazards, plus the uncontrolled references).
    wall_s : float [s]
    history : list of (int, float)
        ``(evaluation, objective)`` at each new best.
    """

    status: str
    message: str
    success: bool
    kind: str
    objective_text: str
    objective: float
    start_objective: float
    parameters: dict
    start_parameters: dict
    settings: object
    hazards: list
    evaluations: int
    runs: int
    wall_s: float
    history: list = field(default_factory=list)

    def summary(self) -> dict:
        """JSON-ready fields (without the settings object)."""
        return {"status": self.status, "success": self.success, "message": self.message,
                "kind": self.kind, "objective_text": self.objective_text,
                "objective": self.objective, "start_objective": self.start_objective,
                "parameters": self.parameters, "start_parameters": self.start_parameters,
                "hazards": self.hazards, "evaluations": self.evaluations, "runs": self.runs,
                "wall_s": self.wall_s}


def tune_controller(kind: str, structure, scenarios: Mapping[str, object],
                    objective: str = "J1+0.5*J2", *, options: TuneOptions | None = None,
                    engine_options=None, name: str = "tuned",
                    progress: Callable[[str], None] | None = None) -> TuneResult:
    """Tune a controller's design parameters on training hazards (module docstring).

    Parameters
    ----------
    kind : {"smc", "clipped-optimal"}
    structure : Structure
        Building with its devices.
    scenarios : mapping of str to HazardScenario
        Training hazards by label.
    objective : str
        ``"J1"``, ``"J2"`` or a weighted sum such as ``"J1+0.5*J2"``.
    options : TuneOptions, optional
    engine_options : EngineOptions, optional
    name : str
        Name of the tuned settings.
    progress : callable, optional
        ``progress(text)`` at each new best point.

    Returns
    -------
    TuneResult
    """
    import scipy.optimize

    from mfdopt.control.cases import control_case
    from mfdopt.simulate.case import run_case

    if kind not in SPACES:
        raise InputError(f"tune: control {kind!r} has no tuning space; use one of "
                         f"{', '.join(SPACES)}")
    if not scenarios:
        raise InputError("tune: give at least one training hazard")
    w = parse_objective(objective)
    o = options if options is not None else TuneOptions()
    sp = SPACES[kind]
    t0 = time.perf_counter()
    # the device structure: the reference runs at its sub-step (run_case)
    refs = {k: run_case(structure, sc, control_case("uncontrolled"), resolve=control_case,
                        options=engine_options).peaks for k, sc in scenarios.items()}
    runs = len(refs)
    best: dict = {}
    history: list = []
    count = [0]

    def values(x) -> dict:
        return {n: 0.0 if (z and v <= lo) else float(10.0 ** v)
                for n, v, lo, z in zip(sp.names, x, sp.lower, sp.zero_at_lower, strict=True)}

    def evaluate(x) -> tuple[float, list]:
        nonlocal runs
        settings = _settings(kind, values(x), name)
        rows = []
        for k, sc in scenarios.items():
            r = run_case(structure, sc, control_case(settings), resolve=control_case,
                         reference=refs[k], options=engine_options)
            runs += 1
            if not r.success or r.indices is None:
                rows.append({"hazard": k, "J1": math.nan, "J2": math.nan,
                             "status": r.status})
            else:
                rows.append({"hazard": k, "J1": r.indices.J1, "J2": r.indices.J2,
                             "status": r.status})
        vals = [w[0] * r["J1"] + w[1] * r["J2"] for r in rows]
        # a run that fails is worse than any that does not
        f = float(np.mean(vals)) if all(math.isfinite(v) for v in vals) else 1e3
        return f, rows

    def fun(x) -> float:
        x = np.clip(np.asarray(x, float), sp.lower, sp.upper)
        f, rows = evaluate(x)
        count[0] += 1
        if not best or f < best["f"]:
            best.update(f=f, x=x.copy(), rows=rows)
            history.append((count[0], f))
            if progress is not None:
                progress(f"tune {kind}: evaluation {count[0]}: objective {f:.4f} at "
                         + ", ".join(f"{n} {v:.3g}" for n, v in values(x).items()))
        return f

    x0 = np.array(sp.start, dtype=float)
    f0, rows0 = evaluate(x0)
    count[0] = 1
    best.update(f=f0, x=x0.copy(), rows=rows0)
    history.append((1, f0))
    simplex = [x0] + [x0 + o.step * np.eye(len(x0))[i] * (1 if x0[i] + o.step <= sp.upper[i]
                                                          else -1)
                      for i in range(len(x0))]
    res = scipy.optimize.minimize(
        fun, x0, method="Nelder-Mead", bounds=list(zip(sp.lower, sp.upper, strict=True)),
        options={"maxfev": o.max_evaluations - 1, "xatol": o.xatol, "fatol": o.fatol,
                 "initial_simplex": np.array(simplex)})
    status = "converged" if res.status == 0 else "max_evaluations"
    xb = best["x"]
    tuned = _settings(kind, values(xb), name)
    hz = [{"hazard": a["hazard"], "start_J1": a["J1"], "start_J2": a["J2"], "J1": b["J1"],
           "J2": b["J2"]} for a, b in zip(rows0, best["rows"], strict=True)]
    return TuneResult(
        status=status, message=f"Nelder-Mead: {res.message}", success=best["f"] <= f0,
        kind=kind, objective_text=objective, objective=best["f"], start_objective=f0,
        parameters=values(xb), start_parameters=values(x0), settings=tuned, hazards=hz,
        evaluations=count[0], runs=runs, wall_s=time.perf_counter() - t0, history=history)


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_settings(result: TuneResult, path: str | Path, training: str = "") -> Path:
    """Write the tuned settings as the TOML file ``--control KIND:FILE`` reads.

    Parameters
    ----------
    result : TuneResult
    path : str or path
        ``.toml`` file (written to a temporary file, then renamed).
    training : str
        What it was tuned on (kept as a comment and in the description).

    Returns
    -------
    Path
    """
    p = Path(path)
    if p.suffix != ".toml":
        raise InputError(f"tune out {p}: give a .toml file name")
    s, v = result.settings, result.parameters
    head = [f"# tuned by mfdopt control tune: {result.kind}, objective {result.objective_text}, "
            f"{result.status} after {result.evaluations} evaluations",
            f"# training: {training}" if training else "# training: (not given)",
            f"# mean objective {result.objective:.6g} (start {result.start_objective:.6g})"]
    desc = _toml_str(f"tuned on {training or 'the training hazards'}: {result.objective_text} "
                     f"{result.objective:.4g} (start {result.start_objective:.4g})")
    if result.kind == "smc":
        body = ["[smc]", f"name = {_toml_str(s.name)}", f"description = {desc}",
                'provenance = "ours"', f"drift = {v['drift']!r}",
                f"velocity = {v['velocity']!r}", f"accel = {v['accel']!r}",
                f"regularization = {s.regularization!r}"]
    else:
        n = s.noise
        body = ["[clipped_optimal]", f"name = {_toml_str(s.name)}", f"description = {desc}",
                'provenance = "ours"', f"control_weight = {v['control_weight']!r}",
                "sensors = [" + ", ".join(_toml_str(c) for c in s.measured) + "]",
                "outputs = [",
                '  { output = "drift_ratio:all", weight = 1.0 },',
                f'  {{ output = "accel:all", weight = {v["accel_weight"]!r} }},',
                "]", "", "[clipped_optimal.kalman]",
                f"ground_intensity_m2_s3 = {n.ground!r}",
                f"accel_noise_m_s2 = {v['accel_noise_m_s2']!r}",
                f"stroke_noise_m = {n.stroke!r}", f"force_noise_rel = {n.force!r}",
                f"other_noise_si = {n.other!r}", "", "[clipped_optimal.semiactive]",
                'rule = "auto"', f"smooth = {str(s.semiactive.smooth).lower()}"]
    write_text_atomic("\n".join(head + [""] + body) + "\n", p)
    return p
