"""The SB3 VecEnv adapter: SB3's contract, NaN checks, truncation bootstrapping info, PPO smoke."""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor, VecNormalize

from confine_env.sb3_vec_env import ConfineSB3VecEnv


def test_vecenv_contract():
    venv = ConfineSB3VecEnv(num_envs=6, horizon=0.1)
    venv.seed(4)
    obs = venv.reset()
    assert obs.shape == (6, 18) and obs.dtype == np.float32
    for _ in range(5):
        venv.step_async(np.random.default_rng(0).uniform(-1, 1, (6, 2)))
        obs, rew, dones, infos = venv.step_wait()
        assert rew.shape == (6,) and dones.shape == (6,) and len(infos) == 6
    assert dones.all()  # the 0.1 horizon is 5 steps
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (18,)
    np.testing.assert_allclose(obs[:, 0], venv.scenario.orbit_radius, rtol=1e-6)  # already reset: leader at its start


def test_seed_is_applied_at_next_reset():
    a, b = ConfineSB3VecEnv(num_envs=3), ConfineSB3VecEnv(num_envs=3)
    a.seed(7)
    b.seed(7)
    first = a.reset()
    np.testing.assert_array_equal(first, b.reset())
    second = a.reset()  # unseeded: each lane's stream continues, identically in both
    np.testing.assert_array_equal(second, b.reset())
    assert not np.array_equal(first, second)


def test_attr_and_method_forwarding():
    venv = ConfineSB3VecEnv(num_envs=2)
    assert venv.get_attr("scenario")[0].name == "case1"
    assert len(venv.env_method("reset", seed=0)) == 2
    assert venv.env_is_wrapped(object) == [False, False]


def test_wrappers_and_ppo_smoke_run_with_seed():
    torch.set_num_threads(1)

    def run():
        venv = VecCheckNan(VecNormalize(VecMonitor(ConfineSB3VecEnv(num_envs=16, horizon=1.0))), raise_exception=True)
        model = PPO("MlpPolicy", venv, n_steps=16, batch_size=128, n_epochs=2, seed=3, device="cpu")
        model.learn(512)
        return model.policy.state_dict()

    a, b = run(), run()
    for key in a:
        assert torch.equal(a[key], b[key]), key
