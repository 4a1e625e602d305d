"""The averaged system against the Lemma's and the Remark's closed forms, and against scipy quad."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from confine_env.analysis.averaged import (
    averaged_field,
    averaged_jacobian,
    composite_jacobian,
    lemma_eigenvalues,
    remark_eigenvalues,
)
from confine_env.core.params import Physics


def _assert_same_spectrum(got, want, tol=1e-5):
    """Multiset equality of eigenvalues: match each wanted value to its nearest unused one."""
    got, want = list(np.asarray(got, complex)), np.asarray(want, complex)
    assert len(got) == len(want)
    for w in want:
        j = int(np.argmin([abs(g - w) for g in got]))
        assert abs(got[j] - w) <= tol * max(1.0, abs(w)), (w, got[j])
        got.pop(j)


def _lemma_cases():
    rng = np.random.default_rng(0)
    cases = [(1.0, 0.05, 10.0), (1.0, 0.03, 5.0), (0.01, 3.0, 2.0), (2.0, 10.0, 1.5)]  # incl. overdamped
    cases += [(rng.uniform(0.05, 3), rng.uniform(0.01, 5), rng.uniform(1.2, 10)) for _ in range(20)]
    return cases


@pytest.mark.parametrize("A, k, alpha", _lemma_cases())
def test_lemma_eigenvalues(A, k, alpha):
    jac = averaged_jacobian(A, k, alpha)
    np.testing.assert_allclose(jac[0], [0, 1, 0, 0], atol=1e-9)
    np.testing.assert_allclose(jac[1], [-A * (alpha - 1), -k, 0, 0], rtol=1e-6, atol=1e-7)
    _assert_same_spectrum(np.linalg.eigvals(jac), lemma_eigenvalues(A, k, alpha))


def test_both_regimes_are_covered():
    assert np.all(np.abs(lemma_eigenvalues(1.0, 0.05, 10.0).imag) > 0)  # underdamped
    assert np.all(lemma_eigenvalues(0.01, 3.0, 2.0).imag == 0)  # overdamped


def test_orbit_radius_scales_the_jacobian():
    jac = averaged_jacobian(1.0, 0.05, 10.0, rho=1.2)
    np.testing.assert_allclose(jac[1, 0], -9.0 * 1.2**-20, rtol=1e-6)


@pytest.mark.parametrize("X", [[0.1, 0.0, -0.2, 0.3], [0.35, -1.0, 0.1, 0.0], [0.0, 0.0, 0.0, 0.0]])
def test_averaged_field_matches_scipy_quad(X):
    A, k, alpha = 1.0, 0.05, 10.0
    x, vx, y, vy = X

    def integrand(s, comp):
        dx, dy = x - np.cos(s), y - np.sin(s)
        return A * (dx if comp == 0 else dy) / (dx * dx + dy * dy) ** alpha

    ax = quad(integrand, 0, 2 * np.pi, args=(0,), epsabs=1e-13, limit=400)[0] / (2 * np.pi) - k * vx
    ay = quad(integrand, 0, 2 * np.pi, args=(1,), epsabs=1e-13, limit=400)[0] / (2 * np.pi) - k * vy
    np.testing.assert_allclose(averaged_field(X, A, k, alpha), [vx, ax, vy, ay], rtol=1e-9, atol=1e-11)


def _remark_cases():
    rng = np.random.default_rng(1)
    cases = []
    for _ in range(22):
        n = int(rng.integers(2, 6))
        edges = [(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.5]
        cases.append((n, tuple(edges), rng.uniform(0.2, 2), rng.uniform(0.01, 2), rng.uniform(1.5, 8),
                      1.0, rng.uniform(0.0, 2)))
    cases.append((3, ((0, 1), (1, 2), (2, 0)), 1.0, 0.05, 10.0, 1.0, 0.5))  # ring, Case 1 physics
    cases.append((4, (), 1.0, 0.05, 10.0, 1.0, 1.0))  # no edges: the Lemma again
    return cases


@pytest.mark.parametrize("n, edges, A, k, alpha, cp, cv", _remark_cases())
def test_remark_eigenvalues(n, edges, A, k, alpha, cp, cv):
    ph = Physics(A=A, k=k, alpha=alpha, graph=edges, consensus_position_gain=cp, consensus_velocity_gain=cv)
    jac = composite_jacobian(ph, n)
    lap = ph.laplacian(n)
    eye = np.eye(n)
    blk = np.block([[0 * eye, eye], [-A * (alpha - 1) * eye - cp * lap, -k * eye - cv * lap]])
    np.testing.assert_allclose(jac, np.block([[blk, np.zeros_like(blk)], [np.zeros_like(blk), blk]]),
                               rtol=1e-6, atol=1e-6)
    want = remark_eigenvalues(ph, n)
    _assert_same_spectrum(np.linalg.eigvals(jac), want)
    assert np.all(want.real < 0)  # the Remark's conclusion
