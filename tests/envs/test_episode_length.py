"""``env.spec.max_episode_steps`` is the length the env's episodes have, for every override, so
Gymnasium's and sb3-contrib's time-aware wrappers see the true length."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import TimeAwareObservation

import confine_env  # noqa: F401

ENV_ID = "confine_env/Confine-v0"


def _episode_length(env) -> int:
    env.reset(seed=0)
    for steps in range(1, 100_000):
        _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        if terminated or truncated:
            assert truncated and not terminated
            return steps
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize("overrides", [{"horizon": 1.0}, {"horizon": 0.5, "dt": 0.02}, {"horizon": 0.37}])
def test_the_spec_gives_the_steps_an_episode_has(overrides):
    env = gym.make(ENV_ID, **overrides)
    assert env.spec.max_episode_steps == env.unwrapped.scenario.max_steps == _episode_length(env)


def test_the_default_scenarios_length_is_on_the_spec():
    for scenario in ("case1", "case2", "pheeno"):
        env = gym.make(ENV_ID, scenario=scenario)
        assert env.spec.max_episode_steps == env.unwrapped.scenario.max_steps
    assert gym.make(ENV_ID).spec.max_episode_steps == 6284  # Case 1: T = 40 pi at dt = 0.02


def test_a_time_limit_of_gym_make_is_gymnasiums_and_the_envs_own_spec_keeps_its_length():
    """gym.make's TimeLimit reports its own limit on the outer spec (Gymnasium's TimeLimit.spec);
    a longer one never acts, since the env ends its episodes first."""
    assert gym.make(ENV_ID, max_episode_steps=100).spec.max_episode_steps == 100
    env = gym.make(ENV_ID, horizon=0.5, max_episode_steps=10_000)
    assert env.spec.max_episode_steps == 10_000
    assert env.unwrapped.spec.max_episode_steps == 25 == _episode_length(env)


def test_remaking_from_a_made_envs_spec_gives_the_same_length():
    env = gym.make(ENV_ID, horizon=0.4)
    again = gym.make(env.spec)
    assert again.spec.max_episode_steps == 20 == _episode_length(again)
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", horizon=0.3)
    assert gym.make_vec(envs.spec, num_envs=2, vectorization_mode="vector_entry_point").spec.max_episode_steps == 15
    with pytest.raises(ValueError, match="max_episode_steps: the vector env ends its episodes after"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=7)


def test_time_aware_observation_counts_to_the_true_length():
    env = TimeAwareObservation(gym.make(ENV_ID, horizon=0.4))
    assert env.max_timesteps == 20  # Case 1: dt = 0.02
    env.reset(seed=0)
    for step in range(1, 21):
        obs, _, _, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        assert obs[-1] == step
    assert truncated


def test_sb3_contribs_time_feature_sees_the_true_length():
    wrappers = pytest.importorskip("sb3_contrib.common.wrappers")
    assert wrappers.TimeFeatureWrapper(gym.make(ENV_ID, horizon=2.0))._max_steps == 100


def test_the_vector_envs_spec_has_the_length_too():
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", horizon=0.3)
    assert envs.spec.max_episode_steps == 15
    envs.reset(seed=0)
    for _ in range(14):
        assert not envs.step(np.zeros((2, 2)))[3].any()
    assert envs.step(np.zeros((2, 2)))[3].all()
