"""Linear shear buildings: mass, stiffness and damping matrices, modal analysis.

A building is kept numeric: the mass, damping and stiffness matrices ``M``,
``C``, ``K`` of the lateral degrees of freedom (one per floor, floor 1 first,
the roof last). The equation of motion [STD] is

    M xdd + C xd + K x = -M iota ag + Fw + Fb + Lambda f

where ``x`` [m] are the floor displacements relative to the ground and
``iota`` is a vector of ones. The simulation engine builds its state space
from ``M``, ``C`` and ``K``; damper forces enter through
:meth:`mfdopt.models.layout.Layout.location_matrix`.

Numbering convention: story ``i`` (1-based) lies between floor ``i - 1`` and
floor ``i``; floor 0 is the ground. ``stiffnesses[i - 1]`` and
``heights[i - 1]`` belong to story ``i``; ``masses[i - 1]`` to floor ``i``.

Two constructors:

* :func:`shear_building` from story masses, stiffnesses and heights, with a
  tridiagonal ``K`` and a damping model (Rayleigh or modal);
* :func:`building_from_matrices` from full ``M``, ``K`` (and optionally ``C``)
  matrices, e.g. exported from a finite-element model or taken from a paper.

All functions raise :class:`mfdopt.errors.InputError` with a one-line
message for bad input.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mfdopt.errors import InputError, InputTypeError
from mfdopt.models.layout import Layout
from mfdopt.models.site import Site

__all__ = [
    "MAX_STORIES",
    "Damping",
    "GivenDamping",
    "ModalDamping",
    "Modal",
    "RayleighDamping",
    "Building",
    "building_from_matrices",
    "damping_matrix",
    "equivalent_story_stiffnesses",
    "modal_analysis",
    "rayleigh_coefficients",
    "scale_to_period",
    "shear_building",
    "shear_stiffness_matrix",
]

#: relative tolerance of the symmetry check on user matrices; FE exports
#: written with ~10 significant digits pass, genuinely unsymmetric ones fail.
SYMMETRY_RTOL = 1e-8

#: most stories (degrees of freedom) a building may have. The tallest buildings
#: have about 160 stories, and a shear model refined to sub-stories stays in the
#: hundreds; 2,000 keeps the dense n x n matrices the engine uses at 32 MB each
#: and a model load at a few seconds (the modes of a shear building come from a
#: tridiagonal solve, :func:`_eig`).
MAX_STORIES = 2000

# Physical ranges of story data [SI], checked by the readers
# (:mod:`mfdopt.models.building_io`). A value outside is a wrong unit or a
# damaged file, never a building, and would overflow the modal analysis.
#: floor mass [kg]: a 1 kg laboratory model floor up to 1e9 kg (a 1e6 m^2 floor
#: plate at 1 t/m^2, far beyond any real floor)
MASS_RANGE = (1.0, 1e9)
#: story stiffness [N/m]: a soft laboratory model story (1 N/m) up to 1e13 N/m,
#: orders of magnitude stiffer than a core-wall story (~1e10 N/m)
STIFFNESS_RANGE = (1.0, 1e13)
#: relative stiffness profile [-] (only the ratio of stories matters)
PROFILE_RANGE = (1e-6, 1e6)
#: story height [m]: a 1 cm model story up to a 1 km story
HEIGHT_RANGE = (0.01, 1000.0)
#: fundamental period [s]: 1 ms (a rigid lab model) to 100 s (a period no
#: building has; the tallest are near 10 s)
PERIOD_RANGE = (1e-3, 100.0)
#: largest magnitude of an entry of a user M [kg], K [N/m] and C [N s/m]; K
#: entries are sums of two story stiffnesses
MATRIX_LIMITS = {
    "M": (MASS_RANGE[1], "kg"),
    "K": (2.0 * STIFFNESS_RANGE[1], "N/m"),
    "C": (1e12, "N s/m"),
}


# --------------------------------------------------------------------------
# damping descriptions (plain data)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class RayleighDamping:
    """Rayleigh damping ``C = a0 M + a1 K`` with one ratio on two anchor modes.

    Parameters
    ----------
    ratio : float [-]
        Damping ratio given to both anchor modes, in (0, 1).
    modes : tuple of two int
        1-based numbers of the two anchor modes, distinct, each <= n stories.
    """

    ratio: float = 0.02
    modes: tuple[int, int] = (1, 2)

    kind = "rayleigh"

    def __post_init__(self) -> None:
        object.__setattr__(self, "modes", tuple(self.modes))


@dataclass(frozen=True)
class ModalDamping:
    """Classical damping with a prescribed ratio for every mode.

    ``C = M Phi diag(2 zeta_j omega_j) Phi^T M`` with mass-normalised mode
    shapes ``Phi`` [STD, Chopra, Dynamics of Structures, sec. 11.5].

    Parameters
    ----------
    ratios : tuple of float [-]
        One ratio (used for every mode) or one per mode, each in (0, 1).
    """

    ratios: tuple[float, ...] = (0.02,)

    kind = "modal"

    def __post_init__(self) -> None:
        # accept any sequence; store a tuple so the description stays immutable
        object.__setattr__(self, "ratios", tuple(np.atleast_1d(self.ratios).tolist()))


@dataclass(frozen=True)
class GivenDamping:
    """Damping matrix given directly (e.g. published or identified).

    Parameters
    ----------
    source : str
        Where the matrix comes from (free text, shown in summaries).
    """

    source: str = "given matrix"

    kind = "matrix"


Damping = RayleighDamping | ModalDamping | GivenDamping


# --------------------------------------------------------------------------
# the building
# --------------------------------------------------------------------------


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)  # private copy
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Building:
    """A linear building with one lateral degree of freedom per floor.

    Build it with :func:`shear_building` or :func:`building_from_matrices`
    rather than directly; those validate the input. Arrays are read-only.

    Attributes
    ----------
    name : str
        Short identifier, e.g. ``"short"``.
    masses : ndarray (n,) [kg]
        Lumped floor masses, floor 1 first (row sums of ``M``).
    stiffnesses : ndarray (n,) [N/m]
        Story stiffnesses, story 1 (ground to floor 1) first. For a matrix
        building these are the equivalent story stiffnesses of
        :func:`equivalent_story_stiffnesses`.
    heights : ndarray (n,) [m]
        Story heights, story 1 first.
    M, K, C : ndarray (n, n) [kg], [N/m], [N s/m]
        Mass, stiffness and damping matrices.
    damping : RayleighDamping or ModalDamping or GivenDamping
        How ``C`` was obtained.
    provenance : str
        Where the numbers come from (sources, or "[OURS] representative ...").
    description : str
        Free text.
    source : str
        File the building was read from (``""`` if built in memory); errors
        downstream name it.
    site : Site or None
        Where it stands: what wind, blast and design-spectrum scaling need
        (:mod:`mfdopt.models.site`); None when its file has no ``[site]``.
    layout : Layout or None
        The damper layout of the building file (its ``[[damper]]`` tables),
        used by a run that names no other; None without one.

    Editing in memory: :meth:`replace` (any story property, the damping, the
    site or the texts; the matrices are rebuilt and checked) and
    :meth:`scaled` (stiffnesses or masses by a factor, in all or some stories).
    """

    name: str
    masses: np.ndarray
    stiffnesses: np.ndarray
    heights: np.ndarray
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    damping: Damping
    provenance: str = ""
    description: str = ""
    source: str = ""
    site: Site | None = None
    layout: Layout | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.site is not None and not isinstance(self.site, Site):
            raise InputTypeError(f"building {self.name!r}: site must be a Site or None, not "
                                 f"{type(self.site).__name__}")
        if self.layout is not None:
            if not isinstance(self.layout, Layout):
                raise InputTypeError(f"building {self.name!r}: layout must be a Layout or "
                                     f"None, not {type(self.layout).__name__}")
            self.layout.check(self.n_stories, where=f"building {self.name!r}")

    @property
    def from_matrices(self) -> bool:
        """True when the building was given by its matrices (not a shear chain of stories).

        Such a building's ``stiffnesses`` are equivalent story stiffnesses; its
        ``K`` need not be their tridiagonal matrix.
        """
        return not (np.allclose(self.M, np.diag(self.masses), rtol=0, atol=0)
                    and np.array_equal(self.K, shear_stiffness_matrix(self.stiffnesses)))

    def replace(self, **changes) -> Building:
        """A copy with some fields changed; the matrices are rebuilt from the story data.

        Parameters
        ----------
        **changes
            ``name``, ``description``, ``provenance``, ``site``, ``layout`` (kept as given),
            and for a building of stories ``masses`` [kg], ``stiffnesses``
            [N/m], ``heights`` [m] (arrays, story 1 first) and ``damping``
            (:class:`RayleighDamping` or :class:`ModalDamping`). A building
            given by matrices takes ``heights`` and ``damping`` only; scale its
            matrices with :meth:`scaled`.

        Returns
        -------
        Building
            ``source`` is cleared when the structure changed (it is no longer the file's).

        Raises
        ------
        TypeError
            An unknown field.
        ValueError
            A value the building readers would refuse (one line naming it).
        """
        from dataclasses import replace as _replace

        texts = {"name", "description", "provenance", "site", "layout"}
        story = {"masses", "stiffnesses", "heights", "damping"}
        bad = sorted(set(changes) - texts - story)
        if bad:
            raise InputTypeError(f"Building.replace: unknown field {bad[0]!r}; use one of "
                                 f"{', '.join(sorted(texts | story))}")
        if not set(changes) & story:
            return _replace(self, **changes)
        meta = {k: changes.get(k, getattr(self, k)) for k in ("provenance", "description")}
        name = changes.get("name", self.name)
        keep = {k: changes.get(k, getattr(self, k)) for k in ("site", "layout")}
        if self.from_matrices:
            if {"masses", "stiffnesses"} & set(changes):
                raise InputError(f"building {self.name!r} is given by its matrices: its story "
                                 "masses and stiffnesses are derived; use scaled(stiffness=..., "
                                 "mass=...) to scale M or K")
            damping = changes.get("damping", self.damping)
            C = self.C if isinstance(damping, GivenDamping) else None  # a given C is kept
            b = building_from_matrices(
                name, self.M, self.K, C, story_heights=changes.get("heights", self.heights),
                damping=damping, **meta)
        else:
            b = shear_building(name, changes.get("masses", self.masses),
                               changes.get("stiffnesses", self.stiffnesses),
                               changes.get("heights", self.heights),
                               changes.get("damping", self.damping), **meta)
        return _replace(b, **keep)

    def scaled(self, stiffness: float = 1.0, mass: float = 1.0,
               stories: Sequence[int] | None = None) -> Building:
        """A copy with story stiffnesses and/or floor masses multiplied by a factor.

        Parameters
        ----------
        stiffness : float [-]
            Factor on the story stiffnesses (``K`` of a matrix building).
        mass : float [-]
            Factor on the floor masses (``M`` of a matrix building).
        stories : sequence of int, optional
            1-based stories (floors, for the masses) to scale; default all. A
            building given by matrices is scaled as a whole only.

        Returns
        -------
        Building
            Rayleigh and modal damping are rebuilt on the new modes (same
            ratios); a given ``C`` is kept as it is.
        """
        for key, v in (("stiffness", stiffness), ("mass", mass)):
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating) \
                    or not (np.isfinite(v) and v > 0):
                raise InputError(f"Building.scaled: {key} = {v!r}: give a positive factor [-]")
        n = self.n_stories
        sel = np.ones(n, bool)
        if stories is not None:
            idx = list(stories)
            if not idx or any(isinstance(i, bool) or not isinstance(i, int | np.integer)
                              or not 1 <= i <= n for i in idx):
                raise InputError(f"Building.scaled: stories = {stories!r}: give story numbers "
                                 f"in 1..{n}")
            sel = np.zeros(n, bool)
            sel[np.asarray(idx, int) - 1] = True
        if self.from_matrices:
            if stories is not None:
                raise InputError(f"building {self.name!r} is given by its matrices: scale it as "
                                 "a whole (stories=None)")
            from dataclasses import replace as _replace

            C = self.C if isinstance(self.damping, GivenDamping) else None  # kept as given
            b = building_from_matrices(self.name, self.M * mass, self.K * stiffness, C,
                                       story_heights=self.heights, damping=self.damping,
                                       provenance=self.provenance,
                                       description=self.description)
            return _replace(b, site=self.site, layout=self.layout)
        return self.replace(stiffnesses=np.where(sel, self.stiffnesses * stiffness,
                                                 self.stiffnesses),
                            masses=np.where(sel, self.masses * mass, self.masses))

    @property
    def n_stories(self) -> int:
        """Number of stories (= floors = degrees of freedom)."""
        return int(self.masses.shape[0])

    @property
    def floor_elevations(self) -> np.ndarray:
        """Elevation of floors 1..n above the ground [m], shape (n,)."""
        return np.cumsum(self.heights)

    @property
    def total_mass(self) -> float:
        """Total lateral mass ``iota^T M iota`` [kg]."""
        return float(np.sum(self.masses))

    @property
    def height(self) -> float:
        """Elevation of the roof [m]."""
        return float(np.sum(self.heights))


# --------------------------------------------------------------------------
# modal analysis
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Modal:
    """Result of :func:`modal_analysis`; modes sorted by increasing frequency.

    Attributes
    ----------
    omegas : ndarray (n,) [rad/s]
        Undamped circular natural frequencies.
    frequencies_hz : ndarray (n,) [Hz]
        ``omegas / (2 pi)``.
    periods : ndarray (n,) [s]
        ``2 pi / omegas``.
    shapes : ndarray (n, n) [1/sqrt(kg)]
        Mode shapes as columns, mass-normalised (``Phi^T M Phi = I``), each
        with a positive roof component.
    participation_factors : ndarray (n,) [sqrt(kg)]
        ``Gamma_j = phi_j^T M iota`` (for mass-normalised shapes).
    effective_modal_mass : ndarray (n,) [kg]
        ``Gamma_j^2``; sums to the total mass.
    effective_mass_ratios : ndarray (n,) [-]
        Effective modal masses over the total mass.
    damping_ratios : ndarray (n,) [-]
        ``diag(Phi^T C Phi) / (2 omega)``; exact for classical damping, the
        diagonal approximation otherwise.
    """

    omegas: np.ndarray
    frequencies_hz: np.ndarray
    periods: np.ndarray
    shapes: np.ndarray
    participation_factors: np.ndarray
    effective_modal_mass: np.ndarray
    effective_mass_ratios: np.ndarray
    damping_ratios: np.ndarray


def _shear_form(M: np.ndarray, K: np.ndarray) -> bool:
    """True if ``M`` is diagonal and ``K`` tridiagonal (a shear building)."""
    n = M.shape[0]
    if n < 3:
        return False
    if np.count_nonzero(M) != np.count_nonzero(np.diag(M)):
        return False
    return not np.any(np.triu(K, 2)) and not np.any(np.tril(K, -2))


#: shear buildings up to this many stories are solved densely by numpy (all modes)
DENSE_EIG_MAX = 200


def _eig(
    M: np.ndarray, K: np.ndarray, modes: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised eigenproblem ``K phi = omega^2 M phi``, roof component > 0.

    A shear building (diagonal ``M``, tridiagonal ``K``) is solved as the
    symmetric tridiagonal problem of the mass-normalised stiffness
    ``M^-1/2 K M^-1/2`` (:func:`scipy.linalg.eigh_tridiagonal`), which takes
    O(n^2) instead of the O(n^3) of a dense solve; ``modes`` limits the solve
    to the lowest modes. Other matrices use the dense generalised solver.
    """
    n = M.shape[0]
    sub = None if modes is None or modes >= n else (0, int(modes) - 1)
    if _shear_form(M, K):
        r = 1.0 / np.sqrt(np.diag(M))
        d = np.diag(K) * r * r
        e = np.diag(K, 1) * r[:-1] * r[1:]
        if n <= DENSE_EIG_MAX:
            # a small symmetric solve needs no scipy (whose import costs a short run more
            # than the solve); every mode, then the ones asked for
            lam, v = np.linalg.eigh(np.diag(d) + np.diag(e, 1) + np.diag(e, -1))
            if sub is not None:
                lam, v = lam[: sub[1] + 1], v[:, : sub[1] + 1]
        else:
            import scipy.linalg

            if sub is None:
                lam, v = scipy.linalg.eigh_tridiagonal(d, e)
            else:
                lam, v = scipy.linalg.eigh_tridiagonal(d, e, select="i", select_range=sub)
        phi = v * r[:, np.newaxis]
    else:
        import scipy.linalg

        lam, phi = scipy.linalg.eigh(K, M, subset_by_index=sub)
    # eigh returns M-orthonormal vectors; fix the sign so shapes are reproducible
    signs = np.where(phi[-1, :] < 0.0, -1.0, 1.0)
    phi = phi * signs
    return np.sqrt(np.clip(lam, 0.0, None)), phi


def modal_analysis(b: Building) -> Modal:
    """Undamped modes of a building and the modal damping ratios.

    Parameters
    ----------
    b : Building
        The building.

    Returns
    -------
    Modal
        Frequencies [rad/s, Hz], periods [s], mass-normalised shapes,
        participation factors, effective modal masses [kg] and damping
        ratios [-] from ``b.C``.
    """
    omegas, phi = _eig(b.M, b.K)
    iota = np.ones(b.n_stories)
    gamma = phi.T @ b.M @ iota
    m_eff = gamma**2
    zeta = np.diag(phi.T @ b.C @ phi) / (2.0 * omegas)
    return Modal(
        omegas=_frozen(omegas),
        frequencies_hz=_frozen(omegas / (2.0 * np.pi)),
        periods=_frozen(2.0 * np.pi / omegas),
        shapes=_frozen(phi),
        participation_factors=_frozen(gamma),
        effective_modal_mass=_frozen(m_eff),
        effective_mass_ratios=_frozen(m_eff / b.total_mass),
        damping_ratios=_frozen(zeta),
    )


# --------------------------------------------------------------------------
# matrices
# --------------------------------------------------------------------------


def shear_stiffness_matrix(stiffnesses: Sequence[float] | np.ndarray) -> np.ndarray:
    """Tridiagonal stiffness matrix of a shear building.

    Parameters
    ----------
    stiffnesses : array (n,) [N/m]
        Story stiffnesses, story 1 first.

    Returns
    -------
    ndarray (n, n) [N/m]
        ``K[i, i] = k_i + k_{i+1}`` (``k_{n+1} = 0``),
        ``K[i, i+1] = K[i+1, i] = -k_{i+1}`` (0-based floor indices).
    """
    k = np.asarray(stiffnesses, dtype=float)
    n = k.size
    K = np.zeros((n, n))
    # assemble story by story: story i connects floors i-1 and i
    for i in range(n):
        K[i, i] += k[i]
        if i > 0:
            K[i - 1, i - 1] += k[i]
            K[i - 1, i] -= k[i]
            K[i, i - 1] -= k[i]
    return K


def equivalent_story_stiffnesses(K: np.ndarray) -> np.ndarray:
    """Story stiffnesses seen by a unit drift of one story.

    For story ``i`` the floors below stay fixed and floors ``i..n`` translate
    by 1 m; the story shear is then ``s_i^T K s_i`` with ``s_i`` the step
    vector (1 on floors ``i..n``). For a tridiagonal shear-building ``K`` this
    returns the story stiffnesses exactly.

    Parameters
    ----------
    K : ndarray (n, n) [N/m]
        Stiffness matrix.

    Returns
    -------
    ndarray (n,) [N/m]
    """
    n = K.shape[0]
    # suffix sums of the 2-D array: S[i, j] = sum_{a>=i, b>=j} K[a, b]
    S = np.flip(np.cumsum(np.cumsum(np.flip(K), axis=0), axis=1))
    return np.array([S[i, i] for i in range(n)])


def rayleigh_coefficients(
    omegas: np.ndarray, ratio: float, modes: tuple[int, int]
) -> tuple[float, float]:
    """Coefficients of ``C = a0 M + a1 K`` giving ``ratio`` on two modes.

    From ``zeta(omega) = a0 / (2 omega) + a1 omega / 2`` at the two anchor
    modes [STD, Chopra, Dynamics of Structures, sec. 11.4].

    Parameters
    ----------
    omegas : array (n,) [rad/s]
        Natural frequencies, ascending.
    ratio : float [-]
        Damping ratio of both anchor modes.
    modes : tuple of two int
        1-based anchor mode numbers.

    Returns
    -------
    a0 : float [1/s]
    a1 : float [s]
    """
    wi, wj = omegas[modes[0] - 1], omegas[modes[1] - 1]
    a0 = 2.0 * ratio * wi * wj / (wi + wj)
    a1 = 2.0 * ratio / (wi + wj)
    return float(a0), float(a1)


def _check_ratio(r: float, where: str, what: str) -> None:
    if not (np.isfinite(r) and 0.0 < r < 1.0):
        raise InputError(f"{where}: {what} = {r!r} is not in (0, 1); give e.g. 0.02 for 2%")


def _check_damping(damping: object, n: int, where: str) -> None:
    if isinstance(damping, RayleighDamping):
        _check_ratio(damping.ratio, where, "damping ratio")
        modes = tuple(damping.modes)
        if (
            len(modes) != 2
            or not all(isinstance(m, int | np.integer) and not isinstance(m, bool) for m in modes)
            or modes[0] == modes[1]
            or min(modes) < 1
            or max(modes) > n
        ):
            raise InputError(
                f"{where}: damping modes = {list(modes)!r} must be two different mode numbers "
                f"in 1..{n}; e.g. modes = [1, 2]"
                + ("; a 1-story building needs modal damping" if n == 1 else "")
            )
    elif isinstance(damping, ModalDamping):
        ratios = tuple(damping.ratios)
        if len(ratios) not in (1, n):
            raise InputError(
                f"{where}: damping ratios has {len(ratios)} values for {n} modes; "
                f"give 1 value (all modes) or {n}"
            )
        for j, r in enumerate(ratios, start=1):
            _check_ratio(r, where, f"damping ratio of mode {j}")
    elif isinstance(damping, GivenDamping):
        raise InputError(
            f"{where}: GivenDamping needs a damping matrix C; pass C= or use "
            "RayleighDamping/ModalDamping"
        )
    else:
        raise InputError(
            f"{where}: unknown damping {damping!r}; use RayleighDamping(ratio, modes) "
            "or ModalDamping(ratios)"
        )


def damping_matrix(M: np.ndarray, K: np.ndarray, damping: Damping) -> np.ndarray:
    """Damping matrix of a model from its description.

    Parameters
    ----------
    M : ndarray (n, n) [kg]
    K : ndarray (n, n) [N/m]
    damping : RayleighDamping or ModalDamping

    Returns
    -------
    ndarray (n, n) [N s/m]
        Symmetric classical damping matrix.
    """
    n = M.shape[0]
    _check_damping(damping, n, "damping")
    if isinstance(damping, RayleighDamping):
        # only the two anchor modes are needed
        omegas, _ = _eig(M, K, modes=max(damping.modes))
        a0, a1 = rayleigh_coefficients(omegas, damping.ratio, damping.modes)
        C = a0 * M + a1 * K
    else:
        omegas, phi = _eig(M, K)
        zeta = np.broadcast_to(np.asarray(damping.ratios, dtype=float), (n,))
        MP = M @ phi
        C = MP @ np.diag(2.0 * zeta * omegas) @ MP.T
    return 0.5 * (C + C.T)


# --------------------------------------------------------------------------
# constructors
# --------------------------------------------------------------------------


def _where(name: str, source: str | None) -> str:
    return source if source else f"building {name!r}"


def _vector(
    values: Sequence[float] | np.ndarray, key: str, unit: str, where: str, positive: bool = True
) -> np.ndarray:
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}: {key} must be a list of numbers [{unit}]") from None
    if a.ndim != 1 or a.size == 0:
        raise InputError(f"{where}: {key} must be a non-empty 1-D list of numbers [{unit}]")
    for i, v in enumerate(a.tolist(), start=1):
        if not np.isfinite(v) or (positive and v <= 0.0):
            raise InputError(
                f"{where}: story {i}: {key} = {v!r} is not a positive finite number; "
                f"give a value > 0 [{unit}]"
            )
    return a


