"""Bad input to the single env raises a clear error naming the culprit; an out-of-range action acts
as the nearest admissible one."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401

ENV_ID = "confine_env/Confine-v0"


@pytest.mark.parametrize("action, match", [
    (np.array([np.nan, 0.0]), "finite"),
    (np.array([np.inf, 0.0]), "finite"),
    (np.zeros(3), "shape"),
    (np.zeros((1, 2)), "shape"),
    ("left", "action"),
])
def test_bad_actions_raise(action, match):
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)

def test_out_of_range_action_acts_as_nearest_admissible():
    a, b = gym.make(ENV_ID).unwrapped, gym.make(ENV_ID).unwrapped
    a.reset(seed=1)
    b.reset(seed=1)
    for big, clipped in [([5.0, -3.0], [1.0, -1.0]), ([0.5, 1e9], [0.5, 1.0])]:
        x, y = a.step(np.array(big)), b.step(np.array(clipped))
        np.testing.assert_array_equal(x[0], y[0])
        np.testing.assert_array_equal(x[4]["leader_velocity"], np.array(clipped) * a.scenario.leader.max_speed)

@pytest.mark.parametrize("options, match", [
    ({"followers": np.zeros((2, 4))}, "followers"),
    ({"followers": np.full((3, 4), np.nan)}, "followers"),
    ({"leader": [1.0]}, "leader"),
    ({"init_radius": -1.0}, "init_radius"),
    ({"init_radius": float("nan")}, "init_radius"),
    ({"speed": 1.0}, "speed"),
])
def test_bad_options_raise(options, match):
    env = gym.make(ENV_ID).unwrapped
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)

def test_follower_on_the_leader_is_rejected():
    env = gym.make(ENV_ID, n_followers=1).unwrapped
    with pytest.raises(ValueError, match="on a leader"):
        env.reset(options={"followers": [[1.0, 2.0, 0.0, 0.0]], "leader": [1.0, 2.0]})
