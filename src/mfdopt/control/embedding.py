"""Delay-embedding parameters of a measured signal: delay by mutual information, dimension by FNN.

The Input Space Dependent Controller (ISDC) feeds back a delay vector
``[x(t), x(t - tau), ..., x(t - (d - 1) tau)]`` of one local measurement. Its
delay ``tau`` and dimension ``d`` are chosen from the data of a sliding
observation window by the two classical rules of delay embedding:

* **delay**: the first minimum of the time-delayed mutual information
  ``I(tau)`` between ``x(t)`` and ``x(t + tau)`` (Fraser and Swinney, Phys.
  Rev. A 33, 1986). Fraser and Swinney partition the plane adaptively; the
  default estimator here is the **Gaussian copula** (Ince et al., Hum. Brain
  Mapp. 38, 2017): the window is rank-transformed to normal scores ``z`` and
  ``I = -log(1 - r^2) / 2`` with ``r`` the correlation of ``z(t)`` and
  ``z(t + tau)``. It has no bins or neighbour count to tune, is invariant to
  any monotone sensor scaling, and all lags cost one FFT of the window.
  For a sinusoid its first minimum is exactly at ``T/4`` (the normal scores of
  ``sin`` and ``cos`` are uncorrelated by symmetry). An equiprobable-bin
  histogram estimate (``n_bins = clip(round(sqrt(N / 5)), 4, 32)``: 6 bins at
  200 samples, 14 at 1000) is available as ``estimator="histogram"``; on a
  narrow-band window its curve ripples with the bin grid, so its first
  minimum is not used by default. When the curve has no local minimum within
  ``max_lag`` the delay falls back to the first lag where ``I`` drops below
  ``I(0) / e`` (see :func:`first_minimum`).
* **dimension**: the false-nearest-neighbour (FNN) fraction of Kennel, Brown
  and Abarbanel (Phys. Rev. A 45, 1992). For each embedding point its nearest
  neighbour in dimension ``d`` (a :class:`scipy.spatial.cKDTree` query) is
  *false* when adding the coordinate ``x(t + d tau)`` separates them a lot:
  criterion 1, ``|x_{i+d tau} - x_{j+d tau}| / R_d > Rtol`` with
  ``Rtol = 15``; criterion 2, ``R_{d+1} / R_A > Atol`` with ``Atol = 2`` and
  ``R_A`` the standard deviation of the window (the values of Kennel et al.).
  Neighbours closer in time than a Theiler window (default ``tau`` samples)
  are skipped: on a finely sampled signal the nearest point in space is
  otherwise the next sample on the same trajectory, never false.
  The dimension is the first ``d`` whose FNN fraction is below
  ``threshold`` (default 0.01).

:func:`false_nearest_neighbours_steps` splits the FNN computation into bounded
pieces (one tree build, or one query of ``chunk`` points) with the same
result, so that ISDC can spread it over control periods. The cost of the MI
curve, of the FNN fractions and of ISDC's update pieces on a 200- and a
1000-sample window is measured by ``bench/controller_cost.py``.
"""

from __future__ import annotations

import math
from collections.abc import Generator
from dataclasses import dataclass

import numpy as np
from scipy.fft import next_fast_len
from scipy.spatial import cKDTree
from scipy.special import ndtri

from mfdopt.errors import InputError

__all__ = [
    "DelayEstimate",
    "default_bins",
    "delay_from_mutual_information",
    "embedding_dimension",
    "false_nearest_neighbours",
    "false_nearest_neighbours_steps",
    "first_minimum",
    "mutual_information",
]

#: Kennel et al. (1992) thresholds of the two FNN criteria
RTOL = 15.0
ATOL = 2.0


def _signal(x, name: str = "x", min_len: int = 8) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    if a.size < min_len:
        raise InputError(f"{name}: {a.size} samples; give at least {min_len}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: contains NaN or Inf; clean the window first")
    return a


def default_bins(n: int) -> int:
    """Equiprobable bins per axis for ``n`` samples: ``clip(round(sqrt(n / 5)), 4, 32)``."""
    return int(min(32, max(4, round(math.sqrt(n / 5.0)))))


def _equiprobable_bins(x: np.ndarray, n_bins: int) -> np.ndarray:
    # rank transform: ties broken by order, so every bin holds N / n_bins samples
    ranks = np.empty(x.size, dtype=np.int64)
    ranks[np.argsort(x, kind="stable")] = np.arange(x.size)
    return (ranks * n_bins) // x.size


