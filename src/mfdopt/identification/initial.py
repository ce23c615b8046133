"""A data-driven initial guess for the device models.

Read straight off the measured loops, so that a fit needs no user guess:

* sliding levels: median force where the stroke moves fast (|v| above 40% of
  its peak), forwards and backwards; static levels 10% above;
* bristle stiffness ``sigma0``: sliding level over the travel it takes the
  force to fall to zero after a reversal;
* gap ``d2``: travel from that zero crossing until the force reaches half the
  level in the new direction, less the part an anchor as stiff as the bristles
  would take; ``k2`` gives 10% of the level across the gap; ``k3 = sigma0``,
  ``d3`` the travel to the level on that stiffness;
* actuation laws: levels regressed through the origin on the actuation
  (thesis Table 2.2), ``sigma0`` on an affine law; constants when the files
  carry no actuation.
"""

from __future__ import annotations

import numpy as np

from mfdopt.identification.prepare import TestData
from mfdopt.models.parameters import MODEL_PARAMS


def _levels(td: TestData) -> tuple[float, float]:
    v, f = td.drive.velocity, td.measured
    vmax = float(np.max(np.abs(v)))
    fwd = f[v > 0.4 * vmax]
    bwd = f[v < -0.4 * vmax]
    lf = float(np.median(fwd)) if fwd.size else float(np.max(f))
    lb = -float(np.median(bwd)) if bwd.size else -float(np.min(f))
    return max(lf, 1e-3), max(lb, 1e-3)


def _reversal_geometry(td: TestData, level: float) -> tuple[float, float]:
    """Median release travel and gap-crossing travel after the reversals [m]."""
    d = td.drive
    idx = np.flatnonzero(d.flags)
    rel, half = [], []
    for i, k in enumerate(idx):
        end = idx[i + 1] if i + 1 < idx.size else d.n
        dr = d.directions[k]
        seg = slice(k, end)
        s = dr * (d.displacement[seg] - d.displacement[k])
        f = dr * td.measured[seg]
        zero = np.flatnonzero(f >= 0)
        if zero.size == 0:
            continue
        s0 = s[zero[0]]
        up = np.flatnonzero(f >= 0.5 * level)
        if up.size and s0 > 0:
            rel.append(s0)
            half.append(s[up[0]] - s0)
    if not rel:
        return 1e-3, 2e-3
    return float(np.median(rel)), float(np.median(half))


def initial_guess(tests: list[TestData], model: str, with_actuation: bool) -> dict[str, float]:
    """Initial parameter values [SI] for ``model`` from prepared tests.

    Parameters
    ----------
    tests : list of TestData
    model : str
        ``"mfd3"``, ``"lugre"`` or ``"coulomb"``.
    with_actuation : bool
        Whether the tests carry an actuation (levels then scale with it).
    """
    lf, lb, s0s, u, rel_, half_, vm = [], [], [], [], [], [], []
    for td in tests:
        a, b = _levels(td)
        lvl = 0.5 * (a + b)
        rel, half = _reversal_geometry(td, lvl)
        lf.append(a)
        lb.append(b)
        u.append(float(np.mean(td.drive.actuation)))
        s0s.append(lvl / max(rel, 1e-5))
        rel_.append(rel)
        half_.append(half)
        vm.append(float(np.max(np.abs(td.drive.velocity))))
    lf, lb, s0s, u = map(np.asarray, (lf, lb, s0s, u))
    level = float(np.median(0.5 * (lf + lb)))
    sigma0 = float(np.median(s0s))
    vmax = float(np.median(vm))
    out: dict[str, float] = dict.fromkeys(MODEL_PARAMS[model], 0.0)
    if with_actuation and np.ptp(u) > 0 and np.max(u) > 0:
        def gain(y):
            return float(np.dot(u, y) / np.dot(u, u))

        out.update(Cc_fwd=gain(lf), Cc_bwd=gain(lb))
        if model != "coulomb":
            out.update(Cs_fwd=1.1 * gain(lf), Cs_bwd=1.1 * gain(lb))
            big = u > 0.25 * np.max(u)
            if np.ptp(u[big]) > 0 and big.sum() >= 2:
                alpha, s00 = np.polyfit(u[big], s0s[big], 1)
            else:
                alpha, s00 = 0.0, sigma0
            out.update(alpha_sigma0=max(float(alpha), 0.0), sigma0_0=max(float(s00), 1e-2 * sigma0))
    else:
        out.update(Fc0_fwd=float(np.median(lf)), Fc0_bwd=float(np.median(lb)))
        if model != "coulomb":
            out.update(Fs0_fwd=1.1 * float(np.median(lf)), Fs0_bwd=1.1 * float(np.median(lb)))
            out.update(sigma0_0=sigma0)
    out["sigma2"] = 0.02 * level / max(vmax, 1e-6)
    if model == "coulomb":
        return out
    out["sigma1"] = 0.02 * level / max(vmax, 1e-6)
    out["vs"] = float(np.clip(0.1 * vmax, 1e-3, 0.05))
    if model == "mfd3":
        half = float(np.median(half_))
        d2 = max(half - 0.5 * level / sigma0, 2e-4)
        out.update(
            d2=d2,
            k2=0.1 * level / d2,
            k3=sigma0,
            d3=max(level / sigma0, 1e-4),
            gamma1=float(np.clip(5.0 / d2, 500.0, 2e4)),
            gamma2=1.0,
        )
    return out
