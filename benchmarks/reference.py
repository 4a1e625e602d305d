"""Independent reference for the follower dynamics: eq:MainSys written out in numpy and solved
with scipy's DOP853 at rtol=1e-12, atol=1e-14 (the tolerances the core issue fixes)."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

RTOL, ATOL = 1e-12, 1e-14


def rhs(t, z, leader0, velocity, A, k, alpha, laplacian=None, cp=0.0, cv=0.0):
    """eq:MainSys for followers ``z = [x_1, y_1, vx_1, vy_1, x_2, ...]`` and a leader moving at
    constant ``velocity`` from ``leader0``; plus the Remark's consensus term."""
    s = z.reshape(-1, 4)
    pos, vel = s[:, :2], s[:, 2:]
    d = pos - (leader0 + velocity * t)
    r2 = np.einsum("ij,ij->i", d, d)
    acc = A * d / r2[:, None] ** alpha - k * vel
    if laplacian is not None:
        acc -= cp * laplacian @ pos + cv * laplacian @ vel
    return np.hstack([vel, acc]).ravel()


def reference_interval(followers, leader0, velocity, dt, A, k, alpha, laplacian=None, cp=0.0, cv=0.0):
    """Follower states ``(N, 4)`` after one zero-order-hold interval, by DOP853."""
    sol = solve_ivp(rhs, (0.0, dt), np.asarray(followers, float).ravel(), method="DOP853", rtol=RTOL,
                    atol=ATOL, args=(np.asarray(leader0, float), np.asarray(velocity, float), A, k, alpha,
                                     laplacian, cp, cv))
    assert sol.success, sol.message
    return sol.y[:, -1].reshape(-1, 4)


def closest_leader_distance(followers, leader0, velocity, dt, A, k, alpha, samples=2001):
    """Minimum follower-leader distance during one interval, from DOP853's dense output."""
    sol = solve_ivp(rhs, (0.0, dt), np.asarray(followers, float).ravel(), method="DOP853", rtol=RTOL,
                    atol=ATOL, dense_output=True, args=(np.asarray(leader0, float), np.asarray(velocity, float),
                                                        A, k, alpha))
    ts = np.linspace(0.0, dt, samples)
    z = sol.sol(ts).T.reshape(samples, -1, 4)
    lead = np.asarray(leader0, float) + np.outer(ts, velocity)
    return float(np.min(np.linalg.norm(z[:, :, :2] - lead[:, None, :], axis=2)))