def _normal_scores(x: np.ndarray) -> np.ndarray:
    ranks = np.empty(x.size)
    ranks[np.argsort(x, kind="stable")] = np.arange(1, x.size + 1)
    return ndtri(ranks / (x.size + 1.0))


def _lagged_correlation(z: np.ndarray, max_lag: int) -> np.ndarray:
    """Pearson correlation of ``z[:n-l]`` and ``z[l:]`` for ``l = 0 .. max_lag`` (one FFT)."""
    n = z.size
    # zero padding to n + max_lag: no circular wrap-around at lags 0 .. max_lag
    nfft = next_fast_len(n + max_lag, real=True)
    f = np.fft.rfft(z, nfft)
    sxy = np.fft.irfft(f.real * f.real + f.imag * f.imag, nfft)[: max_lag + 1]
    lags = np.arange(max_lag + 1)
    m = n - lags
    c1 = np.zeros(n + 1)
    c2 = np.zeros(n + 1)
    np.cumsum(z, out=c1[1:])
    np.cumsum(z * z, out=c2[1:])
    sa, sa2 = c1[m], c2[m]  # head z[:m]
    sb, sb2 = c1[n] - c1[lags], c2[n] - c2[lags]  # tail z[l:]
    cov = sxy - sa * sb / m
    va = sa2 - sa * sa / m
    vb = sb2 - sb * sb / m
    return cov / np.sqrt(np.maximum(va * vb, 1e-300))


def mutual_information(
    x, max_lag: int, n_bins: int | None = None, estimator: str = "copula"
) -> np.ndarray:
    """Time-delayed mutual information ``I(lag)`` for lags ``0 .. max_lag`` [nats].

    Parameters
    ----------
    x : array (N,)
        Signal samples, evenly spaced.
    max_lag : int
        Largest lag [samples], ``1 <= max_lag <= N / 2``.
    n_bins : int, optional
        Equiprobable bins per axis of the ``"histogram"`` estimator; default
        :func:`default_bins` of ``N``.
    estimator : {"copula", "histogram"}
        ``"copula"`` (default): Gaussian-copula estimate, ``-log(1 - r^2) / 2``
        with ``r`` the correlation of the normal scores (ranks mapped through
        the inverse normal CDF) of ``x(t)`` and ``x(t + lag)``; it is exact for
        a Gaussian copula and a lower bound otherwise, smooth in the lag and
        costs one FFT for all lags. ``"histogram"``: equiprobable-bin plug-in
        estimate; on a narrow-band window (a structure's response) its curve
        is rippled by the bin grid, so its first minimum is not reliable.

    Returns
    -------
    ndarray (max_lag + 1,) [nats]
        The copula estimate is capped at 10 nats at lag 0.
    """
    a = _signal(x)
    n = a.size
    max_lag = int(max_lag)
    if not 1 <= max_lag <= n // 2:
        raise InputError(f"max_lag = {max_lag}: must be within 1 .. {n // 2} for {n} samples")
    if estimator == "copula":
        r = _lagged_correlation(_normal_scores(a), max_lag)
        return -0.5 * np.log(np.maximum(1.0 - r * r, math.exp(-20.0)))
    if estimator != "histogram":
        raise InputError(f"MI estimator = {estimator!r}: use 'copula' or 'histogram'")
    nb = default_bins(n) if n_bins is None else int(n_bins)
    if nb < 2:
        raise InputError(f"n_bins = {n_bins!r}: must be >= 2")
    b = _equiprobable_bins(a, nb)
    mi = np.empty(max_lag + 1)
    for lag in range(max_lag + 1):
        lo, hi = b[: n - lag], b[lag:]
        m = lo.size
        joint = np.bincount(lo * nb + hi, minlength=nb * nb).astype(float)
        # marginals of the overlapping part (they differ from N/nb by at most lag)
        pa = np.bincount(lo, minlength=nb) / m
        pb = np.bincount(hi, minlength=nb) / m
        pj = joint / m
        nz = pj > 0
        outer = np.outer(pa, pb).ravel()
        mi[lag] = float(np.sum(pj[nz] * np.log(pj[nz] / outer[nz])))
    return mi


