"""Actions and spaces agree: the action space is float64, so the paper's open-loop actions (float64)
and SB3 policies' actions (float32) are both in it, for every env; rounding the open loop to
float32 would break the Definition, which is why the space is not float32."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401
from agents import OpenLoopLeader

ENV_ID = "confine_env/Confine-v0"


def test_every_envs_action_space_holds_the_open_loops_and_a_float32_policys_actions():
    env = gym.make(ENV_ID)
    leader = OpenLoopLeader.from_env(env, direction=-1)
    spaces = [env.action_space,
              gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point").single_action_space]
    pytest.importorskip("pettingzoo")
    from confine_env import multi_leader_v1

    spaces.append(multi_leader_v1.parallel_env(n_leaders=2).action_space("leader_0"))
    for space in spaces:
        assert space.dtype == np.float64
        assert all(space.contains(leader.action(k)) for k in range(0, 6284, 97))
        assert space.contains(np.array([0.25, -1.0], dtype=np.float32))


def test_the_open_loop_rounded_to_float32_cuts_into_the_keepout_circle_and_in_float64_does_not():
    """Case 1's clockwise orbit: its chords clear R by about 1e-9; float32 rounding of the same
    actions takes the leader inside R within 10 steps, and the Definition (and so success) fails."""
    margins = {}
    for dtype in (np.float64, np.float32):
        env = gym.make(ENV_ID)
        leader = OpenLoopLeader.from_env(env, direction=-1)
        env.reset(seed=10_000)
        radius = env.unwrapped.scenario.physics.R
        closest = np.inf
        for k in range(60):
            _, _, _, _, info = env.step(leader.action(k).astype(dtype))
            closest = min(closest, info["leader_distance"] - radius)
        margins[dtype] = (closest, info["confined"])
    assert margins[np.float64][0] > 0 and margins[np.float64][1]
    assert margins[np.float32][0] < 0 and not margins[np.float32][1]
