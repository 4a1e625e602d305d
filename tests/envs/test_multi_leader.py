"""The PettingZoo multi-leader env: PettingZoo's API, seed, cycle, render and state tests, with
zero warnings; pickling; seeding; the kernel's sum over leaders against DOP853."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import (  # noqa: E402
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
    state_test,
)

from confine_env import multi_leader_v1  # noqa: E402
from confine_env.core import kernels  # noqa: E402
from confine_env.core.params import Physics  # noqa: E402


def _no_warnings(fn, *args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn(*args, **kwargs)
    assert [str(w.message) for w in caught] == []


def test_parallel_api():
    _no_warnings(parallel_api_test, multi_leader_v1.parallel_env(n_leaders=3), num_cycles=200)


def test_parallel_seed():
    _no_warnings(parallel_seed_test, lambda: multi_leader_v1.parallel_env(n_leaders=2), num_cycles=50)


def test_max_cycles():
    _no_warnings(max_cycles_test, multi_leader_v1)


def test_aec_api_seed_and_render(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    _no_warnings(api_test, multi_leader_v1.env(n_leaders=2), num_cycles=50)
    _no_warnings(seed_test, lambda: multi_leader_v1.env(n_leaders=2), num_cycles=50)
    _no_warnings(render_test, lambda render_mode=None: multi_leader_v1.env(render_mode=render_mode))


def test_state():
    _no_warnings(state_test, multi_leader_v1.env(n_leaders=2), multi_leader_v1.parallel_env(n_leaders=2))


def test_spaces_are_the_same_objects():
    env = multi_leader_v1.parallel_env(n_leaders=2)
    assert env.observation_space("leader_0") is env.observation_space("leader_0")
    assert env.action_space("leader_1") is env.action_space("leader_1")
    assert env.state_space is env.state_space


def test_the_space_dicts_pettingzoo_declares_are_set_for_every_agent():
    env = multi_leader_v1.parallel_env(n_leaders=3)
    assert sorted(env.observation_spaces) == sorted(env.action_spaces) == sorted(env.possible_agents)
    for agent in env.possible_agents:
        assert env.observation_spaces[agent] is env.observation_space(agent)
        assert env.action_spaces[agent] is env.action_space(agent)
    aec = multi_leader_v1.env(n_leaders=2)  # the AEC form forwards them
    assert aec.observation_spaces["leader_1"] is aec.observation_space("leader_1")


def test_pickle_and_bit_identical_seeding():
    a, b = multi_leader_v1.parallel_env(n_leaders=2), multi_leader_v1.parallel_env(n_leaders=2)
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(20):
        act = {agent: rng.uniform(-0.3, 0.3, 2) for agent in a.agents}
        ra, rb = a.step(act), b.step(act)
        for agent in ra[0]:
            np.testing.assert_array_equal(ra[0][agent], rb[0][agent])
    assert a.agents  # still running
    clone = pickle.loads(pickle.dumps(a))
    act = {agent: np.array([0.2, -0.1]) for agent in a.agents}
    np.testing.assert_array_equal(a.step(act)[0]["leader_1"], clone.step(act)[0]["leader_1"])


def test_leaders_start_phased_and_share_the_reward():
    env = multi_leader_v1.parallel_env(n_leaders=4)
    env.reset(seed=0)
    rel = env.engine.leader[:, :, 0].T - env.engine.target_pos[:, 0]
    angles = np.sort(np.mod(np.arctan2(rel[:, 1], rel[:, 0]), 2 * np.pi))
    np.testing.assert_allclose(np.diff(angles), np.pi / 2, atol=1e-12)
    _, rewards, _, _, infos = env.step({agent: np.zeros(2) for agent in env.agents})
    assert len(set(rewards.values())) == 1 and set(infos["leader_0"]) >= {"cost", "confined"}


def test_forces_of_several_leaders_add_up():
    """The kernel's derivative with two leaders is the sum of the one-leader derivatives (less one
    damping term): the sum over leaders, checked against the one-leader path already tested."""
    rng = np.random.default_rng(3)
    fol = np.ascontiguousarray(rng.uniform(-0.3, 0.3, (4, 3, 5)))
    leaders = np.ascontiguousarray(rng.uniform(0.8, 1.5, (2, 2, 5)))
    args = kernels.kernel_args(Physics(), 3, 1e-10, 1e-10)
    both = kernels.follower_derivative(fol, leaders, args)
    one = kernels.follower_derivative(fol, np.ascontiguousarray(leaders[:, 0]), args)
    two = kernels.follower_derivative(fol, np.ascontiguousarray(leaders[:, 1]), args)
    damping = -Physics().k * fol[2:4]
    np.testing.assert_allclose(both[2:4], one[2:4] + two[2:4] - damping, rtol=1e-12, atol=1e-12)


def test_bad_actions_raise():
    env = multi_leader_v1.parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="leader_0"):
        env.step({"leader_0": np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match="unknown"):
        env.step({"leader_9": np.zeros(2)})


def test_phased_open_loop_leaders_follow_their_paths_and_keep_out():
    from agents import PhasedOpenLoopLeaders

    env = multi_leader_v1.parallel_env(n_leaders=3, horizon=5.0)
    leaders = PhasedOpenLoopLeaders.from_env(env, direction=-1)
    env.reset(seed=0)
    k = 0
    while env.agents:
        _, _, _, _, infos = env.step(leaders.actions(k))
        k += 1
        t = k * env.scenario.dt
        for j, leader in enumerate(leaders.leaders):
            np.testing.assert_allclose(env.engine.leader[:, j, 0], leader.leader_position(t)[:, 0], atol=1e-9)
        assert all(info["cost"] == 0.0 for info in infos.values())


def _phased_episode(n_leaders, seed, direction, options=None, **kw):
    """One multi-leader episode of the phased open-loop leaders: (success, return, per-step follower
    distances / R, keep-out violation time)."""
    from agents import PhasedOpenLoopLeaders

    env = multi_leader_v1.parallel_env(n_leaders=n_leaders, **kw)
    leaders = PhasedOpenLoopLeaders.from_env(env, direction=direction)
    env.reset(seed=seed, options=options)
    sc, k, total, errs, violation, terminated = env.scenario, 0, 0.0, [], 0.0, False
    while env.agents:
        _, rewards, terms, _, infos = env.step(leaders.actions(k))
        k += 1
        info = infos["leader_0"]
        total += rewards["leader_0"]
        errs.append(np.linalg.norm(info["followers"][:, :2] - info["target"], axis=1) / sc.physics.R)
        violation += sc.dt * max(i["cost"] for i in infos.values())
        terminated = terms["leader_0"]
    return bool(info["confined"]) and not terminated, total, np.array(errs), violation


def test_roa_with_several_leaders_matches_multi_leader_episodes():
    """The batched ROA estimator with M = 2 phased leaders agrees draw by draw with episodes of the
    PettingZoo env started from the same draws, and the radius decides some draws each way."""
    from agents import PhasedOpenLoopLeaders
    from confine_env import make_scenario
    from confine_env.analysis.roa import Execution, confinement_probability
    from confine_env.core.engine import sample_followers

    sc = make_scenario("case1", n_leaders=2, horizon=5.0)
    res = confinement_probability(sc, PhasedOpenLoopLeaders(sc, direction=-1), 0.15, samples=12, seed=4,
                                  execution=Execution(batch_size=5))
    rng = np.random.default_rng(4)
    center = sc.trajectory.position(np.zeros(1))[:, 0]
    wins = [_phased_episode(2, 0, -1, {"followers": sample_followers([rng], sc.n_followers, 0.15, center)[0]},
                            horizon=5.0)[0] for _ in range(12)]
    assert res.successes == sum(wins) and res.samples == 12
    assert 0 < res.successes < 12


def test_evaluate_on_the_multi_leader_env_reports_the_episodes_metrics(tmp_path):
    """``evaluate(..., n_leaders=2)``: every metric in the rows, results.json and table.md is the one
    computed here from PettingZoo episodes with the same seeds (10000, 10001, 10002)."""
    pytest.importorskip("stable_baselines3")
    import json

    from baselines.evaluate import evaluate, format_table
    from confine_env.analysis.stats import wilson_interval

    rows = evaluate(["open_loop:cw", "open_loop:ccw"], episodes=3, out=str(tmp_path), n_leaders=2, horizon=2.0)
    assert [r.policy for r in rows] == ["open_loop:cw (M=2)", "open_loop:ccw (M=2)"]
    for row, direction in zip(rows, (-1, 1)):
        eps = [_phased_episode(2, 10_000 + e, direction, horizon=2.0) for e in range(3)]
        wins = sum(e[0] for e in eps)
        returns = np.array([e[1] for e in eps])
        assert (row.episodes, row.success_rate) == (3, wins / 3)
        assert (row.success_ci_low, row.success_ci_high) == pytest.approx(wilson_interval(wins, 3))
        assert row.mean_return == pytest.approx(returns.mean(), rel=1e-12)
        assert row.std_return == pytest.approx(returns.std(), rel=1e-9, abs=1e-12)
        assert row.mean_tracking_error == pytest.approx(np.mean([e[2].mean() for e in eps]), rel=1e-12)
        assert row.max_tracking_error == pytest.approx(np.mean([e[2].max() for e in eps]), rel=1e-12)
        assert row.keepout_violation_time == pytest.approx(np.mean([e[3] for e in eps]), abs=1e-12)
    assert rows[0].mean_tracking_error != rows[1].mean_tracking_error
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["episodes"] == 3 and saved["seed"] == 10_000
    assert [r["mean_return"] for r in saved["results"]] == [r.mean_return for r in rows]
    assert (tmp_path / "table.md").read_text() == format_table(rows) + "\n"


def test_shared_policy_ppo_with_a_seed_is_reproducible():
    pytest.importorskip("supersuit")
    torch = pytest.importorskip("torch")
    from baselines.shared_policy import train_shared

    a = train_shared(n_leaders=2, timesteps=512, seed=3, n_copies=2, horizon=1.0)
    b = train_shared(n_leaders=2, timesteps=512, seed=3, n_copies=2, horizon=1.0)
    for key, value in a.policy.state_dict().items():
        assert torch.equal(value, b.policy.state_dict()[key]), key


def test_residual_with_zero_correction_is_the_phased_open_loop():
    from agents import PhasedOpenLoopLeaders

    plain = multi_leader_v1.parallel_env(n_leaders=3, horizon=2.0)
    resid = multi_leader_v1.parallel_env(n_leaders=3, horizon=2.0, residual=-1)
    leaders = PhasedOpenLoopLeaders.from_env(plain, direction=-1)
    plain.reset(seed=2)
    resid.reset(seed=2)
    for k in range(50):
        a = plain.step(leaders.actions(k))
        b = resid.step({agent: np.zeros(2) for agent in resid.agents})
        for agent in a[0]:
            np.testing.assert_array_equal(a[0][agent], b[0][agent])


def test_reset_options_place_every_leader():
    """``options["leader"]`` of shape (M, 2) puts leader j at row j; another shape is an error."""
    engine_env = multi_leader_v1.parallel_env(n_leaders=3)
    where = np.array([[3.5, 0.0], [2.0, 1.6], [0.4, -0.3]])
    _, infos = engine_env.reset(seed=0, options={"leader": where})
    np.testing.assert_array_equal(engine_env.engine.leader[:, :, 0].T, where)
    # the nearest leader is the lane's leader distance; no leader has a keep-out cost yet
    assert infos["leader_0"]["leader_distance"] == pytest.approx(np.hypot(*(where - [2.0, 0.0]).T).min(), rel=1e-12)
    assert [infos[a]["cost"] for a in ("leader_0", "leader_1", "leader_2")] == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"options\['leader'\] must have shape \(3, 2\)"):
        engine_env.reset(seed=0, options={"leader": where[:2]})