def _check_size(n: int, where: str) -> None:
    if n > MAX_STORIES:
        raise InputError(
            f"{where}: {n} stories; at most {MAX_STORIES} are supported (MAX_STORIES: dense "
            "n x n matrices in the engine); model fewer, taller stories"
        )


def _check_lengths(where: str, **arrays: np.ndarray) -> int:
    sizes = {k: v.size for k, v in arrays.items()}
    if len(set(sizes.values())) > 1:
        detail = ", ".join(f"{v} {k}" for k, v in sizes.items())
        raise InputError(f"{where}: inconsistent story counts ({detail}); give one value per story")
    return next(iter(sizes.values()))


def shear_building(
    name: str,
    masses: Sequence[float] | np.ndarray,
    stiffnesses: Sequence[float] | np.ndarray,
    story_heights: Sequence[float] | np.ndarray,
    damping: Damping | None = None,
    *,
    provenance: str = "",
    description: str = "",
    source: str | None = None,
) -> Building:
    """Shear building from story properties.

    Parameters
    ----------
    name : str
        Identifier.
    masses : array (n,) [kg]
        Floor masses, floor 1 first; each > 0.
    stiffnesses : array (n,) [N/m]
        Story stiffnesses, story 1 first; each > 0.
    story_heights : array (n,) [m]
        Story heights, story 1 first; each > 0.
    damping : RayleighDamping or ModalDamping, optional
        Damping model; default ``RayleighDamping(ratio=0.02, modes=(1, 2))``
        (``ModalDamping((0.02,))`` for a single story).
    provenance, description : str
        Free text kept with the building.
    source : str, optional
        Prefix of error messages (e.g. the file the data came from).

    Returns
    -------
    Building

    Raises
    ------
    InputError
        Non-positive or non-finite values (naming the story), inconsistent
        lengths, a bad damping description.
    """
    where = _where(name, source)
    m = _vector(masses, "mass_kg", "kg", where)
    k = _vector(stiffnesses, "stiffness_N_m", "N/m", where)
    h = _vector(story_heights, "height_m", "m", where)
    n = _check_lengths(where, masses=m, stiffnesses=k, heights=h)
    _check_size(n, where)
    if damping is None:
        damping = RayleighDamping() if n > 1 else ModalDamping((0.02,))
    _check_damping(damping, n, where)
    M = np.diag(m)
    K = shear_stiffness_matrix(k)
    C = damping_matrix(M, K, damping)
    return Building(
        name=name,
        masses=_frozen(m),
        stiffnesses=_frozen(k),
        heights=_frozen(h),
        M=_frozen(M),
        K=_frozen(K),
        C=_frozen(C),
        damping=damping,
        provenance=provenance,
        description=description,
        source=source or "",
    )