def first_minimum(values, smooth: int = 3) -> tuple[int, bool]:
    """Index of the first local minimum of a curve, after a moving average.

    Parameters
    ----------
    values : array (L,)
    smooth : int
        Width of the centred moving average applied first (1: none); it keeps
        estimator noise from making a false early minimum.

    Returns
    -------
    index : int
        First ``k >= 1`` with ``v[k] <= v[k-1]`` and ``v[k] < v[k+1]``; when
        there is none, the first ``k`` where ``v`` falls below ``v[0] / e``, and
        when it never does, the last index.
    clear : bool
        True when a local minimum was found.
    """
    v = np.asarray(values, dtype=float).ravel()
    if smooth > 1 and v.size > smooth:
        kern = np.ones(smooth) / smooth
        pad = smooth // 2
        vp = np.concatenate([np.full(pad, v[0]), v, np.full(pad, v[-1])])
        v = np.convolve(vp, kern, mode="valid")[: v.size]
    d = np.diff(v)
    idx = np.nonzero((d[:-1] <= 0) & (d[1:] > 0))[0]
    if idx.size:
        return int(idx[0] + 1), True
    below = np.nonzero(v < v[0] / math.e)[0]
    return (int(below[0]) if below.size else int(v.size - 1)), False


@dataclass(frozen=True)
class DelayEstimate:
    """Delay chosen from the mutual information of a window.

    Attributes
    ----------
    lag : int
        Delay [samples].
    clear : bool
        True when ``lag`` is a local minimum of ``I``; False when the fallback
        rule of :func:`first_minimum` chose it.
    mi : ndarray (max_lag + 1,) [nats]
        The mutual-information curve.
    """

    lag: int
    clear: bool
    mi: np.ndarray


def delay_from_mutual_information(
    x, max_lag: int, n_bins: int | None = None, smooth: int = 3, estimator: str = "copula"
) -> DelayEstimate:
    """Delay at the first minimum of the time-delayed mutual information.

    Parameters
    ----------
    x : array (N,)
    max_lag : int
        Largest lag searched [samples].
    n_bins : int, optional
        See :func:`mutual_information`.
    smooth : int
        See :func:`first_minimum`.
    estimator : {"copula", "histogram"}
        See :func:`mutual_information`.

    Returns
    -------
    DelayEstimate
    """
    mi = mutual_information(x, max_lag, n_bins, estimator)
    k, clear = first_minimum(mi, smooth)
    return DelayEstimate(lag=max(int(k), 1), clear=clear, mi=mi)


def false_nearest_neighbours(
    x,
    lag: int,
    d_max: int,
    rtol: float = RTOL,
    atol: float = ATOL,
    theiler: int | None = None,
    n_neighbours: int = 8,
    n_query: int | None = 256,
    dims=None,
) -> np.ndarray:
    """False-nearest-neighbour fraction for embedding dimensions ``1 .. d_max``.

    Parameters
    ----------
    x : array (N,)
    lag : int
        Embedding delay [samples], >= 1.
    d_max : int
        Largest dimension tested, >= 1; needs ``N > d_max * lag + 1``.
    rtol, atol : float
        Thresholds of the two Kennel criteria (defaults 15 and 2).
    theiler : int, optional
        Neighbours with ``|i - j| <= theiler`` are skipped [samples]; default ``lag``.
    n_neighbours : int
        Neighbours asked of the tree per point to find one outside the Theiler
        window; points with none are left out of the fraction.
    n_query : int, optional
        Points whose neighbour is tested, evenly spread over the window (the
        tree holds all points); None: every point. The fraction is then a
        sample mean over ``n_query`` points (standard error below 0.03).
    dims : iterable of int, optional
        Only these dimensions (within ``1 .. d_max``) are computed; the others
        are NaN. ISDC moves ``d`` one step at a time and needs only two.

    Returns
    -------
    ndarray (d_max,) [-]
        Fraction of false neighbours going from ``d`` to ``d + 1``, entry ``d - 1``.
    """
    steps = false_nearest_neighbours_steps(
        x, lag, d_max, rtol, atol, theiler, n_neighbours, n_query, dims, chunk=None
    )
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


