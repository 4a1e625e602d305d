"""`confine evaluate` (baselines/evaluate.py) through the envs' public API only."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.evaluate import evaluate, run_episodes


def _pettingzoo_episode(policy, seed: int, **kwargs):
    """One episode on the PettingZoo env, through its public API only: (confined, return)."""
    from confine_env import multi_leader_v1

    env = multi_leader_v1.parallel_env(**kwargs)
    obs, _ = env.reset(seed=seed)
    total, state, start, terminated = 0.0, None, np.ones(1, dtype=bool), False
    while env.agents:
        if getattr(policy, "acts_for_all_leaders", False):
            acts, state = policy.predict(obs["leader_0"][None], state=state, episode_start=start)
            acts = acts[0]
        else:
            acts, _ = policy.predict(np.stack([obs[a] for a in env.possible_agents]), deterministic=True)
        start[:] = False
        obs, rewards, terms, _, infos = env.step(dict(zip(env.possible_agents, np.asarray(acts, dtype=np.float64))))
        total += rewards["leader_0"]
        terminated = terms["leader_0"]
    return bool(infos["leader_0"]["confined"]) and not terminated, total


@pytest.mark.parametrize("spec", ["open_loop:cw", "shared_mlp"])
def test_batched_multi_leader_episodes_equal_the_pettingzoo_env(spec, tmp_path):
    """The batched evaluation of several leaders (one engine call per step, each leader acting on its
    own observation) gives exactly the episodes of the PettingZoo env."""
    pytest.importorskip("pettingzoo")
    from agents.loading import load_policy
    from confine_env.core.scenarios import make_scenario

    kwargs = {"scenario": "case1", "horizon": 2.0, "n_leaders": 2, "init_radius": 0.2}
    if spec == "shared_mlp":  # an untrained SB3 policy shared by both leaders
        pytest.importorskip("stable_baselines3")
        from stable_baselines3 import PPO

        from confine_env.wrappers.sb3 import ConfineSB3VecEnv

        PPO("MlpPolicy", ConfineSB3VecEnv(num_envs=2, **kwargs), seed=0, device="cpu").save(tmp_path / "m")
        spec = str(tmp_path / "m.zip")
    per, _, _ = run_episodes(spec, kwargs, episodes=3, seed=40)
    policy = load_policy(spec, make_scenario(**kwargs))
    for e in range(3):
        confined, total = _pettingzoo_episode(policy, 40 + e, **kwargs)
        assert per["success"][e] == confined
        # a network's float32 matmul may round differently for 2 rows than for 6: equal to 1e-6, not bitwise
        assert per["return"][e] == pytest.approx(total, rel=1e-6 if spec.endswith(".zip") else 1e-12)


def test_every_policy_kind_evaluates_on_both_envs(tmp_path):
    pytest.importorskip("pettingzoo")
    specs = ["open_loop", "open_loop:ccw:12", "zero", "random:1"]
    single = evaluate(specs, episodes=2, out=None, horizon=1.0)
    multi = evaluate(specs, episodes=2, out=None, horizon=1.0, n_leaders=2)
    assert [r.policy for r in single] == specs
    assert [r.policy for r in multi] == [f"{s} (M=2)" for s in specs]
    assert all(np.isfinite(r.mean_return) for r in single + multi)


def test_planner_options_without_a_planning_policy_are_an_error():
    from baselines.evaluate import evaluate

    with pytest.raises(ValueError, match="no policy spec plans"):
        evaluate(["open_loop"], episodes=2, out=None, planner={"horizon": 6.0})


def test_finished_lanes_rest_while_the_batch_plays_on(monkeypatch):
    """A lane whose episode has ended restarts from rest at the target with its policy restarted
    (the open loop's step count too), so it costs a few substeps per step. Before, it restarted from
    a fresh draw with the open loop still counting from the old episode: its leaders dived through
    the followers again and again, some 200 substeps per step, and the phased M = 3 evaluation from
    the 0.4 ball took minutes instead of seconds (with the same results)."""
    from confine_env.core.episodes import EpisodeBatch

    counts, ended = [], []
    step = EpisodeBatch.step

    def counting_step(self, actions):
        out = step(self, actions)
        counts.append(self.engine.substeps.copy())
        ended.append(out.terminated | out.truncated)
        return out

    monkeypatch.setattr(EpisodeBatch, "step", counting_step)
    kwargs = {"scenario": "case1", "horizon": 5.0, "n_leaders": 3, "init_radius": 0.4}
    per, _, _ = run_episodes("open_loop:cw", kwargs, episodes=20, seed=10_000)
    counts, ended = np.array(counts), np.array(ended)
    after_end = np.cumsum(ended, axis=0) - ended > 0  # steps after each lane's first end
    assert after_end.sum() > 500, after_end.sum()  # most lanes end early (the phased three confine 2% from 0.4)
    assert counts[after_end].mean() < 10, counts[after_end].mean()


def test_a_planner_plays_on_after_some_lanes_have_ended():
    """A planner checks that the observation it is given is its engine's state; the lanes that
    ended and were restarted at rest must be observed as they are now."""
    kwargs = {"scenario": "case1", "horizon": 0.6, "n_leaders": 3, "init_radius": 0.4}
    per, _, _ = run_episodes("plan:open_loop:cw", kwargs, episodes=4, seed=10_000,
                             planner={"candidates": 3, "horizon": 0.1, "period": 2})
    assert per["success"].shape == (4,)