def _matrix(A: object, key: str, unit: str, where: str, n: int | None) -> np.ndarray:
    try:
        a = np.asarray(A, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{where}: matrix {key} must be a square array of numbers [{unit}]"
        ) from None
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
        raise InputError(
            f"{where}: matrix {key} has shape {a.shape}; it must be square (n x n) [{unit}]"
        )
    if n is not None and a.shape[0] != n:
        raise InputError(
            f"{where}: matrix {key} is {a.shape[0]} x {a.shape[1]} but M is {n} x {n}; "
            "give matrices of the same size"
        )
    if not np.all(np.isfinite(a)):
        i, j = np.argwhere(~np.isfinite(a))[0]
        raise InputError(
            f"{where}: matrix {key} entry ({i + 1}, {j + 1}) is not finite; give a number"
        )
    scale = float(np.max(np.abs(a))) or 1.0
    asym = np.abs(a - a.T)
    if np.max(asym) > SYMMETRY_RTOL * scale:
        i, j = np.unravel_index(np.argmax(asym), a.shape)
        raise InputError(
            f"{where}: matrix {key} is not symmetric: entry ({i + 1}, {j + 1}) = {a[i, j]:.6g} "
            f"but ({j + 1}, {i + 1}) = {a[j, i]:.6g}; export the symmetric matrix"
        )
    return 0.5 * (a + a.T)


