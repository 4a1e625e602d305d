"""Potential-based shaping (``shaping_weight``, ``shaping_gamma``): on recorded episodes of the
public env, the shaped reward differs from the unshaped one by ``gamma Phi(s') - Phi(s)`` at every
step, so the shaped discounted return differs only by ``gamma^T Phi(s_T) - Phi(s_0)``, with
``Phi(s_T) = 0`` where the episode terminated (Ng, Harada and Russell, 1999). The potential is
computed here from the recorded states with NumPy, apart from the compiled step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401
from confine_env import make_scenario
from confine_env.core.rewards import potential

WEIGHT, GAMMA = 0.7, 0.97


def _episode(seed: int, **kwargs) -> tuple[np.ndarray, list, list, bool]:
    """Rewards, followers ``(N, 4)`` and target ``(2,)`` at every state, and whether it terminated,
    of one episode under random actions drawn from ``seed``."""
    env = gym.make("confine_env/Confine-v0", **kwargs)
    env.reset(seed=seed)
    engine = env.unwrapped.engine
    rng = np.random.default_rng(seed)
    followers, targets, rewards = [engine.fol[:, :, 0].T.copy()], [engine.target_pos[:, 0].copy()], []
    while True:
        _, reward, terminated, truncated, _ = env.step(rng.uniform(-1.0, 1.0, 2))
        rewards.append(reward)
        followers.append(engine.fol[:, :, 0].T.copy())
        targets.append(engine.target_pos[:, 0].copy())
        if terminated or truncated:
            return np.array(rewards), followers, targets, terminated


# one setting that ends in terminations (violations under random actions), one in truncations
SETTINGS = [dict(init_radius=0.3, horizon=4.0, terminate_on_violation=True), dict(horizon=1.0)]


@pytest.mark.parametrize("setting", SETTINGS)
def test_the_shaped_return_differs_by_the_potentials_boundary_terms_only(setting):
    scenario = make_scenario("case1", shaping_weight=WEIGHT, shaping_gamma=GAMMA, **setting)
    ends = set()
    for seed in range(4):
        plain, followers, targets, terminated = _episode(seed, **setting)
        shaped, followers_s, _, terminated_s = _episode(seed, shaping_weight=WEIGHT, shaping_gamma=GAMMA, **setting)
        assert terminated_s == terminated and len(shaped) == len(plain)  # shaping leaves the dynamics alone
        np.testing.assert_array_equal(np.array(followers_s), np.array(followers))
        phi = potential(np.array(followers), np.array(targets), scenario)
        if terminated:
            phi[-1] = 0.0
        np.testing.assert_allclose(shaped - plain, GAMMA * phi[1:] - phi[:-1], rtol=0, atol=1e-12)
        discount = GAMMA ** np.arange(len(plain))
        T = len(plain)
        np.testing.assert_allclose(discount @ shaped - discount @ plain, GAMMA**T * phi[-1] - phi[0],
                                   rtol=1e-10, atol=1e-12)
        assert phi[0] < 0.0 and np.any(shaped != plain)  # the term is there, and is not zero
        ends.add(terminated)
    assert setting.get("terminate_on_violation", False) in ends  # both boundary cases are met: Phi(s_T) = 0 and not


def test_the_default_has_no_shaping_and_bad_values_are_refused_by_name():
    assert make_scenario("case1").reward.shaping_weight == 0.0
    plain, *_ = _episode(0, horizon=0.5)
    zero, *_ = _episode(0, horizon=0.5, shaping_weight=0.0, shaping_gamma=0.5)
    np.testing.assert_array_equal(zero, plain)
    with pytest.raises(ValueError, match="shaping_gamma"):
        make_scenario("case1", shaping_gamma=0.0)
    with pytest.raises(ValueError, match="shaping_gamma"):
        make_scenario("case1", shaping_gamma=1.5)
    with pytest.raises(ValueError, match="shaping_weight"):
        make_scenario("case1", shaping_weight=-1.0)
