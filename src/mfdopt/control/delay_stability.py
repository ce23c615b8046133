"""Stability of linear delayed feedback: rightmost roots of the characteristic quasi-polynomial.

A multi-delay controller feeds back ``u = sum_i g_i x(t - i tau) + h_i xd(t - i tau)``
(``i = 0 .. d-1``). On a linear plant ``z' = A0 z + sum_k A_k z(t - tau_k)`` the
characteristic equation is ``det(s I - A0 - sum_k A_k exp(-s tau_k)) = 0``; for
an SDOF ``m x'' + c x' + k x = u`` it is the quasi-polynomial
``m s^2 + c s + k - sum_i (g_i + h_i s) exp(-i tau s) = 0``.

Rightmost roots are computed by the spectral discretisation of the
infinitesimal generator (Breda, Maset and Vermiglio, SIAM J. Sci. Comput. 27,
2005; the method of their TRACE-DDE / eigTMNpw codes): the state (the solution
segment on ``[-tau_max, 0]``) is collocated at ``N + 1`` Chebyshev extremal
points, the generator becomes a matrix whose rightmost eigenvalues converge
spectrally to the rightmost characteristic roots. The delayed terms read the
past only through ``w = Q z`` (``Q`` spans the rows of the delayed matrices,
:func:`history_basis`; for feedback of ``q`` measured channels, rank ``q``),
so only the history of ``w`` is collocated: the matrix has size ``n + N q``
instead of ``(N + 1) n`` (26 instead of 50 for displacement feedback on an
SDOF at ``N = 24``; 32 instead of 200 for one device on a 4-mode plant). Each
eigenvalue is then refined by Newton's method on ``det Delta(s)`` (step
``1 / trace(Delta^{-1} Delta')``), so the returned roots solve the exact
characteristic equation to ``|det|`` round-off. Only retarded systems (no delayed
highest derivative) are handled, which covers displacement and velocity
feedback on a mass.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from mfdopt.errors import InputError

__all__ = [
    "DelaySystem",
    "StabilityResult",
    "characteristic_matrix",
    "delay_stability",
    "generator_eigenvalues",
    "generator_matrix",
    "history_basis",
    "refine_eigenvalues",
    "modal_truncation",
    "refine_root",
    "rightmost_eigenvalues",
    "sdof_delay_system",
    "state_feedback_delay_system",
]


@dataclass(frozen=True)
class DelaySystem:
    """Linear retarded system ``z' = A0 z + sum_k A_k z(t - tau_k)``.

    Attributes
    ----------
    A0 : ndarray (n, n) [1/s]
    A : tuple of ndarray (n, n) [1/s]
        Delayed matrices, one per delay.
    delays : tuple of float [s]
        ``tau_k > 0``.
    """

    A0: np.ndarray
    A: tuple = field(default_factory=tuple)
    delays: tuple = field(default_factory=tuple)

    def __post_init__(self) -> None:
        a0 = np.atleast_2d(np.asarray(self.A0, dtype=float))
        n = a0.shape[0]
        if a0.shape != (n, n) or not np.all(np.isfinite(a0)):
            raise InputError(f"DelaySystem: A0 must be a finite square matrix, got {a0.shape}")
        mats = tuple(np.atleast_2d(np.asarray(m, dtype=float)) for m in self.A)
        taus = tuple(float(t) for t in self.delays)
        if len(mats) != len(taus):
            raise InputError(f"DelaySystem: {len(mats)} delayed matrices for {len(taus)} delays")
        for m, t in zip(mats, taus, strict=True):
            if m.shape != (n, n) or not np.all(np.isfinite(m)):
                raise InputError(
                    f"DelaySystem: delayed matrix of shape {m.shape}, expected {(n, n)}"
                )
            if not t > 0:
                raise InputError(f"DelaySystem: delay {t!r} [s] must be > 0")
        object.__setattr__(self, "A0", a0)
        object.__setattr__(self, "A", mats)
        object.__setattr__(self, "delays", taus)

    @property
    def n(self) -> int:
        """State size."""
        return int(self.A0.shape[0])

    @property
    def tau_max(self) -> float:
        """Largest delay [s] (0 without delays)."""
        return max(self.delays, default=0.0)


def characteristic_matrix(system: DelaySystem, s: complex) -> tuple[np.ndarray, np.ndarray]:
    """``Delta(s) = s I - A0 - sum A_k e^{-s tau_k}`` and its derivative in ``s``."""
    n = system.n
    d = s * np.eye(n, dtype=complex) - system.A0
    dd = np.eye(n, dtype=complex)
    for m, t in zip(system.A, system.delays, strict=True):
        e = np.exp(-s * t)
        d = d - m * e
        dd = dd + m * (t * e)
    return d, dd


def refine_root(system: DelaySystem, s0: complex, tol: float = 1e-12, max_iter: int = 30):
    """Newton's method on ``det Delta(s)`` from ``s0``.

    Returns
    -------
    s : complex
        The refined root.
    converged : bool
        True when the last step was below ``tol * max(1, |s|)``.
    """
    s = complex(s0)
    for _ in range(max_iter):
        d, dd = characteristic_matrix(system, s)
        try:
            tr = np.trace(np.linalg.solve(d, dd))
        except np.linalg.LinAlgError:
            return s, True  # Delta exactly singular: s is a root
        if tr == 0 or not np.isfinite(tr):
            return s, False
        step = 1.0 / tr
        s -= step
        if abs(step) < tol * max(1.0, abs(s)):
            return s, True
    return s, False


@lru_cache(maxsize=16)
def _cheb(N: int) -> tuple[np.ndarray, np.ndarray]:
    # Chebyshev extremal points on [-1, 1] (x_0 = 1) and differentiation matrix (Trefethen)
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    X = np.tile(x, (N + 1, 1)).T
    dX = X - X.T
    D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    x.flags.writeable = False
    D.flags.writeable = False
    return x, D


@lru_cache(maxsize=256)
def _lagrange_weights(N: int, u: float) -> np.ndarray:
    """Barycentric weights interpolating at ``theta = -u r`` from the nodes of :func:`_cheb`.

    ``u = tau_k / tau_max`` in ``[0, 1]``: the weights depend on the ratio only
    (cached; ISDC's delays ``i tau`` give ``u = i / (d - 1)``).
    """
    x, _ = _cheb(N)
    nodes = 0.5 * (x - 1.0)
    w = (-1.0) ** np.arange(N + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    diff = -u - nodes
    hit = np.abs(diff) <= 1e-14
    if hit.any():
        row = np.zeros(N + 1)
        row[np.argmax(hit)] = 1.0
    else:
        r = w / diff
        row = r / r.sum()
    row.flags.writeable = False
    return row


def history_basis(system: DelaySystem) -> np.ndarray:
    """Orthonormal rows ``Q`` (q, n) spanning the rows of every delayed matrix.

    The delayed terms read the past state only through ``w = Q z``
    (``A_k = A_k Q^T Q``), so the generator needs the history of ``w`` alone.
    For displacement feedback of an SDOF, ``q = 1`` of ``n = 2``; for ``p``
    devices on a modal plant, ``q <= p``. Rank by the singular values of the
    stacked delayed matrices (relative tolerance ``max(shape) eps``).
    """
    n = system.n
    if not system.A:
        return np.eye(n)
    stacked = np.vstack(system.A)
    _, sv, vt = np.linalg.svd(stacked, full_matrices=False)
    q = int(np.sum(sv > max(stacked.shape) * np.finfo(float).eps * max(sv[0], 1e-300)))
    return np.eye(n) if q >= n else vt[: max(q, 1)]


def _generator(system: DelaySystem, N: int, basis: np.ndarray | None = None) -> np.ndarray:
    """Collocated generator on ``(z, w(theta_1), .., w(theta_N))``, ``w = Q z``.

    Unknowns: the present state ``z`` (n) and the history of ``w = Q z`` at the
    Chebyshev nodes ``theta_1 .. theta_N`` of ``[-tau_max, 0]`` (``w(theta_0 = 0) = Q z``);
    size ``n + N q``. With ``Q = I`` it is the matrix of Breda, Maset and
    Vermiglio (size ``(N + 1) n``); a smaller ``q`` gives the same discretisation
    of the same characteristic equation on fewer unknowns.
    """
    n, r = system.n, system.tau_max
    Q = np.eye(n) if basis is None else np.asarray(basis, dtype=float)
    q = Q.shape[0]
    _, D = _cheb(N)
    D = D * (2.0 / r)  # nodes theta = r (x - 1) / 2 on [-r, 0], theta_0 = 0
    G = np.empty((n + N * q, n + N * q))
    top_z = system.A0.copy()
    top_w = np.zeros((n, N * q))
    for m, t in zip(system.A, system.delays, strict=True):
        ell = _lagrange_weights(N, float(t / r))
        top_z += ell[0] * m
        # block j of the top row: ell[j] (A_k Q^T)
        top_w += (ell[1:, None, None] * (m @ Q.T)[None]).transpose(1, 0, 2).reshape(n, N * q)
    G[:n, :n] = top_z
    G[:n, n:] = top_w
    G[n:, :n] = (D[1:, :1, None] * Q[None]).reshape(N * q, n)
    if q == 1:
        G[n:, n:] = D[1:, 1:]
    else:
        G[n:, n:] = np.kron(D[1:, 1:], np.eye(q))
    return G


@dataclass
class StabilityResult:
    """Rightmost characteristic roots and the verdict.

    Attributes
    ----------
    roots : ndarray of complex [1/s]
        Refined roots, rightmost first (complex-conjugate pairs both listed).
    abscissa : float [1/s]
        Spectral abscissa, ``max Re(roots)``.
    stable : bool
        ``abscissa < -margin``.
    status : str
        ``"stable"``, ``"unstable"`` or ``"unconverged"``.
    message : str
    success : bool
        True when every reported root converged under Newton refinement.
    """

    roots: np.ndarray
    abscissa: float
    stable: bool
    status: str
    message: str
    success: bool


def delay_stability(
    system: DelaySystem,
    n_nodes: int = 40,
    n_roots: int = 12,
    margin: float = 0.0,
    rightmost_only: bool = False,
) -> StabilityResult:
    """Spectral abscissa of a delay system and its stability verdict.

    Parameters
    ----------
    system : DelaySystem
    n_nodes : int
        Chebyshev degree ``N`` of the generator discretisation (matrix size
        ``n + N q``, ``q`` the rank of the delayed terms, :func:`history_basis`);
        40 resolves the rightmost roots of the cases tested to the Newton tolerance.
    n_roots : int
        Rightmost eigenvalues of the discretised generator refined (those
        with ``Im >= 0``; their conjugates are added) and returned.
    margin : float [1/s]
        Required decay rate: stable when the abscissa is below ``-margin``.
    rightmost_only : bool
        Refine the eigenvalues (rightmost first, at most ``n_roots``) only
        until every eigenvalue not yet refined lies left of the rightmost
        refined root; ``roots`` then holds the refined ones only. The
        abscissa is the same as with the full refinement whenever the
        discretisation orders the roots correctly (the cheap check of ISDC;
        tests/test_delay_stability.py compares both).

    Returns
    -------
    StabilityResult
    """
    ev = generator_eigenvalues(system, n_nodes, n_roots)
    return refine_eigenvalues(system, ev, margin, rightmost_only)


def generator_eigenvalues(system: DelaySystem, n_nodes: int = 40, n_roots: int = 12) -> np.ndarray:
    """First half of :func:`delay_stability`: rightmost eigenvalues of the discretised generator.

    Parameters
    ----------
    system : DelaySystem
    n_nodes, n_roots : int
        As :func:`delay_stability`.

    Returns
    -------
    ndarray of complex [1/s]
        At most ``n_roots`` eigenvalues, rightmost first (those of ``A0`` when
        the system has no delay).
    """
    return rightmost_eigenvalues(generator_matrix(system, n_nodes), n_roots)


def generator_matrix(system: DelaySystem, n_nodes: int = 40) -> np.ndarray:
    """Discretised generator of ``system`` (``A0`` itself without delays).

    Size ``n + N q`` with ``N = n_nodes`` and ``q`` the rank of the delayed
    terms (:func:`history_basis`); see the module docstring.
    """
    if int(n_nodes) < 4:
        raise InputError(f"n_nodes = {n_nodes!r}: use at least 4 Chebyshev nodes")
    if system.tau_max == 0.0:
        return np.array(system.A0, dtype=float)
    return _generator(system, int(n_nodes), history_basis(system))


def rightmost_eigenvalues(G: np.ndarray, n_roots: int = 12) -> np.ndarray:
    """The ``n_roots`` eigenvalues of ``G`` with the largest real parts, rightmost first."""
    ev = np.linalg.eigvals(G)
    return ev[np.argsort(-ev.real)][: max(int(n_roots), 1)]


def refine_eigenvalues(
    system: DelaySystem, ev: np.ndarray, margin: float = 0.0, rightmost_only: bool = False
) -> StabilityResult:
    """Second half of :func:`delay_stability`: Newton refinement of ``ev`` and the verdict.

    Parameters
    ----------
    system : DelaySystem
    ev : array of complex [1/s]
        Output of :func:`generator_eigenvalues` (rightmost first).
    margin : float [1/s]
    rightmost_only : bool
        As :func:`delay_stability`.

    Returns
    -------
    StabilityResult
    """
    if system.tau_max == 0.0:
        roots, ok = np.asarray(ev, dtype=complex), True
    else:
        # real system: roots come in conjugate pairs; refine the upper half only
        up = [e for e in ev if e.imag >= -1e-9 * max(1.0, abs(e))]
        ref = []
        for e in up:
            if rightmost_only and ref and e.real < max(r.real for r, _ in ref):
                break
            ref.append(refine_root(system, e))
        ok = all(c for _, c in ref)
        # several eigenvalues may refine to the same root: keep distinct ones
        roots = []
        for r, _ in ref:
            r = complex(r.real, 0.0) if abs(r.imag) <= 1e-10 * max(1.0, abs(r)) else r
            for z in (r, r.conjugate()) if r.imag else (r,):
                if all(abs(z - q) > 1e-8 * max(1.0, abs(z)) for q in roots):
                    roots.append(z)
        roots = np.array(roots)
    roots = roots[np.argsort(-roots.real)]
    absc = float(roots.real.max())
    stable = absc < -float(margin)
    if not ok:
        status, msg = "unconverged", "Newton refinement did not converge for every root"
    else:
        status = "stable" if stable else "unstable"
        msg = f"spectral abscissa {absc:.6g} 1/s"
    return StabilityResult(roots, absc, stable, status, msg, ok)


def sdof_delay_system(
    m: float,
    c: float,
    k: float,
    tau: float,
    gains,
    velocity_gains=None,
) -> DelaySystem:
    """SDOF ``m x'' + c x' + k x = sum_i g_i x(t - i tau) + h_i x'(t - i tau)``.

    Parameters
    ----------
    m, c, k : float [kg, N s/m, N/m]
    tau : float [s]
        Delay step; term ``i`` is delayed by ``i tau`` (``i = 0`` is instantaneous).
    gains : array (d,) [N/m]
        Displacement gains ``g_i``.
    velocity_gains : array (d,) [N s/m], optional
        Velocity gains ``h_i``.

    Returns
    -------
    DelaySystem
        State ``[x, x']``.
    """
    if not (m > 0 and c >= 0 and k >= 0):
        raise InputError(f"SDOF: m = {m}, c = {c}, k = {k}; need m > 0, c >= 0, k >= 0")
    g = np.atleast_1d(np.asarray(gains, dtype=float))
    h = (
        np.zeros_like(g)
        if velocity_gains is None
        else np.atleast_1d(np.asarray(velocity_gains, float))
    )
    if h.shape != g.shape:
        raise InputError(f"SDOF: {g.size} displacement gains and {h.size} velocity gains")
    A = np.array([[0.0, 1.0], [-k / m, -c / m]])
    B = np.array([[0.0], [1.0 / m]])
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    K = [np.array([[gi, hi]]) for gi, hi in zip(g, h, strict=True)]
    return state_feedback_delay_system(A, B, C, K, tau)


def state_feedback_delay_system(A, B, C, K, tau: float) -> DelaySystem:
    """Plant ``z' = A z + B u``, ``y = C z``, with ``u = sum_i K_i y(t - i tau)``.

    Parameters
    ----------
    A : array (n, n), B : array (n, p), C : array (q, n)
        State space of the structure (e.g. the ``ControllerContext`` matrices
        with ``B @ Lam`` as input matrix of the device forces).
    K : sequence of array (p, q)
        Gain matrix of each delay step ``i = 0 .. d-1``.
    tau : float [s]
        Delay step.

    Returns
    -------
    DelaySystem
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float))
    C = np.atleast_2d(np.asarray(C, dtype=float))
    Ks = [np.atleast_2d(np.asarray(k, dtype=float)) for k in K]
    if not Ks:
        raise InputError("delayed feedback: give at least one gain matrix")
    for k in Ks:
        if k.shape != (B.shape[1], C.shape[0]):
            raise InputError(
                f"delayed feedback: gain of shape {k.shape}, expected {(B.shape[1], C.shape[0])}"
            )
    if len(Ks) > 1 and not tau > 0:
        raise InputError(f"delayed feedback: tau = {tau!r} [s] must be > 0")
    A0 = A + B @ Ks[0] @ C
    mats, taus = [], []
    for i, k in enumerate(Ks[1:], start=1):
        if np.any(k != 0):
            mats.append(B @ k @ C)
            taus.append(i * float(tau))
    return DelaySystem(A0, tuple(mats), tuple(taus))