def _check_definite(a: np.ndarray, key: str, what: str, where: str, semi: bool) -> None:
    ev = np.linalg.eigvalsh(a)
    scale = float(np.max(np.abs(ev))) or 1.0
    tol = -1e-12 * scale if semi else 1e-12 * scale
    if ev[0] < tol or (not semi and ev[0] <= 0.0):
        kind = "positive semi-definite" if semi else "positive definite"
        raise InputError(
            f"{where}: matrix {key} is not {kind} (smallest eigenvalue {ev[0]:.4g}); "
            f"check the {what} (units, signs, missing supports)"
        )


def building_from_matrices(
    name: str,
    M: np.ndarray | Sequence[Sequence[float]],
    K: np.ndarray | Sequence[Sequence[float]],
    C: np.ndarray | Sequence[Sequence[float]] | None = None,
    story_heights: Sequence[float] | np.ndarray | None = None,
    damping: Damping | None = None,
    *,
    provenance: str = "",
    description: str = "",
    source: str | None = None,
) -> Building:
    """Building from full mass and stiffness (and damping) matrices.

    Parameters
    ----------
    name : str
        Identifier.
    M : array (n, n) [kg]
        Mass matrix; symmetric, positive definite (lumped or consistent).
    K : array (n, n) [N/m]
        Stiffness matrix of the floor lateral displacements relative to the
        ground; symmetric, positive definite (possibly full, e.g. condensed
        from an FE model).
    C : array (n, n) [N s/m], optional
        Damping matrix; symmetric, positive semi-definite. If given,
        ``damping`` must be None or :class:`GivenDamping`.
    story_heights : array (n,) [m]
        Story heights, story 1 first; required.
    damping : RayleighDamping or ModalDamping or GivenDamping, optional
        Used when ``C`` is None; default ``RayleighDamping(0.02, (1, 2))``.
    provenance, description : str
        Free text kept with the building.
    source : str, optional
        Prefix of error messages (e.g. the file the data came from).

    Returns
    -------
    Building
        ``masses`` are the row sums of ``M`` and ``stiffnesses`` the
        equivalent story stiffnesses (:func:`equivalent_story_stiffnesses`).

    Raises
    ------
    InputError
        Non-square, mismatched, unsymmetric or non-definite matrices,
        missing story heights, a bad damping description.
    """
    where = _where(name, source)
    Mm = _matrix(M, "M", "kg", where, None)
    n = Mm.shape[0]
    _check_size(n, where)
    Km = _matrix(K, "K", "N/m", where, n)
    _check_definite(Mm, "M", "masses", where, semi=False)
    _check_definite(Km, "K", "stiffnesses", where, semi=False)
    if story_heights is None:
        raise InputError(f"{where}: story heights missing; give story_heights_m with {n} values")
    h = _vector(story_heights, "height_m", "m", where)
    if h.size != n:
        raise InputError(
            f"{where}: inconsistent story counts ({h.size} story heights for {n} x {n} "
            "matrices); give one height per story"
        )
    if C is not None:
        if damping is not None and not isinstance(damping, GivenDamping):
            raise InputError(
                f"{where}: both a damping matrix C and a damping model were given; keep one"
            )
        Cm = _matrix(C, "C", "N s/m", where, n)
        _check_definite(Cm, "C", "damping coefficients", where, semi=True)
        damping = damping if damping is not None else GivenDamping()
    else:
        if damping is None:
            damping = RayleighDamping() if n > 1 else ModalDamping((0.02,))
        _check_damping(damping, n, where)
        Cm = damping_matrix(Mm, Km, damping)
    masses = Mm @ np.ones(n)
    if np.any(masses <= 0.0):
        i = int(np.argmax(masses <= 0.0)) + 1
        raise InputError(
            f"{where}: floor {i}: row sum of M is {masses[i - 1]:.4g} kg, not positive; "
            "check the mass matrix"
        )
    return Building(
        name=name,
        masses=_frozen(masses),
        stiffnesses=_frozen(equivalent_story_stiffnesses(Km)),
        heights=_frozen(h),
        M=_frozen(Mm),
        K=_frozen(Km),
        C=_frozen(Cm),
        damping=damping,
        provenance=provenance,
        description=description,
        source=source or "",
    )


