"""Input Space Dependent Controller (ISDC): delay, dimension and gains adapted online.

ISDC (Cao and Laflamme, J. Eng. Mech. 2018) is the multi-delay law of
:mod:`mfdopt.control.mdc` whose delay ``tau``, embedding dimension ``d`` and
gains all follow the data of a sliding observation window:

* ``tau``: first minimum of the time-delayed mutual information, as VMDC;
* ``d``: first dimension whose false-nearest-neighbour fraction is below
  ``fnn_threshold`` (:func:`mfdopt.control.embedding.false_nearest_neighbours`
  at the current ``tau``), within ``[d_min, d_max]``, approached one step per
  update (only the fractions at ``d - 1`` and ``d`` are computed; a step
  down needs half the threshold);
* gains (the adaptation law used here): the gain *shape* is the least-norm
  vector whose delay terms add unit equivalent damping and no equivalent
  stiffness at the frequency implied by ``tau = T/4`` (``omega = pi / (2 tau)``;
  for harmonic ``x``, ``sum g_i x(t - i tau) = -c_eq x' - k_eq x`` with
  ``c_eq = sum g_i sin(i omega tau) / omega``, ``k_eq = -sum g_i cos(i omega tau)``);
  its *magnitude* ``c_eq`` [N s per channel unit] is set so that the RMS of the
  desired force over the window equals ``target_force``, moved by at most a
  factor ``max_gain_step`` per update and clipped to ``[gain_min, gain_max]``.

**Sequential adaptive algorithm**: every ``recompute_every`` control periods
one quantity is updated, in the order of ``sequence`` (default ``tau``, ``d``,
gains, then again), the other two held. Each candidate is accepted only if the
delayed feedback with the candidate ``(gains, tau)`` passes the stability
check (:func:`mfdopt.control.delay_stability.delay_stability`: spectral
abscissa below ``-stability_margin``) on the check plant:

* ``"context"``: the structure of the :class:`ControllerContext`, driven by the
  desired device forces actively (``sdot = A s + B Lam F``, ``F = -u``), the
  channels read through ``Cy`` (channels with device-force feedthrough, such as
  accelerations, are refused), reduced to its ``stability_modes`` lowest modes;
* ``"sdof"``: ``sdof_mass x'' + sdof_damping x' + sdof_stiffness x = u``;
* ``"off"``: no check (every candidate accepted).

**Anytime schedule** (``anytime = true``, the default): an update is not run
in one control period but as a sequence of bounded slices, one per period,
starting in its due period: (1) the candidate (for ``tau`` the MI curve, then
its first minimum; the gain law for the gains; for ``d`` one FNN tree build,
then one query of at most ``fnn_chunk`` points per slice, for each of the two
dimensions), (2) the delay system of the checked loop, (3) its generator
matrix, (4) its eigenvalues, (5) the Newton refinement from the right
(:func:`~mfdopt.control.delay_stability.refine_eigenvalues` with
``rightmost_only``) and the verdict. The candidate is computed from the window
of the due period and the controller state is unchanged until the verdict,
so the sequence of candidates and verdicts is that of the one-shot update
(``anytime = false``); an accepted candidate takes effect 4 periods (gains),
5 (``tau``) or at most ``2 (1 + ceil(256 / fnn_chunk)) + 4`` periods (``d``; 14
at the default 64) after its window instead of at once
(tests/test_isdc_anytime.py). An update due while one is still running
waits for the next due period, so keep ``recompute_every`` above the longest
update. The per-period cost is measured by ``bench/controller_cost.py``.

Every event is recorded in ``updates`` (time of the verdict, time of the
window, quantity, candidate, accepted, spectral abscissa).

**Limitation: collocated displacement sensors and higher modes.** The gain shape
treats ``tau`` as a quarter period. A delayed displacement ``g y(t - tau)`` adds
the decay rate ``-phi_k,dev phi_k,y g sin(w_k tau) / (2 w_k)`` to mode ``k``
(``phi`` mass-normalised). With a collocated sensor (``y`` moves with the
device), ``phi_k,dev phi_k,y > 0`` for every mode. So a ``tau`` near ``T1/4``
drives any mode with ``sin(w_k tau) < 0`` unstable in the checked loop.

On ``dyke3`` with the damper and the sensor at floor 1
(``design/controllers/threedof/stability_check.py``), ``tau = T1/4 = 0.046 s``
is ``0.73 T2``. The loop of the initial setting (gains ``[0, 3e5]`` N/m,
``c_eq`` 8785 N s/m) has its rightmost roots at +5.97 1/s and 15.97 Hz
(mode 2). Two independent computations give the same root: a sampled-data
model (+5.97 1/s) and the argument principle (one conjugate pair in
Re > 0). The loop is stable only for ``c_eq`` < 623 N s/m at that delay.
The candidates cannot get there:

* rejected candidates leave the state as it was, so every candidate starts
  from the initial setting;
* ``tau`` and ``d`` candidates keep ``c_eq``, and the RMS force target pushes
  the gains up by ``max_gain_step``;
* the step from ``d = 2`` to ``d = 3`` gives the same loop (the third gain
  of the least-norm shape is zero).

So the check rejects all 107 candidates under El Centro. This is correct for
an ideal actuator. The rejection is right, and the rule that makes the
candidates is what limits it.

A semi-active device cannot inject energy, so the rejected loop is not the
one that runs. The MR damper at the unstable initial setting decays in free
vibration (-6.8 1/s in the engine). For such devices the ``"context"`` check
is conservative: it limits the adaptation, not the run. With the sensor
at floor 3 the sign of the mode-2 term flips, and the same setting is
stable (-2.06 1/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mfdopt.control.delay_stability import (
    generator_matrix,
    modal_truncation,
    refine_eigenvalues,
    rightmost_eigenvalues,
    sdof_delay_system,
    state_feedback_delay_system,
)
from mfdopt.control.embedding import (
    false_nearest_neighbours_steps,
    first_minimum,
    mutual_information,
)
from mfdopt.control.mdc import (
    MDC,
    VMDC,
    MDCSettings,
    Realiser,
    VMDCSettings,
    _check_positive,
    settings_from_mapping,
)
from mfdopt.errors import InputError
from mfdopt.textio import read_toml

__all__ = [
    "ISDC",
    "ISDCSettings",
    "UpdateEvent",
    "controller_from_spec",
    "damping_gain_shape",
    "load_settings",
]

_QUANTITIES = ("tau", "d", "gains")


def damping_gain_shape(d: int, lag: int, dt: float) -> np.ndarray:
    """Least-norm gains with unit equivalent damping and zero equivalent stiffness.

    Parameters
    ----------
    d : int
        Delay terms, >= 2 (a single undelayed term cannot damp).
    lag : int
        Delay step [samples].
    dt : float [s]
        Sample period.

    Returns
    -------
    ndarray (d,) [1/s]
        ``g`` with ``sum g_i sin(i w tau) / w = 1`` and ``sum g_i cos(i w tau) = 0``
        at ``w = pi / (2 tau)``, ``tau = lag dt``.
    """
    if int(d) < 2:
        raise InputError(f"d = {d}: the gain shape needs at least 2 delay terms")
    tau = lag * dt
    w = math.pi / (2.0 * tau)
    i = np.arange(int(d))
    M = np.vstack([np.sin(i * w * tau) / w, np.cos(i * w * tau)])
    return M.T @ np.linalg.solve(M @ M.T, np.array([1.0, 0.0]))


@dataclass(frozen=True)
class ISDCSettings(VMDCSettings):
    """Settings of ISDC (those of :class:`VMDCSettings` plus the following).

    Attributes
    ----------
    gains : tuple of float
        Initial gains (their length is the initial ``d``).
    d_min, d_max : int
        Bounds of the online dimension (``d_min >= 2``).
    fnn_rtol, fnn_atol : float
        Kennel criteria (15, 2).
    fnn_threshold : float
        FNN fraction below which a dimension is accepted (0.01).
    target_force : float [N]
        RMS desired force over the window that the gain magnitude aims at.
    gain_min, gain_max : float [N s per channel unit]
        Bounds of the gain magnitude (equivalent damping ``c_eq``).
    max_gain_step : float
        Largest factor between two successive gain magnitudes (> 1).
    stability : {"context", "sdof", "off"}
        Plant of the stability check (module docstring).
    sdof_mass, sdof_stiffness, sdof_damping : float [kg, N/m, N s/m]
        Plant of the ``"sdof"`` check.
    stability_margin : float [1/s]
        Required decay rate of the checked loop.
    stability_nodes : int
        Chebyshev degree of the check (:func:`delay_stability`).
    stability_modes : int, optional
        ``"context"`` check on the lowest modes of the structure only
        (:func:`~mfdopt.control.delay_stability.modal_truncation`); None: all.
    sequence : tuple of str
        Order of the sequential updates, from ``"tau"``, ``"d"``, ``"gains"``.
    anytime : bool
        Spread each update over control periods, one bounded slice per period
        (module docstring); False: the whole update in its due period.
    fnn_chunk : int
        FNN query points per slice of the anytime schedule.
    """

    d_min: int = 2
    d_max: int = 5
    fnn_rtol: float = 15.0
    fnn_atol: float = 2.0
    fnn_threshold: float = 0.01
    target_force: float = 1.0
    gain_min: float = 0.0
    gain_max: float = math.inf
    max_gain_step: float = 2.0
    stability: str = "context"
    sdof_mass: float | None = None
    sdof_stiffness: float | None = None
    sdof_damping: float = 0.0
    stability_margin: float = 0.0
    stability_nodes: int = 24
    stability_modes: int | None = 4
    sequence: tuple = _QUANTITIES
    anytime: bool = True
    fnn_chunk: int = 64

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_positive("d_min", self.d_min, integer=True)
        _check_positive("d_max", self.d_max, integer=True)
        if self.d_min < 2 or self.d_max < self.d_min:
            raise InputError(
                f"d_min = {self.d_min}, d_max = {self.d_max}: need 2 <= d_min <= d_max"
            )
        if not self.d_min <= len(self.gains) <= self.d_max:
            raise InputError(
                f"gains: {len(self.gains)} initial gains outside [d_min, d_max] = "
                f"[{self.d_min}, {self.d_max}]"
            )
        _check_positive("fnn_rtol", self.fnn_rtol)
        _check_positive("fnn_atol", self.fnn_atol)
        if not 0 < self.fnn_threshold < 1:
            raise InputError(f"fnn_threshold = {self.fnn_threshold!r}: must be in (0, 1)")
        _check_positive("target_force [N]", self.target_force)
        if not (0 <= self.gain_min <= self.gain_max):
            raise InputError(
                f"gain_min = {self.gain_min}, gain_max = {self.gain_max}: need 0 <= min <= max"
            )
        if not self.max_gain_step > 1:
            raise InputError(f"max_gain_step = {self.max_gain_step!r}: must be > 1")
        if self.stability not in ("context", "sdof", "off"):
            raise InputError(f"stability = {self.stability!r}: use 'context', 'sdof' or 'off'")
        if self.stability == "sdof":
            if self.sdof_mass is None or self.sdof_stiffness is None:
                raise InputError("stability = 'sdof': give sdof_mass [kg] and sdof_stiffness [N/m]")
            _check_positive("sdof_mass [kg]", self.sdof_mass)
            _check_positive("sdof_stiffness [N/m]", self.sdof_stiffness)
        if self.sdof_damping < 0:
            raise InputError(f"sdof_damping = {self.sdof_damping}: must be >= 0 [N s/m]")
        if not self.stability_margin >= 0:
            raise InputError(f"stability_margin = {self.stability_margin!r}: must be >= 0 [1/s]")
        _check_positive("stability_nodes", self.stability_nodes, integer=True)
        if self.stability_modes is not None:
            _check_positive("stability_modes", self.stability_modes, integer=True)
        if not isinstance(self.anytime, bool):
            raise InputError(f"anytime = {self.anytime!r}: must be true or false")
        _check_positive("fnn_chunk", self.fnn_chunk, integer=True)
        seq = tuple(self.sequence)
        if not seq or any(q not in _QUANTITIES for q in seq):
            raise InputError(
                f"sequence = {self.sequence!r}: use entries from {', '.join(_QUANTITIES)}"
            )


@dataclass(frozen=True)
class UpdateEvent:
    """One step of the sequential adaptive algorithm.

    Attributes
    ----------
    t : float [s]
        Time of the verdict (when an accepted candidate takes effect).
    quantity : {"tau", "d", "gains"}
    candidate_tau : float [s]
    candidate_gains : tuple of float
    accepted : bool
    abscissa : float [1/s]
        Spectral abscissa of the checked loop (NaN when not checked).
    t_window : float [s]
        Time of the due period whose observation window gave the candidate
        (equal to ``t`` without the anytime schedule).
    """

    t: float
    quantity: str
    candidate_tau: float
    candidate_gains: tuple
    accepted: bool
    abscissa: float
    t_window: float = math.nan


class ISDC(VMDC):
    """Input Space Dependent Controller (see the module docstring).

    Parameters
    ----------
    settings : ISDCSettings
    context : ControllerContext, optional
        Needed for sensor labels, the default realiser's limits and the
        ``"context"`` stability check.
    realise : Realiser, optional

    Attributes
    ----------
    updates : list of UpdateEvent
    history : dict
        As :class:`~mfdopt.control.mdc.DelayFeedbackController`.
    """

    name = "isdc"

    def __init__(self, settings: ISDCSettings, context=None, realise: Realiser | None = None):
        if not isinstance(settings, ISDCSettings):
            raise InputError(f"ISDC: settings must be ISDCSettings, got {type(settings).__name__}")
        super().__init__(settings, context, realise)
        self.updates: list[UpdateEvent] = []

    def _history_depth(self) -> int:
        s = self.settings
        lag_max = self._lag(s.tau_max)
        return max(s.window, (s.d_max - 1) * lag_max + 1)

    def _reset_state(self) -> None:
        super()._reset_state()
        self.updates = []
        self._step = 0
        self._task = None
        self._now = 0.0
        self._plant = None
        if self.settings.stability == "context":
            self._plant = self._context_plant()

    def _context_plant(self):
        ctx = self.context
        if ctx is None:
            raise InputError(
                "isdc: stability = 'context' needs the controller context; "
                "give it or use stability = 'sdof' or 'off'"
            )
        idx = self._run.idx
        if np.any(np.abs(ctx.DyF[idx]) > 0):
            bad = ", ".join(ctx.sensor_labels[i] for i in np.unique(idx))
            raise InputError(
                f"isdc: stability check needs channels without device-force feedthrough "
                f"(drift, displacement, velocity, stroke); got {bad}"
            )
        A, BF, Cy = (
            np.asarray(ctx.A),
            np.asarray(ctx.B) @ np.asarray(ctx.Lam),
            np.asarray(ctx.Cy)[idx],
        )
        if (
            self.settings.stability_modes is not None
            and 2 * self.settings.stability_modes < A.shape[0]
        ):
            A, BF, Cy = modal_truncation(A, BF, Cy, self.settings.stability_modes)
        return A, BF, Cy

    # -- stability ----------------------------------------------------------
    def _check_system(self, lag: int, gains: np.ndarray):
        s = self.settings
        tau = lag * self._run.dt
        if s.stability == "sdof":
            return sdof_delay_system(s.sdof_mass, s.sdof_damping, s.sdof_stiffness, tau, gains)
        A, BF, Cy = self._plant
        nd = BF.shape[1]
        # F = -u: device j feeds back its own channel (row j of Cy)
        K = [-g * np.eye(nd) for g in gains]
        return state_feedback_delay_system(A, BF, Cy, K, tau)

    def _check_steps(self, lag: int, gains: np.ndarray):
        """The check in four slices (loop; generator; eigenvalues; Newton); returns the abscissa."""
        if self.settings.stability == "off":
            return math.nan
        sys_ = self._check_system(lag, gains)
        yield
        G = generator_matrix(sys_, n_nodes=int(self.settings.stability_nodes))
        yield
        ev = rightmost_eigenvalues(G, n_roots=4)
        yield
        # the verdict needs only the rightmost roots: refine from the right until certain
        return refine_eigenvalues(sys_, ev, rightmost_only=True).abscissa

    def check(self, lag: int, gains: np.ndarray) -> float:
        """Spectral abscissa [1/s] of the loop with ``(gains, tau = lag dt)`` on the check plant."""
        return _run_all(self._check_steps(lag, gains))

    def _accept(self, t_window: float, quantity: str, lag: int, gains: np.ndarray, a: float):
        s = self.settings
        ok = s.stability == "off" or (math.isfinite(a) and a < -s.stability_margin)
        self.updates.append(
            UpdateEvent(
                float(self._now),
                quantity,
                lag * self._run.dt,
                tuple(map(float, gains)),
                bool(ok),
                a,
                float(t_window),
            )
        )
        if ok:
            self.lag, self.tau, self.gains = lag, lag * self._run.dt, np.asarray(gains, float)
        return ok

    # -- candidates -----------------------------------------------------------
    def _magnitude(self) -> float:
        """Current equivalent damping ``c_eq`` of the gains at the current tau."""
        g = self.gains
        tau = self.lag * self._run.dt
        w = math.pi / (2.0 * tau)
        i = np.arange(g.size)
        return float(np.sum(g * np.sin(i * w * tau)) / w)

    def _dimension_steps(self, x: np.ndarray):
        """One step towards the FNN dimension: ``d - 1``, ``d`` or ``d + 1`` (a generator).

        Only the fractions at ``d - 1`` and ``d`` are computed: below half the
        threshold at ``d - 1`` -> step down (the half is a hysteresis, so that
        window-to-window scatter of the fraction does not toggle ``d``); below
        the threshold at ``d`` -> stay; else step up.
        Repeated updates reach the first dimension below the threshold
        (:func:`mfdopt.control.embedding.embedding_dimension`) one step at a time.
        """
        s = self.settings
        d = int(self.gains.size)
        d_fit = (x.size - 2) // self.lag  # largest d with an FNN test in the window
        if d_fit < 1:
            return d
        lo, hi = max(d - 1, 1), min(d, d_fit)
        frac = yield from false_nearest_neighbours_steps(
            x,
            self.lag,
            hi,
            rtol=s.fnn_rtol,
            atol=s.fnn_atol,
            dims=(lo, hi),
            chunk=int(s.fnn_chunk),
        )
        if lo < d and frac[lo - 1] < 0.5 * s.fnn_threshold:
            new = d - 1
        elif hi == d and frac[hi - 1] < s.fnn_threshold:
            new = d
        else:
            new = d + 1
        return int(np.clip(new, s.d_min, s.d_max))

    def _candidate_dimension(self, x: np.ndarray) -> int:
        """The dimension step of :meth:`_dimension_steps` in one call."""
        return _run_all(self._dimension_steps(x))

    def _mi_lag_steps(self, x: np.ndarray):
        """:meth:`VMDC._mi_lag` in two slices (the MI curve; its first minimum); returns the lag."""
        s = self.settings
        lo, hi = self._lag_bounds()
        mi = mutual_information(x, hi, s.mi_bins, s.mi_estimator)
        yield
        k, _ = first_minimum(mi, s.mi_smooth)
        return int(np.clip(max(int(k), 1), lo, hi))

    def _candidate_gains(self, window: np.ndarray, lag: int, d: int) -> np.ndarray:
        s = self.settings
        shape = damping_gain_shape(d, lag, self._run.dt)
        # RMS over the window of the force the unit-magnitude shape would demand,
        # at (up to) 64 evenly spaced instants
        n = window.shape[0] - (d - 1) * lag
        if n < 8:
            return self._magnitude() * shape
        k = np.arange(0, n, max(1, n // 64))
        u = np.einsum("kic,i->kc", window[k[:, None] + lag * np.arange(d)], shape)
        rms = float(np.sqrt(np.mean(u**2)))
        cur = self._magnitude()
        want = s.target_force / rms if rms > 0 else cur
        if cur > 0:
            want = min(max(want, cur / s.max_gain_step), cur * s.max_gain_step)
        return float(np.clip(want, s.gain_min, s.gain_max)) * shape

    # -- the sequential update, as slices -------------------------------------------
    def _update_steps(self, q: str, x: np.ndarray, t0: float):
        """One sequential update as a generator: each ``yield`` ends a slice.

        Slices: the candidate (MI curve and its minimum, or the gain law; the FNN fractions
        take one slice per tree build and per ``fnn_chunk`` query points), then
        the checked loop, its generator matrix, its eigenvalues, and the Newton
        refinement with the verdict. The candidate is computed from the window of the due
        period ``t0``; the controller state is not changed before the verdict.
        """
        s = self.settings
        mag = self._magnitude()
        d = int(self.gains.size)
        if q == "tau":
            lag = yield from self._mi_lag_steps(x)
            if lag == self.lag:
                return
            gains = mag * damping_gain_shape(d, lag, self._run.dt)
        elif q == "d":
            d_new = yield from self._dimension_steps(x)
            if d_new == d:
                return
            lag, gains = self.lag, mag * damping_gain_shape(d_new, self.lag, self._run.dt)
        else:
            win = self._hist.window()[: s.window, int(s.reference_channel)][:, None]
            lag, gains = self.lag, self._candidate_gains(win, self.lag, d)
            if np.allclose(gains, self.gains, rtol=1e-12, atol=0):
                return
        if s.stability != "off":
            yield
        a = yield from self._check_steps(lag, gains)
        self._accept(t0, q, lag, gains, a)

    def _update(self, t: float) -> None:
        self._now = t
        if self._task is not None:  # an update in progress: its next slice
            self._advance()
            return
        if not self._due():
            return
        x = self._window_signal()
        if x is None or np.ptp(x) == 0.0:
            return
        s = self.settings
        q = s.sequence[self._step % len(s.sequence)]
        self._step += 1
        self._task = self._update_steps(q, x, t)
        self._advance()
        while not s.anytime and self._task is not None:
            self._advance()

    def _advance(self) -> None:
        try:
            next(self._task)
        except StopIteration:
            self._task = None


def _run_all(steps):
    """Run a generator of slices to its end; its return value."""
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


_KINDS = {"mdc": (MDC, MDCSettings), "vmdc": (VMDC, VMDCSettings), "isdc": (ISDC, ISDCSettings)}


def load_settings(kind: str, path: str | Path):
    """Read MDC, VMDC or ISDC settings from a TOML file.

    The file holds the settings' fields as top-level keys (SI units, delays in
    seconds, window in samples), or under a table named after ``kind``.

    Parameters
    ----------
    kind : {"mdc", "vmdc", "isdc"}
    path : str or Path

    Returns
    -------
    MDCSettings, VMDCSettings or ISDCSettings
    """
    if kind not in _KINDS:
        raise InputError(f"controller kind {kind!r}: use one of {', '.join(_KINDS)}")
    p = Path(path)
    data = read_toml(p, f"{kind} settings file")
    if kind in data and isinstance(data[kind], dict):
        data = data[kind]
    cls = _KINDS[kind][1]
    if "sequence" in data and isinstance(data["sequence"], list):
        data = dict(data, sequence=tuple(data["sequence"]))
    for k in ("gain_max", "tau_max"):
        if data.get(k) == "inf":
            data = dict(data, **{k: math.inf})
    return settings_from_mapping(cls, data, str(p))


def controller_from_spec(spec: str, context=None, realise: Realiser | None = None):
    """Controller from a ``"kind:FILE"`` spec (``mdc:``, ``vmdc:``, ``isdc:``).

    Parameters
    ----------
    spec : str
        E.g. ``"isdc:settings/isdc.toml"``.
    context : ControllerContext, optional
    realise : Realiser, optional

    Returns
    -------
    MDC, VMDC or ISDC
    """
    kind, sep, path = str(spec).partition(":")
    if not sep or not path:
        raise InputError(f"controller {spec!r}: write kind:FILE with kind in {', '.join(_KINDS)}")
    cls = _KINDS.get(kind.strip().lower(), (None,))[0]
    if cls is None:
        raise InputError(f"controller {spec!r}: unknown kind {kind!r}; use {', '.join(_KINDS)}")
    return cls(load_settings(kind.strip().lower(), path), context, realise)
