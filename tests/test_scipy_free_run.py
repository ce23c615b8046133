"""A repeated short run imports no scipy: the small modal solve and the remembered expm."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg

from mfdopt.models.building import _eig, shear_stiffness_matrix
from mfdopt.simulate import graph


def test_dense_modal_solve_matches_the_tridiagonal_solver():
    n = 30
    m = np.linspace(2e5, 1e5, n)
    K = shear_stiffness_matrix(np.linspace(4e8, 1e8, n))
    M = np.diag(m)
    w, phi = _eig(M, K)
    r = 1 / np.sqrt(m)
    lam, v = scipy.linalg.eigh_tridiagonal(np.diag(K) * r * r, np.diag(K, 1) * r[:-1] * r[1:])
    ref = v * r[:, None]
    ref = ref * np.where(ref[-1] < 0, -1.0, 1.0)
    np.testing.assert_allclose(w, np.sqrt(lam), rtol=1e-12)
    np.testing.assert_allclose(phi, ref, atol=1e-9 * np.abs(ref).max())
    w3, phi3 = _eig(M, K, modes=3)
    np.testing.assert_allclose(w3, w[:3], rtol=1e-14)
    assert phi3.shape == (n, 3)


def test_expm_is_remembered_on_disk(tmp_path, monkeypatch):
    monkeypatch.setenv("MFDOPT_CACHE", str(tmp_path))
    rng = np.random.default_rng(0)
    Z = rng.normal(size=(6, 6)) * 0.1
    E = graph._expm_remembered(Z)
    files = list(tmp_path.rglob("*.npy"))
    assert len(files) == 1
    np.testing.assert_allclose(E, scipy.linalg.expm(Z), rtol=1e-14)
    np.save(files[0], E * 2)  # a second call reads the file, not scipy
    np.testing.assert_allclose(graph._expm_remembered(Z), 2 * E, rtol=0)
    # complex input (complex-step derivatives) is never cached
    Ec = graph._expm_remembered(Z + 1e-20j)
    assert np.iscomplexobj(Ec) and len(list(tmp_path.rglob("*.npy"))) == 1


@pytest.mark.parametrize("control", ["passive-on"])
def test_second_short_run_imports_no_scipy(tmp_path, control):
    code = (
        "import sys, mfdopt\n"
        f"r = mfdopt.simulate('short', None, mfdopt.hazard('eq:elcentro1940_ns', duration=2.0),"
        f" {control!r}, reuse_reference=True)\n"
        "print(r.status, sorted(m for m in sys.modules if m.split('.')[0] == 'scipy')[:3])\n"
    )
    env = {**os.environ, "MFDOPT_CACHE": str(tmp_path)}
    first = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True,
                           text=True, env=env)
    assert first.returncode == 0, first.stderr
    second = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True,
                            text=True, env=env)
    assert second.returncode == 0, second.stderr
    assert second.stdout.strip() == "ok []"