def scale_to_period(
    masses: Sequence[float] | np.ndarray,
    stiffness_profile: Sequence[float] | np.ndarray,
    target_T1: float,
) -> np.ndarray:
    """Scale story stiffnesses uniformly so the fundamental period is ``target_T1``.

    Scaling every stiffness by ``s`` scales every ``omega`` by ``sqrt(s)``,
    so ``s = (T1_profile / target_T1)^2`` is exact in one step.

    Parameters
    ----------
    masses : array (n,) [kg]
        Floor masses, floor 1 first.
    stiffness_profile : array (n,) [N/m or any unit]
        Story stiffnesses up to a common factor (only the shape matters).
    target_T1 : float [s]
        Wanted fundamental period, > 0.

    Returns
    -------
    ndarray (n,) [N/m]
        Story stiffnesses whose shear building has ``T1 = target_T1`` (with
        ``masses`` in kg).
    """
    where = "scale_to_period"
    m = _vector(masses, "mass_kg", "kg", where)
    p = _vector(stiffness_profile, "stiffness_profile", "-", where)
    _check_lengths(where, masses=m, stiffnesses=p)
    if not (np.isfinite(target_T1) and target_T1 > 0.0):
        raise InputError(f"{where}: target_T1 = {target_T1!r} s must be > 0; give the period [s]")
    if m.size > MAX_STORIES:
        raise InputError(f"{where}: {m.size} stories; at most {MAX_STORIES} are supported")
    omegas, _ = _eig(np.diag(m), shear_stiffness_matrix(p), modes=1)
    T1 = 2.0 * np.pi / omegas[0]
    return p * (T1 / target_T1) ** 2
