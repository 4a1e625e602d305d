"""``EgocentricPolicy``: the observation in the leader's own frame, the action back in the world's.

The checks are against the symmetry itself, not against the code's own rotation: rotating the
whole scene about the target must rotate the action with it, a zero output must stay zero (the
residual mode's start), and the numpy fast path must refuse the class instead of dropping the
rotation."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO

from agents.egocentric import EgocentricPolicy, leader_frame, to_leader_frame
from agents.numpy_policy import NumpyMlpPolicy
from baselines.train import RunRequest, policy_class, train


def _rotate_pairs(obs: np.ndarray, phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    pairs = obs.reshape(*obs.shape[:-1], -1, 2)
    x, y = pairs[..., 0], pairs[..., 1]
    return np.stack((c * x - s * y, s * x + c * y), -1).reshape(obs.shape)


def _policy(size: int, use_sde: bool = False, **kwargs) -> EgocentricPolicy:
    torch.manual_seed(0)
    obs_space = spaces.Box(-10, 10, (size,), np.float32)
    return EgocentricPolicy(obs_space, spaces.Box(-1, 1, (2,), np.float32), lambda _: 3e-4, use_sde=use_sde, **kwargs)


def _rotate_set(obs: np.ndarray, phi: float, head: int, slots: int) -> np.ndarray:
    """The set layout's vectors rotated by phi: the head's pairs and each slot's position and
    velocity; the presence flags stay."""
    out = obs.copy()
    out[..., :head] = _rotate_pairs(obs[..., :head], phi)
    for k in range(slots):
        o = head + 5 * k
        out[..., o:o + 4] = _rotate_pairs(obs[..., o:o + 4], phi)
    return out


@pytest.mark.parametrize("use_sde", [False, True])
def test_rotating_the_scene_about_the_target_rotates_the_action_mean(use_sde):
    policy = _policy(6 + 4 * 2 + 4 * 3, use_sde)  # M = 3 leaders, N = 3 followers
    rng = np.random.default_rng(0)
    obs = rng.uniform(-2, 2, (16, policy.observation_space.shape[0])).astype(np.float32)
    obs[:, :2] += np.sign(obs[:, :2])  # leaders outside the keep-out, as in the env
    with torch.no_grad():
        mean = policy.get_distribution(torch.as_tensor(obs)).distribution.mean.numpy()
        for phi in (0.3, 2.0, -2.9):
            rotated = policy.get_distribution(torch.as_tensor(_rotate_pairs(obs, phi).astype(np.float32)))
            np.testing.assert_allclose(rotated.distribution.mean.numpy(), _rotate_pairs(mean, phi), atol=2e-5)


def test_set_encoding_with_its_slots_rotates_positions_and_velocities_and_keeps_the_flags():
    from agents.set_features import FollowerSetExtractor

    head, slots = 6, 4
    policy = _policy(head + 5 * slots, follower_slots=slots, features_extractor_class=FollowerSetExtractor)
    rng = np.random.default_rng(3)
    obs = rng.uniform(-2, 2, (8, head + 5 * slots)).astype(np.float32)
    obs[:, :2] += np.sign(obs[:, :2])
    obs[:, head + 4::5] = rng.integers(0, 2, (8, slots))  # presence flags
    with torch.no_grad():
        mean = policy.get_distribution(torch.as_tensor(obs)).distribution.mean.numpy()
        rotated = policy.get_distribution(torch.as_tensor(_rotate_set(obs, 0.8, head, slots).astype(np.float32)))
    np.testing.assert_allclose(rotated.distribution.mean.numpy(), _rotate_pairs(mean, 0.8), atol=2e-5)


def test_the_network_sees_its_leader_on_the_positive_x_axis():
    obs = torch.tensor([[0.0, -3.0, 1.0, 0.0], [2.0, 2.0, 0.0, 1.0]])
    cos, sin = leader_frame(obs)
    rotated = to_leader_frame(obs, cos, sin)
    np.testing.assert_allclose(rotated[:, :2].numpy(), [[3.0, 0.0], [math.sqrt(8), 0.0]], atol=1e-6)
    np.testing.assert_allclose(rotated[:, 2:].numpy(), [[0.0, 1.0], [math.sqrt(0.5), math.sqrt(0.5)]], atol=1e-6)


def test_a_zero_output_stays_zero_and_the_numpy_fast_path_refuses_the_class():
    policy = _policy(6 + 4 * 3)
    with torch.no_grad():
        policy.action_net.weight.zero_()
        policy.action_net.bias.zero_()
    obs = np.random.default_rng(1).uniform(-3, 3, (8, 18)).astype(np.float32)
    action, _ = policy.predict(obs, deterministic=True)
    assert np.all(action == 0.0)
    assert NumpyMlpPolicy.from_sb3(policy) is None


def test_odd_layouts_and_the_set_encoding_are_refused():
    with pytest.raises(ValueError, match="2-vectors"):
        _policy(6 + 5 * 3)
    with pytest.raises(ValueError, match="follower_slots"):
        policy_class("EgocentricPolicy", {"observation_encoding": "set"})
    assert policy_class("EgocentricPolicy", {"observation_encoding": "set"}, {"follower_slots": 10}) is EgocentricPolicy
    assert policy_class("MlpPolicy", {}) == "MlpPolicy"


def test_egocentric_three_leader_training_smoke_run_saves_and_reloads(tmp_path):
    path = train(RunRequest("ppo", seed=0, timesteps=768, n_envs=2, run_dir=str(tmp_path / "ego"), eval_episodes=1,
                            checkpoint_every=768, env_kwargs={"n_leaders": 3, "horizon": 1.0, "residual": -1},
                            hyperparams={"n_steps": 64, "batch_size": 128, "n_epochs": 1,
                                         "policy": "EgocentricPolicy"}),
                 progress=False)
    model = PPO.load(os.path.join(path, "model.zip"), device="cpu")
    assert type(model.policy) is EgocentricPolicy
    obs = np.random.default_rng(2).uniform(-2, 2, (6, model.observation_space.shape[0])).astype(np.float32)
    obs[:, :2] += np.sign(obs[:, :2])
    a, _ = model.predict(obs, deterministic=True)
    b, _ = model.predict(_rotate_pairs(obs, 1.1).astype(np.float32), deterministic=True)
    inside = np.all(np.abs(_rotate_pairs(a, 1.1)) < 0.99, axis=1)  # SB3 clips to the box: compare inside it
    np.testing.assert_allclose(b[inside], _rotate_pairs(a, 1.1)[inside], atol=2e-5)
