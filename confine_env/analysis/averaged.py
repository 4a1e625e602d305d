"""The averaged system (eq:AvgSys), its Jacobian (Lemma, eq:AvJacobian) and the Remark's
composite Jacobian for followers coupled over a graph.

The averaged field is the mean over one leader orbit ``s in [0, 2 pi)`` of the follower
dynamics with the leader at ``rho (cos s, sin s)``. It is computed by the periodic trapezoidal
rule (spectrally accurate for a smooth periodic integrand) over the *same* compiled right-hand
side the environments integrate (:func:`confine_env.core.kernels.follower_derivative`).

State ordering follows the paper: ``X = [x, v_x, y, v_y]`` for one follower and, for N
followers, ``[x_1..x_N, v_x1..v_xN, y_1..y_N, v_y1..v_yN]`` so that the composite Jacobian has the
Remark's block form ``diag(B, B)``.

For an orbit of radius rho the Lemma's block becomes ``[[0, 1], [-A (alpha - 1) rho^(-2 alpha), -k]]``
(scale lengths by rho); ``rho = 1`` is the paper's.
"""

from __future__ import annotations

import numpy as np

from confine_env.core.kernels import follower_derivative, kernel_args
from confine_env.core.params import Physics

__all__ = [
    "averaged_field",
    "averaged_jacobian",
    "lemma_eigenvalues",
    "composite_averaged_field",
    "composite_jacobian",
    "remark_eigenvalues",
]

_NODES = 4096


def _orbit(rho: float, nodes: int) -> np.ndarray:
    s = 2.0 * np.pi * np.arange(nodes) / nodes
    return np.ascontiguousarray(rho * np.stack([np.cos(s), np.sin(s)]))


def composite_averaged_field(X: np.ndarray, physics: Physics, n_followers: int, rho: float = 1.0,
                             nodes: int = _NODES) -> np.ndarray:
    """f_av for N followers (coupled as in ``physics``), paper ordering ``(4N,)``."""
    X = np.asarray(X, dtype=float).reshape(4, n_followers)  # rows: x, v_x, y, v_y
    fol = np.empty((4, n_followers, nodes))
    for c_kernel, c_paper in enumerate((0, 2, 1, 3)):  # kernel rows: x, y, v_x, v_y
        fol[c_kernel] = X[c_paper][:, None]
    d = follower_derivative(fol, _orbit(rho, nodes), kernel_args(physics, n_followers, 1e-10, 1e-10))
    mean = d.mean(axis=2)  # periodic trapezoidal rule
    return mean[[0, 2, 1, 3]].reshape(-1)


def averaged_field(X, A: float, k: float, alpha: float, rho: float = 1.0, nodes: int = _NODES) -> np.ndarray:
    """f_av of eq:AvgSys at ``X = [x, v_x, y, v_y]``, by quadrature over one orbit."""
    return composite_averaged_field(X, Physics(A=A, k=k, alpha=alpha), 1, rho, nodes)


def _jacobian(f, n: int, step: float = 1e-6) -> np.ndarray:
    jac = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = step
        jac[:, j] = (f(e) - f(-e)) / (2.0 * step)
    return jac


def averaged_jacobian(A: float, k: float, alpha: float, rho: float = 1.0) -> np.ndarray:
    """Jacobian of f_av at the origin, by central differences of the quadrature (4 x 4)."""
    return _jacobian(lambda X: averaged_field(X, A, k, alpha, rho), 4)


def lemma_eigenvalues(A: float, k: float, alpha: float, rho: float = 1.0) -> np.ndarray:
    """eq:Avspec: ``-k/2 +- sqrt(k^2 - 4 A (alpha - 1) rho^(-2 alpha)) / 2`` (each twice)."""
    beta = A * (alpha - 1.0) * rho ** (-2.0 * alpha)
    root = np.sqrt(complex(k * k - 4.0 * beta))
    return np.array([-k / 2 + root / 2, -k / 2 - root / 2] * 2)


def composite_jacobian(physics: Physics, n_followers: int, rho: float = 1.0) -> np.ndarray:
    """Jacobian at the origin of the composite averaged field (4N x 4N), by central differences."""
    return _jacobian(lambda X: composite_averaged_field(X, physics, n_followers, rho), 4 * n_followers)


def remark_eigenvalues(physics: Physics, n_followers: int, rho: float = 1.0) -> np.ndarray:
    """The Remark's formula, ``lambda = -k/2 + (g mu +- sqrt((g mu - k)^2 - 4 (beta - c mu))) / 2``
    for each eigenvalue ``mu`` of ``-L`` (each twice: x and y). The paper writes it for a position
    gain ``c = 1``; ``c = consensus_position_gain``, ``g = consensus_velocity_gain``."""
    beta = physics.A * (physics.alpha - 1.0) * rho ** (-2.0 * physics.alpha)
    c, g, k = physics.consensus_position_gain, physics.consensus_velocity_gain, physics.k
    mus = np.linalg.eigvalsh(-physics.laplacian(n_followers))
    out = []
    for mu in mus:
        root = np.sqrt(complex((g * mu - k) ** 2 - 4.0 * (beta - c * mu)))
        out += [-k / 2 + (g * mu + root) / 2, -k / 2 + (g * mu - root) / 2]
    return np.array(out * 2)