def modal_truncation(A, B, C, n_modes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep the ``n_modes`` lowest-frequency vibration modes of ``z' = A z + B u``, ``y = C z``.

    The modes are the complex-conjugate eigenvalue pairs of ``A`` with the
    smallest ``|lambda|`` (real eigenvalues count as one mode each). For a pair
    with right eigenvector ``v`` and left row ``w`` (of ``V^{-1}``) the real
    coordinates are ``a = 2 Re(w z)``, ``b = -2 Im(w z)`` and ``z = Re(v) a + Im(v) b``,
    so the reduced system is ``(P A T, P B, C T)`` with ``P T = I``. Used to
    keep the stability check of a many-storey plant small: the delayed
    feedback of the modes left out is not checked.

    Parameters
    ----------
    A : array (n, n), B : array (n, p), C : array (q, n)
    n_modes : int

    Returns
    -------
    Ar, Br, Cr : ndarray
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    order = np.argsort(np.abs(lam), kind="stable")
    Ts, Ps, used, modes = [], [], set(), 0
    for k in order:
        if k in used or modes >= int(n_modes):
            continue
        used.add(k)
        if abs(lam[k].imag) <= 1e-12 * max(1.0, abs(lam[k])):
            Ts.append(V[:, [k]].real)
            Ps.append(W[[k], :].real)
        else:
            if lam[k].imag < 0:  # use the member with Im > 0; mark its partner
                j = int(np.argmin(np.abs(lam - lam[k].conjugate())))
                used.add(j)
                k = j
            else:
                used.add(int(np.argmin(np.abs(lam - lam[k].conjugate()))))
            Ts.append(np.column_stack([V[:, k].real, V[:, k].imag]))
            Ps.append(np.vstack([2 * W[k, :].real, -2 * W[k, :].imag]))
        modes += 1
    T = np.hstack(Ts)
    P = np.vstack(Ps)
    return P @ A @ T, P @ np.asarray(B, dtype=float), np.asarray(C, dtype=float) @ T
