"""Independent reference for the follower dynamics: eq:MainSys written out in numpy and solved
with scipy's DOP853 at rtol=1e-12, atol=1e-14 (the tolerances the core issue fixes)."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

RTOL, ATOL = 1e-12, 1e-14


def rhs(t, z, leader0, velocity, physics, laplacian=None):
    """eq:MainSys for followers ``z = [x_1, y_1, vx_1, vy_1, x_2, ...]`` and a leader moving at
    constant ``velocity`` from ``leader0``, with ``physics``'s ``A, k, alpha``; plus the Remark's
    consensus term when ``laplacian`` is given."""
    s = z.reshape(-1, 4)
    pos, vel = s[:, :2], s[:, 2:]
    d = pos - (leader0 + velocity * t)
    r2 = np.einsum("ij,ij->i", d, d)
    acc = physics.A * d / r2[:, None] ** physics.alpha - physics.k * vel
    if laplacian is not None:
        acc -= physics.consensus_position_gain * laplacian @ pos + physics.consensus_velocity_gain * laplacian @ vel
    return np.hstack([vel, acc]).ravel()


def _solve(followers, leader0, velocity, dt, physics, dense_output=False):
    followers = np.asarray(followers, float)
    laplacian = physics.laplacian(len(followers)) if physics.coupled else None
    sol = solve_ivp(rhs, (0.0, dt), followers.ravel(), method="DOP853", rtol=RTOL, atol=ATOL,
                    dense_output=dense_output,
                    args=(np.asarray(leader0, float), np.asarray(velocity, float), physics, laplacian))
    assert sol.success, sol.message
    return sol


def reference_interval(followers, leader0, velocity, dt, physics):
    """Follower states ``(N, 4)`` after one zero-order-hold interval, by DOP853; ``physics`` is a
    :class:`~confine_env.core.params.Physics` (its consensus coupling included when it has one)."""
    return _solve(followers, leader0, velocity, dt, physics).y[:, -1].reshape(-1, 4)


def closest_leader_distance(followers, leader0, velocity, dt, physics, samples=2001):
    """Minimum follower-leader distance during one interval, from DOP853's dense output."""
    sol = _solve(followers, leader0, velocity, dt, physics, dense_output=True)
    ts = np.linspace(0.0, dt, samples)
    z = sol.sol(ts).T.reshape(samples, -1, 4)
    lead = np.asarray(leader0, float) + np.outer(ts, velocity)
    return float(np.min(np.linalg.norm(z[:, :, :2] - lead[:, None, :], axis=2)))
