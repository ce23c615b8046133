"""Along-wind floor forces from a multi-point turbulent wind field.

The mean wind follows a power law or a log law over height. The along-wind
fluctuation at each floor is a zero-mean stationary Gaussian process with a
one-sided auto-spectrum (Kaimal or Davenport) and the Davenport vertical
coherence ``exp(-Cz n dz / Ubar)``. Time series at all floors are drawn at once
by the spectral representation method (Shinozuka & Deodatis 1991): the
cross-spectral matrix is factored by Cholesky at every frequency, each column of
the factor gets independent random phases, and the sum of cosines is evaluated
with an FFT. Column ``m`` of the factor is shifted in frequency by
``m df / n_floors`` (the double-indexed frequencies of Deodatis 1996), which
makes one sample's cross-correlations match the target over the period of the
simulation (ergodicity) rather than only in the ensemble. The factor itself is
evaluated on the FFT grid; the shift is below one frequency step and the target
is smooth, so the error is negligible.

The floor force is the quasi-steady drag ``0.5 rho Cd A (U + u)|U + u|``,
written sign-safe so that a (rare) negative total speed pulls instead of pushes.

Spectra are one-sided in cyclic frequency ``n`` [Hz]: the variance is
``integral_0^inf S(n) dn``. Both spectra integrate to ``6 u*^2``, so a
turbulence intensity ``I`` at the reference height gives the friction velocity
``u* = I U_ref / sqrt(6)``.

References
----------
Davenport, A. G. (1961). The spectrum of horizontal gustiness near the ground in
high winds. Q. J. R. Meteorol. Soc. 87, 194-211.
Kaimal, J. C., Wyngaard, J. C., Izumi, Y., Cote, O. R. (1972). Spectral
characteristics of surface-layer turbulence. Q. J. R. Meteorol. Soc. 98, 563-589.
Simiu, E., Scanlan, R. H. (1996). Wind Effects on Structures, 3rd ed. Wiley
(Kaimal form ``n S / u*^2 = 200 f / (1 + 50 f)^(5/3)``, ``f = n z / U(z)``;
decay coefficient ``Cz`` of about 10 for vertical separations).
Shinozuka, M., Deodatis, G. (1991). Simulation of stochastic processes by
spectral representation. Appl. Mech. Rev. 44(4), 191-204.
Deodatis, G. (1996). Simulation of ergodic multivariate stochastic processes.
J. Eng. Mech. 122(8), 778-787.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from mfdopt.errors import InputError
from mfdopt.units import FOOT

#: von Karman constant [-]
VON_KARMAN = 0.4

_PROFILES = ("power", "log")
_SPECTRA = ("kaimal", "davenport")


@dataclass(frozen=True)
class WindParams:
    """Parameters of the wind field and the drag model.

    Defaults are a generic suburban site [OURS]; use :func:`shizuoka_short` or
    :func:`boston_tall` for the two buildings of the study.

    Attributes
    ----------
    mean_speed : float [m/s]
        Mean wind speed at ``reference_height`` (averaging time of the mean:
        the simulation duration, 10 min by default).
    reference_height : float [m]
        Height at which ``mean_speed`` (and ``turbulence_intensity``) are given.
    profile : {'power', 'log'}
        Mean-speed profile. ``'power'``: ``U(z) = U_ref (z / z_ref)^alpha``;
        ``'log'``: ``U(z) = U_ref ln(z / z0) / ln(z_ref / z0)``.
    alpha : float [-]
        Power-law exponent (0.25 suburban by default; ASCE 7 exposure B uses
        1/4.0, exposure C 1/6.5 for the mean-hourly speed).
    z0 : float [m]
        Roughness length for the log law, and for the friction velocity when
        neither ``friction_velocity`` nor ``turbulence_intensity`` is given
        (``u* = kappa U_ref / ln(z_ref / z0)``). 0.3 m: suburban terrain.
    spectrum : {'kaimal', 'davenport'}
        Along-wind auto-spectrum. Kaimal depends on height; Davenport uses the
        mean speed at 10 m for every height.
    friction_velocity : float or None [m/s]
        Shear velocity ``u*``; overrides ``turbulence_intensity``.
    turbulence_intensity : float or None [-]
        ``sigma_u / U`` at the reference height; gives ``u* = I U_ref / sqrt(6)``.
    cz : float [-]
        Decay coefficient of the vertical coherence ``exp(-cz n dz / Ubar)``;
        10 after Simiu & Scanlan (1996).
    air_density : float [kg/m^3]
        1.225: standard sea-level air (ISO 2533).
    drag_coefficient : float [-]
        Along-wind force coefficient of a floor's facade, windward plus leeward;
        1.3 = 0.8 + 0.5 (ASCE 7-16 Fig. 27.3-1 wall pressure coefficients for a
        square plan).
    dt : float [s]
        Sampling interval of the series (0.1 s: the thesis's 10 Hz).
    duration : float [s]
        Length of the series (600 s: the thesis's 10 min).
    n_freq : int or None
        Number of frequency steps between 0 and the Nyquist frequency
        ``1 / (2 dt)``. The FFT length is ``2 n_freq`` and the simulated
        period ``2 n_freq dt`` must cover ``duration``. Default: the smallest
        power of two that does.
    cutoff_hz : float or None [Hz]
        Components above this frequency are left out. Default: Nyquist.
    name, source : str
        Provenance of the parameter set.
    """

    mean_speed: float = 30.0
    reference_height: float = 10.0
    profile: str = "power"
    alpha: float = 0.25
    z0: float = 0.3
    spectrum: str = "kaimal"
    friction_velocity: float | None = None
    turbulence_intensity: float | None = None
    cz: float = 10.0
    air_density: float = 1.225
    drag_coefficient: float = 1.3
    dt: float = 0.1
    duration: float = 600.0
    n_freq: int | None = None
    cutoff_hz: float | None = None
    name: str = "generic"
    source: str = "mfdopt defaults [OURS]"


@dataclass(frozen=True)
class WindLoad:
    """Wind speeds and floor forces, sampled at ``params.dt``.

    Attributes
    ----------
    time : array (nt,) [s]
        Sample times, starting at 0.
    heights : array (nf,) [m]
        Floor heights above ground.
    mean_speed : array (nf,) [m/s]
        Target mean speed at each floor.
    velocity : array (nt, nf) [m/s]
        Total along-wind speed ``U + u`` at each floor.
    force : array (nt, nf) [N]
        Along-wind drag force on each floor.
    tributary_areas : array (nf,) [m^2]
        Facade area loaded at each floor.
    params : WindParams
        Parameters used.
    seed : int or None
        Seed of the random phases.
    """

    time: np.ndarray
    heights: np.ndarray
    mean_speed: np.ndarray
    velocity: np.ndarray
    force: np.ndarray
    tributary_areas: np.ndarray
    params: WindParams
    seed: int | None

    @property
    def fluctuation(self) -> np.ndarray:
        """Turbulent part ``u`` of the speed, array (nt, nf) [m/s]."""
        return self.velocity - self.mean_speed[None, :]

    @property
    def mean_force(self) -> np.ndarray:
        """Drag force at the mean speed, array (nf,) [N]."""
        p = self.params
        return 0.5 * p.air_density * p.drag_coefficient * self.tributary_areas * self.mean_speed**2


def _check_params(p: WindParams) -> None:
    where = f"WindParams {p.name!r}"

    def positive(value: float, field: str, fix: str) -> None:
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{where}: {field}={value!r} must be positive; {fix}")

    positive(p.mean_speed, "mean_speed", "give the mean speed in m/s")
    positive(p.reference_height, "reference_height", "give the height in m")
    positive(p.z0, "z0", "give a roughness length in m (0.01-2)")
    positive(p.cz, "cz", "use about 10")
    positive(p.air_density, "air_density", "use 1.225 kg/m^3")
    positive(p.drag_coefficient, "drag_coefficient", "use about 1.3")
    positive(p.dt, "dt", "use 0.1 s")
    positive(p.duration, "duration", "use 600 s")
    if p.profile not in _PROFILES:
        raise InputError(f"{where}: profile={p.profile!r} unknown; use one of {_PROFILES}")
    if p.spectrum not in _SPECTRA:
        raise InputError(f"{where}: spectrum={p.spectrum!r} unknown; use one of {_SPECTRA}")
    if p.profile == "power" and not (0 < p.alpha < 1):
        raise InputError(f"{where}: alpha={p.alpha!r} must be in (0, 1); use 0.1-0.4")
    if p.profile == "log" and p.reference_height <= p.z0:
        raise InputError(f"{where}: reference_height must exceed z0={p.z0} m")
    if p.friction_velocity is not None:
        positive(p.friction_velocity, "friction_velocity", "give u* in m/s or None")
    if p.turbulence_intensity is not None:
        positive(p.turbulence_intensity, "turbulence_intensity", "give sigma_u/U or None")
    if p.duration < 2 * p.dt:
        raise InputError(f"{where}: duration={p.duration} s is shorter than two steps dt={p.dt}")
    nyquist = 0.5 / p.dt
    if p.cutoff_hz is not None and not (0 < p.cutoff_hz <= nyquist * (1 + 1e-12)):
        raise InputError(
            f"{where}: cutoff_hz={p.cutoff_hz} must be in (0, {nyquist:g}] (Nyquist of dt); "
            "lower it or reduce dt"
        )
    if p.n_freq is not None and (int(p.n_freq) != p.n_freq or p.n_freq < 1):
        raise InputError(f"{where}: n_freq={p.n_freq!r} must be a positive integer or None")


def mean_speed_profile(z: ArrayLike, params: WindParams) -> np.ndarray:
    """Mean wind speed at height ``z``.

    Parameters
    ----------
    z : array [m]
        Heights above ground, > 0 (> ``z0`` for the log law).
    params : WindParams
        Profile parameters.

    Returns
    -------
    array [m/s]
        Mean speed, same shape as ``z``.
    """
    zz = np.asarray(z, dtype=float)
    p = params
    if p.profile == "power":
        return p.mean_speed * (zz / p.reference_height) ** p.alpha
    return p.mean_speed * np.log(zz / p.z0) / np.log(p.reference_height / p.z0)


def friction_velocity(params: WindParams) -> float:
    """Friction (shear) velocity ``u*`` of the wind field.

    Parameters
    ----------
    params : WindParams
        ``friction_velocity`` if set; else from ``turbulence_intensity``
        (``u* = I U_ref / sqrt(6)``, since both spectra integrate to
        ``6 u*^2``); else from the log law (``u* = 0.4 U_ref / ln(z_ref / z0)``).

    Returns
    -------
    float [m/s]
    """
    p = params
    if p.friction_velocity is not None:
        return float(p.friction_velocity)
    if p.turbulence_intensity is not None:
        return float(p.turbulence_intensity * p.mean_speed / np.sqrt(6.0))
    return float(VON_KARMAN * p.mean_speed / np.log(p.reference_height / p.z0))


def target_psd(n: ArrayLike, z: ArrayLike, params: WindParams) -> np.ndarray:
    """One-sided auto-spectrum of the along-wind fluctuation.

    Kaimal: ``n S / u*^2 = 200 f / (1 + 50 f)^(5/3)`` with ``f = n z / U(z)``
    (Kaimal et al. 1972, in the form of Simiu & Scanlan 1996).
    Davenport: ``n S / u*^2 = 4 x^2 / (1 + x^2)^(4/3)`` with
    ``x = 1200 n / U(10 m)`` (Davenport 1961).

    Parameters
    ----------
    n : array [Hz]
        Frequencies, >= 0 (broadcast against ``z``).
    z : array [m]
        Heights.
    params : WindParams
        Spectrum choice and wind parameters.

    Returns
    -------
    array [m^2/s^2/Hz]
        ``S(n, z)``; zero at ``n = 0`` for Davenport, finite for Kaimal.
    """
    nn, zz = np.broadcast_arrays(np.asarray(n, dtype=float), np.asarray(z, dtype=float))
    us2 = friction_velocity(params) ** 2
    if params.spectrum == "kaimal":
        U = mean_speed_profile(zz, params)
        # S = u*^2 200 (z/U) / (1 + 50 f)^(5/3): the n in f cancels, finite at n = 0
        f = nn * zz / U
        return us2 * 200.0 * (zz / U) / (1.0 + 50.0 * f) ** (5.0 / 3.0)
    U10 = float(mean_speed_profile(10.0, params))
    x = 1200.0 * nn / U10
    # S = u*^2 4 x^2 / (n (1 + x^2)^(4/3)) = u*^2 4 x (1200 / U10) / (1 + x^2)^(4/3)
    return us2 * 4.0 * x * (1200.0 / U10) / (1.0 + x**2) ** (4.0 / 3.0)


def target_coherence(
    n: ArrayLike, dz: ArrayLike, Ubar: ArrayLike, params: WindParams
) -> np.ndarray:
    """Root-coherence of the fluctuations at two heights (Davenport 1961).

    ``coh = exp(-Cz n |dz| / Ubar)``; the normalised cross-spectrum
    ``S_12 / sqrt(S_11 S_22)``, real (no phase).

    Parameters
    ----------
    n : array [Hz]
        Frequencies.
    dz : array [m]
        Vertical separations.
    Ubar : array [m/s]
        Mean of the two mean speeds.
    params : WindParams
        Gives ``cz``.

    Returns
    -------
    array [-]
        Coherence in (0, 1].
    """
    return np.exp(
        -params.cz * np.asarray(n, float) * np.abs(np.asarray(dz, float)) / np.asarray(Ubar, float)
    )


def tributary_areas(elevations: ArrayLike, width: float) -> np.ndarray:
    """Facade area of each floor: width times half the stories above and below.

    Parameters
    ----------
    elevations : array (nf,) [m]
        Floor heights above ground, increasing.
    width : float [m]
        Facade width normal to the load.

    Returns
    -------
    array (nf,) [m^2]
        The top floor takes half of the top story only; the first floor takes
        half of story 1 and half of story 2 (the lower half of story 1 goes to
        the ground).
    """
    z = np.asarray(elevations, dtype=float).ravel()
    if z.size == 0 or np.any(np.diff(z) <= 0) or z[0] <= 0:
        raise InputError("tributary_areas: elevations must be positive and increasing")
    if not width > 0:
        raise InputError(f"tributary_areas: width={width!r} must be positive [m]")
    edges = np.concatenate(([0.0], z))
    story = np.diff(edges)
    trib = 0.5 * story
    trib[:-1] += 0.5 * story[1:]
    return width * trib


def _fft_length(p: WindParams, nt: int) -> int:
    if p.n_freq is None:
        return int(2 ** int(np.ceil(np.log2(max(nt, 2)))))
    M = 2 * int(p.n_freq)
    if M < nt:
        raise InputError(
            f"WindParams {p.name!r}: n_freq={p.n_freq} gives a period of {M * p.dt:g} s, shorter "
            f"than duration={p.duration:g} s; use n_freq >= {int(np.ceil(nt / 2))} or None"
        )
    return M


def _factor(S: np.ndarray) -> np.ndarray:
    """Lower factor ``H`` with ``H H^T = S`` for a stack of symmetric PSD matrices."""
    try:
        return np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        pass
    # Nearly singular at low frequency (coherence -> 1 when floors are close):
    # fall back to a symmetric square root, which serves the same purpose here
    # because only H H^T enters the simulated cross-spectrum.
    w, V = np.linalg.eigh(S)
    return V * np.sqrt(np.clip(w, 0.0, None))[..., None, :]


def wind_floor_forces(
    heights: ArrayLike,
    tributary_areas: ArrayLike,
    params: WindParams | None = None,
    seed: int | None = None,
) -> WindLoad:
    """Simulate the wind at every floor and the resulting drag forces.

    Parameters
    ----------
    heights : array (nf,) [m]
        Floor heights above ground, positive and distinct (> ``z0`` for the
        log law).
    tributary_areas : array (nf,) [m^2]
        Facade area loaded at each floor (see :func:`tributary_areas`).
    params : WindParams, optional
        Wind and drag parameters; default ``WindParams()``.
    seed : int, optional
        Seed of ``np.random.default_rng``; the same seed gives the same series.

    Returns
    -------
    WindLoad
        Time, mean speeds, total speeds and forces, (nt, nf) each.

    Raises
    ------
    InputError
        Inconsistent heights or areas, impossible parameters.

    Notes
    -----
    With ``M`` the FFT length and ``df = 1 / (M dt)``, the fluctuation is

    ``u_j(t) = sum_m sum_l H_jm(n_l) sqrt(2 df) cos(2 pi (n_l + m df / N) t + phi_ml)``

    for floors ``j``, columns ``m = 1..N`` of the Cholesky factor ``H`` of the
    cross-spectral matrix ``S_jk = sqrt(S_j S_k) coh_jk``, frequencies
    ``n_l = l df`` (``l = 1..M/2 - 1``, up to the cutoff) and independent
    phases ``phi_ml`` uniform on [0, 2 pi). The expected variance is
    ``sum_l S_jj(n_l) df`` (the spectrum integrated up to the cutoff).
    """
    p = WindParams() if params is None else params
    _check_params(p)
    z = np.atleast_1d(np.asarray(heights, dtype=float))
    A = np.atleast_1d(np.asarray(tributary_areas, dtype=float))
    if z.ndim != 1 or z.size == 0:
        raise InputError("wind_floor_forces: heights must be a 1-D array of floor heights [m]")
    if A.shape != z.shape:
        raise InputError(
            f"wind_floor_forces: {A.size} tributary areas for {z.size} heights; give one per floor"
        )
    if not np.all(np.isfinite(z)) or np.any(z <= 0):
        raise InputError("wind_floor_forces: heights must be finite and > 0 m")
    if p.profile == "log" and np.any(z <= p.z0):
        raise InputError(f"wind_floor_forces: heights must exceed z0={p.z0} m for the log law")
    if np.unique(z).size != z.size:
        raise InputError("wind_floor_forces: two floors share a height; give distinct heights")
    if not np.all(np.isfinite(A)) or np.any(A < 0):
        raise InputError("wind_floor_forces: tributary areas must be finite and >= 0 m^2")

    nt = int(round(p.duration / p.dt)) + 1
    M = _fft_length(p, nt)
    df = 1.0 / (M * p.dt)
    cutoff = 0.5 / p.dt if p.cutoff_hz is None else p.cutoff_hz
    lines = np.arange(1, M // 2)  # no DC (zero mean), no Nyquist line
    lines = lines[lines * df <= cutoff * (1 + 1e-12)]
    freq = lines * df
    nz = z.size

    U = mean_speed_profile(z, p)
    S = target_psd(freq[:, None], z[None, :], p)  # (nf, nz)
    dz = z[:, None] - z[None, :]
    Ubar = 0.5 * (U[:, None] + U[None, :])
    coh = target_coherence(freq[:, None, None], dz[None], Ubar[None], p)
    root = np.sqrt(S)
    cross = root[:, :, None] * root[:, None, :] * coh  # (nf, nz, nz)
    H = _factor(cross) * np.sqrt(2.0 * df)

    rng = np.random.default_rng(seed)
    phases = rng.uniform(0.0, 2.0 * np.pi, size=(nz, freq.size))
    t = np.arange(nt) * p.dt
    u = np.zeros((nt, nz))
    spectrum = np.zeros((M, nz), dtype=complex)
    for m in range(nz):
        # column m of H for every floor, with its own phases, on the FFT grid
        spectrum[lines, :] = H[:, :, m] * np.exp(1j * phases[m])[:, None]
        series = M * np.fft.ifft(spectrum, axis=0)[:nt]
        shift = np.exp(2j * np.pi * ((m + 1) * df / nz) * t)
        u += (series * shift[:, None]).real

    V = U[None, :] + u
    force = 0.5 * p.air_density * p.drag_coefficient * A[None, :] * V * np.abs(V)
    return WindLoad(
        time=t,
        heights=z.copy(),
        mean_speed=U,
        velocity=V,
        force=force,
        tributary_areas=A.copy(),
        params=p,
        seed=seed,
    )


def spectrum_variance(z: ArrayLike, params: WindParams) -> np.ndarray:
    """Variance the simulation targets at height ``z``: the spectrum summed on its grid.

    Parameters
    ----------
    z : array [m]
        Heights.
    params : WindParams
        Parameters, including ``dt``, ``duration``, ``n_freq`` and ``cutoff_hz``
        which fix the frequency grid.

    Returns
    -------
    array [m^2/s^2]
        ``sum_l S(n_l, z) df`` over the simulated lines. Tends to ``6 u*^2``
        as the grid extends to zero and infinite frequency.
    """
    p = params
    _check_params(p)
    nt = int(round(p.duration / p.dt)) + 1
    M = _fft_length(p, nt)
    df = 1.0 / (M * p.dt)
    cutoff = 0.5 / p.dt if p.cutoff_hz is None else p.cutoff_hz
    lines = np.arange(1, M // 2)
    freq = lines[lines * df <= cutoff * (1 + 1e-12)] * df
    zz = np.asarray(z, dtype=float)
    return np.sum(target_psd(freq[(...,) + (None,) * zz.ndim], zz, p), axis=0) * df


# --- presets ---------------------------------------------------------------------------------

#: ASCE 7-16 Table 26.11-1 mean-hourly profile constants: (1/alpha_bar, b_bar, c) per exposure
_ASCE7_EXPOSURE = {"B": (4.0, 0.45, 0.30), "C": (6.5, 0.65, 0.20), "D": (9.0, 0.80, 0.15)}

_MPH = 0.44704  # [m/s] per mph (exact)


def boston_tall(**changes: object) -> WindParams:
    """Wind at the Boston, MA tall building (top story at 170 m) [OURS].

    Representative values chosen by this project, not the thesis's (its
    Table 4.5 is not available):

    * basic wind speed ``V = 128 mph`` (57.2 m/s; 3-s gust at 10 m, exposure
      C), our reading of the ASCE 7-16 Risk Category II map (Fig. 26.5-1B) for
      Boston; check a real design with the ASCE 7 Hazard Tool;
    * urban exposure B; mean-hourly speed of ASCE 7-16 Sec. 26.11.5
      ``Vbar_z = b_bar (z / 33 ft)^alpha_bar V`` with ``alpha_bar = 1/4.0``,
      ``b_bar = 0.45`` (Table 26.11-1), so ``U(10.06 m) = 25.7 m/s`` and
      ``U(170 m) = 52 m/s``; a 10-min mean is a few percent higher than the
      hourly one and is ignored here;
    * turbulence intensity at 33 ft ``c = 0.30`` (Table 26.11-1, exposure B);
    * Kaimal spectrum, ``Cz = 10``, ``Cd = 1.3``, air 1.225 kg/m^3.

    Parameters
    ----------
    **changes
        Fields of :class:`WindParams` to override (e.g. ``duration=60``).

    Returns
    -------
    WindParams
    """
    inv_alpha, b_bar, c = _ASCE7_EXPOSURE["B"]
    V = 128.0 * _MPH
    base = WindParams(
        mean_speed=b_bar * V,
        reference_height=33.0 * FOOT,
        profile="power",
        alpha=1.0 / inv_alpha,
        spectrum="kaimal",
        turbulence_intensity=c,
        name="boston_tall",
        source=(
            "[OURS] V = 128 mph (our reading of ASCE 7-16 Fig. 26.5-1B, Boston), exposure B, "
            "mean-hourly profile and intensity from ASCE 7-16 Table 26.11-1"
        ),
    )
    return replace(base, **changes)  # type: ignore[arg-type]


def shizuoka_short(**changes: object) -> WindParams:
    """Wind at the Shizuoka City short building (top story at 40 m) [OURS].

    Representative values chosen by this project, not the thesis's:

    * basic wind speed ``U0 = 34 m/s`` (10-min mean at 10 m over open
      terrain), a mid-range value of the Japanese basic wind speeds (30-46 m/s,
      MLIT Notification 1454 of 2000, as used by AIJ 2004); not checked against
      the municipal table for Shizuoka;
    * terrain category III (suburban): AIJ (2004) profile
      ``U(z) = 1.7 (z / Z_G)^alpha U0`` with ``alpha = 0.20``, ``Z_G = 450 m``,
      written as a power law referenced to the top story at 40 m
      (``U(40 m) = 35.6 m/s``);
    * turbulence intensity ``I(z) = 0.1 (z / Z_G)^(-alpha - 0.05)`` (AIJ 2004)
      at 40 m, 0.18;
    * Kaimal spectrum, ``Cz = 10``, ``Cd = 1.3``, air 1.225 kg/m^3.

    Parameters
    ----------
    **changes
        Fields of :class:`WindParams` to override.

    Returns
    -------
    WindParams
    """
    U0, alpha, ZG, z_ref = 34.0, 0.20, 450.0, 40.0
    base = WindParams(
        mean_speed=1.7 * (z_ref / ZG) ** alpha * U0,
        reference_height=z_ref,
        profile="power",
        alpha=alpha,
        spectrum="kaimal",
        turbulence_intensity=0.1 * (z_ref / ZG) ** (-alpha - 0.05),
        name="shizuoka_short",
        source=(
            "[OURS] U0 = 34 m/s (mid-range Japanese basic wind speed), AIJ 2004 terrain "
            "category III profile and turbulence intensity"
        ),
    )
    return replace(base, **changes)  # type: ignore[arg-type]