def false_nearest_neighbours_steps(
    x,
    lag: int,
    d_max: int,
    rtol: float = RTOL,
    atol: float = ATOL,
    theiler: int | None = None,
    n_neighbours: int = 8,
    n_query: int | None = 256,
    dims=None,
    chunk: int | None = 64,
) -> Generator[None, None, np.ndarray]:
    """:func:`false_nearest_neighbours` as a generator of bounded pieces of work.

    It yields after building each dimension's :class:`~scipy.spatial.cKDTree`
    and after each query of ``chunk`` points, and returns the fractions
    (``StopIteration.value``). The pieces partition the same computation, so
    the result equals :func:`false_nearest_neighbours` exactly (which runs
    this generator with ``chunk=None``). ISDC runs one piece per control
    period (its anytime schedule). Parameters as
    :func:`false_nearest_neighbours`; the input is checked at the first step.

    Parameters
    ----------
    chunk : int, optional
        Query points per piece; None: all points of a dimension in one piece.
    """
    a = _signal(x)
    lag, d_max = int(lag), int(d_max)
    if lag < 1 or d_max < 1:
        raise InputError(f"lag = {lag}, d_max = {d_max}: both must be >= 1")
    n = a.size
    if n <= d_max * lag + 1:
        raise InputError(
            f"FNN: {n} samples are too few for d_max = {d_max} at lag {lag}; need more than "
            f"{d_max * lag + 1}"
        )
    if rtol <= 0 or atol <= 0:
        raise InputError(f"FNN: rtol = {rtol}, atol = {atol} must be > 0")
    if chunk is not None and int(chunk) < 1:
        raise InputError(f"FNN: chunk = {chunk!r} must be >= 1 query points")
    w = lag if theiler is None else int(theiler)
    ra = float(np.std(a))
    if ra == 0.0:
        return np.zeros(d_max)
    out = np.full(d_max, np.nan)
    todo = range(1, d_max + 1) if dims is None else sorted({int(d) for d in dims})
    for d in todo:
        if not 1 <= d <= d_max:
            raise InputError(f"FNN: dimension {d} outside 1 .. d_max = {d_max}")
        npts = n - d * lag  # points that also have the (d+1)-th coordinate
        emb = np.stack([a[j * lag : j * lag + npts] for j in range(d)], axis=1)
        k = min(n_neighbours + 1, npts)
        if n_query is None or n_query >= npts:
            rows_all = np.arange(npts)
        else:
            rows_all = np.unique(np.linspace(0, npts - 1, int(n_query)).round().astype(int))
        tree = cKDTree(emb)
        yield
        step = rows_all.size if chunk is None else int(chunk)
        flags = []
        for lo in range(0, rows_all.size, step):
            rows = rows_all[lo : lo + step]
            dist, idx = tree.query(emb[rows], k=k)
            dist, idx = dist.reshape(rows.size, -1), idx.reshape(rows.size, -1)
            rows = rows[:, None]
            ok = np.abs(idx - rows) > w
            has = ok.any(axis=1)
            first = np.argmax(ok, axis=1)
            q = np.nonzero(has)[0]
            i = rows[q, 0]
            j = idx[q, first[q]]
            rd = dist[q, first[q]]
            extra = np.abs(a[i + d * lag] - a[j + d * lag])
            # exact repeats (a strictly periodic window) have rd = 0; compare at round-off scale
            crit1 = extra > rtol * np.maximum(rd, 1e-9 * ra)
            crit2 = np.sqrt(rd**2 + extra**2) > atol * ra
            flags.append(crit1 | crit2)
            if chunk is not None:
                yield
        allf = np.concatenate(flags) if flags else np.zeros(0, bool)
        out[d - 1] = float(np.mean(allf)) if allf.size else 0.0
    return out


def embedding_dimension(fractions, threshold: float = 0.01, d_min: int = 1) -> int:
    """First dimension whose FNN fraction is below ``threshold``.

    Parameters
    ----------
    fractions : array (d_max,)
        Output of :func:`false_nearest_neighbours`.
    threshold : float
        FNN fraction taken as "no false neighbours left" (default 0.01).
    d_min : int
        Smallest dimension returned.

    Returns
    -------
    int
        The dimension; ``d_max`` (the last tested) when none falls below.
    """
    f = np.asarray(fractions, dtype=float).ravel()
    if not 0 < threshold < 1:
        raise InputError(f"FNN threshold = {threshold!r}: must be in (0, 1)")
    for d in range(max(int(d_min), 1), f.size + 1):
        if f[d - 1] < threshold:
            return d
    return int(f.size)
