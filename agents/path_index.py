"""Which control step an observation is at, for a leader that follows a known path.

The observation has no clock, but its first six entries (leader minus target / R, target
velocity and the last leader velocity, both / ``leader_max_speed``) are a fingerprint of the
step on an open-loop path: two steps of the presets differ by at least 4e-5 in some entry,
while float32 rounds them by about 6e-8. So an open-loop leader called without its step count
(``action, _ = model.predict(obs)``) can look the step up and play the exact action the
step-indexed leader plays, instead of guessing; an observation that is on no step of the path
raises, rather than steering somewhere silently.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from confine_env.core.params import Scenario

__all__ = ["PathIndex", "TOLERANCE"]

TOLERANCE = 1e-5  # largest |observed - expected| per entry: well above float32 rounding, below any gap
_HEAD = 6  # the observation entries the fingerprint uses


class PathIndex:
    """The step ``k`` whose expected observation head matches an observation.

    Args:
        scenario: the task (target, R, dt, speed bound).
        positions: the leader's positions ``(2, K + 1)`` at control instants ``0..K``, where the
            env puts it (start included).
        actions: the normalised actions ``(K, 2)`` that move it between them.
    """

    def __init__(self, scenario: Scenario, positions: np.ndarray, actions: np.ndarray):
        theta = np.arange(positions.shape[1]) * scenario.dt / scenario.T
        target = scenario.trajectory.position(theta)
        target_velocity = scenario.trajectory.derivative(theta) / scenario.T
        last = np.vstack([np.zeros((1, 2)), actions])  # reset zeroes the last velocity
        self._heads = np.hstack([((positions - target) / scenario.physics.R).T,
                                 (target_velocity / scenario.leader.max_speed).T, last])
        self._actions = np.asarray(actions)
        self._tree = cKDTree(self._heads)

    def steps(self, observation: np.ndarray) -> np.ndarray:
        """Step indices ``(n,)`` of observations ``(n, D)``.

        Raises:
            ValueError: an observation is on no step of the path (another env, a leader pushed
                off it, normalised observations), or on two steps whose actions differ.
        """
        heads = np.asarray(observation, dtype=np.float64)[:, :_HEAD]
        dist, idx = self._tree.query(heads, k=2, p=np.inf)
        off = dist[:, 0] > TOLERANCE
        if off.any():
            lane = int(np.flatnonzero(off)[0])
            raise ValueError(
                f"observation {lane}: the leader is on no step of the open-loop path (closest step "
                f"{int(idx[lane, 0])}, off by {dist[lane, 0]:.3g}); pass the state that predict returns "
                "back to it (SB3's evaluate_policy does), or build the leader from the env it plays in")
        last = len(self._actions) - 1
        first, second = np.minimum(idx[:, 0], last), np.minimum(idx[:, 1], last)
        tied = (dist[:, 1] <= TOLERANCE) & np.any(self._actions[first] != self._actions[second], axis=1)
        if tied.any():
            lane = int(np.flatnonzero(tied)[0])
            raise ValueError(f"observation {lane} matches steps {int(idx[lane, 0])} and {int(idx[lane, 1])} of "
                             "the open-loop path, which act differently; pass the state that predict returns")
        return idx[:, 0].astype(np.int64)
