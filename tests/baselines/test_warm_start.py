"""``confine train --init-from``: a policy starts from another's weights, also with more leaders."""

import numpy as np
import pytest
import torch
import yaml
from stable_baselines3 import PPO

from baselines.warm_start import load_policy_weights, widen_leader_columns
from confine_env.wrappers.sb3 import ConfineSB3VecEnv

KW = dict(net_arch=[8, 8], log_std_init=-1.0)


def _model(n_leaders: int, n_followers: int = 3, seed: int = 0) -> PPO:
    env = ConfineSB3VecEnv(num_envs=1, n_leaders=n_leaders, n_followers=n_followers)
    return PPO("MlpPolicy", env, n_steps=8, batch_size=8, policy_kwargs=KW, seed=seed, device="cpu")


def _save(model: PPO, path, **env_kwargs) -> str:
    """Save with the ``<stem>.config.yml`` that names the model's layout, as shipped models have."""
    model.save(path)
    config = {"hyperparams": {"env_kwargs": env_kwargs}}
    with open(str(path).removesuffix(".zip") + ".config.yml", "w") as f:
        yaml.safe_dump(config, f)
    return str(path)


def test_widened_policy_reads_an_extra_leader_as_absent(tmp_path):
    source = _model(2, seed=1)
    _save(source, tmp_path / "m2.zip", n_leaders=2)
    wide = _model(3, seed=2)
    load_policy_weights(wide.policy, str(tmp_path / "m2.zip"), dst_leaders=3, n_followers=3)
    obs3 = np.random.default_rng(0).uniform(-1, 1, (5, 26)).astype(np.float32)
    obs2 = np.concatenate([obs3[:, :10], obs3[:, 14:]], axis=1)  # the same agent without leader j+2
    with torch.no_grad():
        a3 = wide.policy.get_distribution(torch.as_tensor(obs3)).distribution.mean
        a2 = source.policy.get_distribution(torch.as_tensor(obs2)).distribution.mean
        v3, v2 = wide.policy.predict_values(torch.as_tensor(obs3)), source.policy.predict_values(torch.as_tensor(obs2))
    np.testing.assert_allclose(a3.numpy(), a2.numpy(), rtol=0, atol=1e-6)
    np.testing.assert_allclose(v3.numpy(), v2.numpy(), rtol=0, atol=1e-6)
    assert torch.equal(wide.policy.log_std, source.policy.log_std)


def test_same_shape_is_a_plain_copy(tmp_path):
    source = _model(2, seed=1)
    _save(source, tmp_path / "m2.zip", n_leaders=2)
    other = _model(2, seed=3)
    load_policy_weights(other.policy, str(tmp_path / "m2.zip"), dst_leaders=2, n_followers=3)
    for key, value in source.policy.state_dict().items():
        assert torch.equal(value, other.policy.state_dict()[key]), key


def test_mismatches_are_named(tmp_path):
    source = _model(2, n_followers=4)  # 26 inputs, as many as three leaders with three followers
    _save(source, tmp_path / "n4.zip", n_leaders=2, n_followers=4)
    with pytest.raises(ValueError, match="trained with 4 followers"):
        load_policy_weights(_model(3).policy, str(tmp_path / "n4.zip"), dst_leaders=3, n_followers=3)
    with pytest.raises(ValueError, match="dst_leaders"):
        widen_leader_columns(torch.zeros(4, 26), 3, 2, 3)
    with pytest.raises(ValueError, match="22 inputs"):
        widen_leader_columns(torch.zeros(4, 26), 2, 3, 3)


def test_train_init_from_starts_from_the_source(tmp_path):
    from baselines.train import RunRequest, train

    source = _model(2, seed=1)
    _save(source, tmp_path / "m2.zip", n_leaders=2)
    run = train(RunRequest("ppo", seed=0, timesteps=64, n_envs=2, run_dir=str(tmp_path / "run"), eval_episodes=1,
                           checkpoint_every=10_000, init_from=str(tmp_path / "m2.zip"),
                           env_kwargs={"n_leaders": 3, "horizon": 0.05},
                           hyperparams={"n_steps": 16, "batch_size": 32, "n_epochs": 1, "learning_rate": 0.0,
                                        "policy_kwargs": "dict(net_arch=[8, 8], log_std_init=-1.0)"}),
                progress=False)
    trained = PPO.load(f"{run}/model.zip", device="cpu")
    obs3 = np.random.default_rng(1).uniform(-1, 1, (4, 26)).astype(np.float32)
    obs2 = np.concatenate([obs3[:, :10], obs3[:, 14:]], axis=1)
    a3, _ = trained.predict(obs3, deterministic=True)
    a2, _ = source.predict(obs2, deterministic=True)
    np.testing.assert_allclose(a3, a2, atol=1e-6)  # learning rate 0: the start is the source
