"""The batched multi-leader training path: ``ConfineSB3VecEnv(n_leaders=M)`` has one row per
(episode, leader), each row the multi-leader env's observation of that leader, the team reward and
the episode's end; a zero residual is exactly the phased open loop."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("pettingzoo")

from agents import PhasedOpenLoopLeaders  # noqa: E402
from confine_env import multi_leader_v1  # noqa: E402
from confine_env.wrappers.sb3 import ConfineSB3VecEnv  # noqa: E402


def test_rows_are_the_agents_of_each_episode():
    venv = ConfineSB3VecEnv(num_envs=3, n_leaders=2, horizon=0.2)
    venv.seed(11)
    obs = venv.reset()
    assert obs.shape == (6, 6 + 4 + 4 * 3) and venv.num_envs == 6
    envs = [multi_leader_v1.parallel_env(n_leaders=2, horizon=0.2) for _ in range(3)]
    for b, env in enumerate(envs):
        o, _ = env.reset(seed=11 + b)
        np.testing.assert_array_equal(obs[2 * b], o["leader_0"])
        np.testing.assert_array_equal(obs[2 * b + 1], o["leader_1"])
    rng = np.random.default_rng(0)
    for _ in range(10):
        act = rng.uniform(-1, 1, (6, 2))
        venv.step_async(act)
        obs, rew, dones, infos = venv.step_wait()
        for b, env in enumerate(envs):
            o, r, term, trunc, _ = env.step({"leader_0": act[2 * b], "leader_1": act[2 * b + 1]})
            assert rew[2 * b] == rew[2 * b + 1] == np.float32(r["leader_0"])
            done = term["leader_0"] or trunc["leader_0"]
            assert dones[2 * b] == dones[2 * b + 1] == done
            if done:  # SB3 autoresets in the same step: the last observation is in the info
                np.testing.assert_array_equal(infos[2 * b]["terminal_observation"], o["leader_0"])
                np.testing.assert_array_equal(infos[2 * b + 1]["terminal_observation"], o["leader_1"])
                assert infos[2 * b]["TimeLimit.truncated"] == (trunc["leader_0"] and not term["leader_0"])
                env.reset()
            else:
                np.testing.assert_array_equal(obs[2 * b], o["leader_0"])


@pytest.mark.parametrize("n_leaders", [2, 3])
def test_zero_residual_is_the_phased_open_loop(n_leaders):
    """The sanity check before any training: a residual policy that outputs exactly zero reproduces the
    phased open-loop leaders, step for step, so training starts from the baseline."""
    kw = {"n_leaders": n_leaders, "horizon": 3.0, "init_radius": 0.2}
    venv = ConfineSB3VecEnv(num_envs=4, residual=-1, residual_scale=0.5, **kw)
    venv.seed(5)
    venv.reset()
    envs = [multi_leader_v1.parallel_env(**kw) for _ in range(4)]
    for b, env in enumerate(envs):
        env.reset(seed=5 + b)
    leaders = PhasedOpenLoopLeaders.from_env(envs[0], direction=-1)
    running = [True] * 4
    for k in range(envs[0].scenario.max_steps):
        venv.step_async(np.zeros((venv.num_envs, 2)))
        obs, rew, dones, infos = venv.step_wait()
        for b, env in enumerate(envs):
            if not running[b]:
                continue
            o, r, term, trunc, _ = env.step(leaders.actions(k))
            assert rew[n_leaders * b] == np.float32(r["leader_0"])
            running[b] = not (term["leader_0"] or trunc["leader_0"])
            for j in range(n_leaders):
                got = obs[n_leaders * b + j] if running[b] else infos[n_leaders * b + j]["terminal_observation"]
                np.testing.assert_array_equal(got, o[f"leader_{j}"])
    assert not any(running)

