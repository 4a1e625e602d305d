"""The single env as a Gymnasium env: the env checkers, seeding, pickling, the episode's start,
info and end, and the documented observation."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import confine_env  # noqa: F401
from confine_env.core.engine import reason_name
from confine_env.envs.single import ConfineEnv

ENV_ID = "confine_env/Confine-v0"


def _rollout(env, seed, n=200):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        out.append(np.concatenate([obs, [r], info["followers"].ravel()]))
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out

@pytest.mark.parametrize("kwargs", [{}, {"scenario": "case2"}, {"scenario": "pheeno"},
                                    {"observation_encoding": "sorted"}])
def test_gymnasium_check_env_has_no_warnings(kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(ENV_ID, **kwargs)
        check_env(env.unwrapped)
        env.reset(seed=0)
        for _ in range(5):  # passive checker runs on the wrapped env
            env.step(env.action_space.sample())
        env.close()
    assert [str(w.message) for w in caught] == []

def test_sb3_check_env_has_no_warnings_but_its_float32_recommendation():
    """The action space is float64 by design (tests/envs/test_action_dtype.py); SB3 recommends
    float32 for it and has nothing else to say."""
    sb3_check_env = pytest.importorskip("stable_baselines3.common.env_checker").check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(gym.make(ENV_ID).unwrapped, warn=True)
    assert [str(w.message) for w in caught] == [
        "Your action space has dtype float64, we recommend using np.float32 to avoid cast errors."]

def test_default_is_case1():
    sc = gym.make(ENV_ID).unwrapped.scenario
    assert (sc.name, sc.physics.alpha, sc.leader.omega, sc.n_followers) == ("case1", 10.0, 10.0, 3)

def test_same_seed_bit_identical_rollouts():
    a = _rollout(gym.make(ENV_ID), 7, 400)
    b = _rollout(gym.make(ENV_ID), 7, 400)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = _rollout(gym.make(ENV_ID), 8, 10)
    assert not np.array_equal(a[0], c[0])

def test_pickle_round_trip_preserves_state():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=3)
    for _ in range(20):
        env.step(np.array([0.3, -0.2]))
    env.render()
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(30):
        a = np.array([-0.5, 0.7])
        x, y = env.step(a), clone.step(a)
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4]
    assert clone.render().shape == env.render().shape

def test_reset_options_set_the_state():
    env = gym.make(ENV_ID).unwrapped
    followers = np.array([[2.1, 0.0, 0.0, 0.1], [1.9, 0.1, 0.0, 0.0], [2.0, -0.1, 0.05, 0.0]])
    _, info = env.reset(seed=0, options={"followers": followers, "leader": [3.2, 0.0]})
    np.testing.assert_array_equal(info["followers"], followers)
    np.testing.assert_array_equal(info["leader"], [3.2, 0.0])
    _, info = env.reset(seed=0, options={"init_radius": 0.0})
    np.testing.assert_allclose(info["followers"], [[2.0, 0.0, 0.0, 0.0]] * 3)

def test_initial_states_fill_the_4_ball():
    env = gym.make(ENV_ID, n_followers=2000, init_radius=0.5).unwrapped
    _, info = env.reset(seed=0)
    e = info["followers"] - np.array([2.0, 0.0, 0.0, 0.0])
    r = np.linalg.norm(e, axis=1)
    assert r.max() <= 0.5
    # uniform in a 4-ball: P(r < s) = (s / r0)^4
    assert abs(np.mean(r < 0.5 * 0.5 ** 0.25) - 0.5) < 0.05
    assert abs(e.mean(axis=0)).max() < 0.02

def test_info_carries_the_physical_state():
    env = gym.make(ENV_ID).unwrapped
    _, info = env.reset(seed=0)
    sc = env.scenario
    np.testing.assert_allclose(info["target"], [2.0, 0.0])
    np.testing.assert_allclose(np.linalg.norm(info["leader"] - info["target"]), sc.orbit_radius)
    a = np.array([0.2, 0.4])
    obs, _, _, _, info = env.step(a)
    for key in ("t", "followers", "leader", "leader_velocity", "target", "confined", "cost"):
        assert key in info
    assert info["followers"].shape == (3, 4) and info["leader"].shape == (2,)
    np.testing.assert_allclose(info["leader_velocity"], a * sc.leader.max_speed)
    np.testing.assert_allclose(info["t"], sc.dt)
    theta = 2 * np.pi * sc.dt / sc.T
    np.testing.assert_allclose(info["target"], [2 * np.cos(theta), 2 * np.sin(theta)])
    np.testing.assert_allclose(obs[0:2], (info["leader"] - info["target"]) / sc.physics.R, rtol=1e-6)
    np.testing.assert_allclose(obs[6:8], (info["followers"][0, :2] - info["target"]), rtol=1e-5, atol=1e-7)

def _chord_distance(a, b):
    """Closest approach to the origin of the segment [a, b], by dense sampling (1e-7 resolution)."""
    s = np.linspace(0.0, 1.0, 2_000_001)[:, None]
    return float(np.min(np.linalg.norm(a + s * (b - a), axis=1)))

def test_keepout_cost_and_confined_flag():
    """A leader step along its orbit costs nothing; one straight through the target costs 1, clears
    ``confined`` for good, and the reward is exactly the documented formula, keep-out term included."""
    env = gym.make(ENV_ID, keepout_penalty=2.0, tracking_penalty=0.5).unwrapped
    _, info = env.reset(seed=0)
    R = env.scenario.physics.R

    def expected(info):
        d = np.linalg.norm(info["followers"][:, :2] - info["target"], axis=1)
        return (d < R).mean() - np.minimum(np.maximum(d / R - 1, 0), 2).mean() - 0.5 * np.minimum(d / R, 3).mean() \
            - 2.0 * info["cost"]

    start = info["leader"] - info["target"]
    _, r, _, _, info = env.step(np.array([0.0, -1.0]))  # tangential at phase 0: stays outside R
    assert info["cost"] == 0.0 and info["confined"]
    assert r == pytest.approx(expected(info), abs=1e-12) and 1.0 - 0.5 * 0.2 < r < 1.0
    assert info["leader_distance"] == pytest.approx(_chord_distance(start, info["leader"] - info["target"]), abs=1e-6)
    start = info["leader"] - info["target"]
    _, r, _, _, info = env.step(np.array([-1.0, 1.0]))  # towards the target: the chord passes within R
    assert info["cost"] == 1.0 and not info["confined"]
    assert info["leader_distance"] == pytest.approx(_chord_distance(start, info["leader"] - info["target"]), abs=1e-6)
    assert info["leader_distance"] < R
    assert r == pytest.approx(expected(info), abs=1e-12) and 1.0 - 0.5 * 0.2 - 2.0 < r < 1.0 - 2.0
    env.step(np.array([1.0, 0.0]))  # back out: this chord starts inside R
    _, r, _, _, info = env.step(np.array([1.0, 0.0]))  # outside again: no cost, but confined stays False
    assert info["cost"] == 0.0 and not info["confined"] and r == pytest.approx(expected(info), abs=1e-12)

def test_escape_terminates_with_reason():
    env = gym.make(ENV_ID, n_followers=1).unwrapped
    env.reset(seed=0, options={"followers": [[2.0, 0.0, 3.0, 0.0]]})
    for _ in range(500):
        obs, r, term, trunc, info = env.step(np.zeros(2))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        if term:
            break
    assert term and reason_name(info["termination_reason"]) == "follower_escaped"
    assert np.linalg.norm(info["followers"][0, :2] - info["target"]) > 3.0

def test_truncates_at_the_horizon():
    env = gym.make(ENV_ID, horizon=1.0).unwrapped
    env.reset(seed=0)
    n = 0
    while True:
        *_, trunc, info = env.step(np.zeros(2))
        n += 1
        if trunc:
            break
    assert n == 50 and abs(info["t"] - 1.0) < 1e-9

def test_sorted_encoding_is_permutation_invariant():
    env = gym.make(ENV_ID, observation_encoding="sorted").unwrapped
    f = np.array([[2.1, 0.0, 0.0, 0.1], [1.9, 0.3, 0.0, 0.0], [2.0, -0.05, 0.05, 0.0]])
    o1, _ = env.reset(options={"followers": f})
    o2, _ = env.reset(options={"followers": f[[2, 0, 1]]})
    np.testing.assert_array_equal(o1, o2)
    d = np.linalg.norm(o1[6:].reshape(3, 4)[:, :2], axis=1)
    assert np.all(np.diff(d) <= 0)

def test_terminate_on_violation():
    env = gym.make(ENV_ID, terminate_on_violation=True).unwrapped
    env.reset(seed=0)
    *_, term, _, info = env.step(np.array([-1.0, 0.0]))  # the leader's chord crosses the R disc
    assert term and reason_name(info["termination_reason"]) == "confinement_violated"
    with pytest.raises(ValueError, match="terminate_on_violation"):
        ConfineEnv(terminate_on_violation="yes")

@pytest.mark.parametrize("source", ["docstring", "docs"])
def test_observation_table_matches_the_space(source):
    """The spec's Observation Space table (and its copy in docs/environment.md) gives every entry's bounds; check them
    for N = 3."""
    import re
    from pathlib import Path

    text = ConfineEnv.__doc__
    if source == "docs":
        readme = (Path(__file__).resolve().parents[2] / "docs" / "environment.md").read_text()
        text = readme.split("<!-- observation-table:begin -->")[1].split("<!-- observation-table:end -->")[0]
    space = ConfineEnv().observation_space
    rows = re.findall(r"^\s*\| ([0-9i +,]+) \| [^|]+ \| (-?[0-9.]+) \| (-?[0-9.]+) \|$", text, re.M)
    covered = set()
    for num, lo, hi in rows:
        for expr in num.split(","):
            for i in range(3):
                idx = eval(expr.strip().replace("i", "*" + str(i)) if "i" in expr else expr)  # "6 + 4i"
                assert space.low[idx] == float(lo) and space.high[idx] == float(hi), (expr, idx)
                covered.add(idx)
    assert covered == set(range(space.shape[0]))

def test_integration_failure_ends_the_episode_and_keeps_the_state():
    """A follower close to the leader with a budget of 50 substeps (it needs about 100): the
    integrator cannot meet its tolerance, so the step ends the episode with reason
    integration_failed, time, followers, leader and observation stay those of the step's start, and
    nothing is NaN. The vector env fails only that lane."""
    from confine_env.envs.vector import ConfineVectorEnv

    close = [[3.0, 0.0, 0.0, 0.0], [2.0, 0.1, 0.0, 0.0]]  # follower 0 is 0.5 from the leader at (3.5, 0)
    env = ConfineEnv(n_followers=2, max_substeps=50)
    obs0, info0 = env.reset(seed=0, options={"followers": close, "leader": [3.5, 0.0]})
    obs, r, term, trunc, info = env.step(np.array([0.3, 0.2]))
    assert term and not trunc and reason_name(info["termination_reason"]) == "integration_failed"
    np.testing.assert_array_equal(obs, obs0)
    for key in ("t", "followers", "leader", "leader_velocity", "target"):
        np.testing.assert_array_equal(info[key], info0[key], err_msg=key)
    assert np.isfinite(r) and np.all(np.isfinite(obs))
    ok = ConfineEnv(n_followers=2)  # the same start with the default substep budget integrates
    ok.reset(seed=0, options={"followers": close, "leader": [3.5, 0.0]})
    *_, ok_info = ok.step(np.array([0.3, 0.2]))
    assert ok_info["termination_reason"] == 0 and ok_info["t"] > 0 and ok_info["substeps"] > 1
    venv = ConfineVectorEnv(num_envs=2, n_followers=2, max_substeps=50)
    venv.reset(seed=0)
    venv.reset(options={"reset_mask": np.array([False, True]), "followers": close, "leader": [3.5, 0.0]})
    _, _, vterm, _, vinfo = venv.step(np.zeros((2, 2)))
    assert vterm.tolist() == [False, True] and vinfo["termination_reason"].tolist() == [0, 2]
    assert vinfo["t"][0] > 0 and vinfo["t"][1] == 0

def test_a_reset_clears_the_last_steps_outcome_in_every_lane():
    """After steps that used substeps, moved the leader and ended an episode, reset lanes report
    t = 0, no substeps, no cost, no reason and a leader velocity of zero."""
    from confine_env.envs.vector import ConfineVectorEnv

    venv = ConfineVectorEnv(3, autoreset_mode="Disabled")
    venv.reset(seed=0)
    for _ in range(3):
        _, _, term, trunc, info = venv.step(np.array([[1.0, 0.0], [-1.0, -1.0], [0.0, 1.0]]))
    assert (info["substeps"] > 0).all() and np.abs(info["leader_velocity"]).max() > 0
    _, info = venv.reset(seed=1)
    np.testing.assert_array_equal(info["substeps"], 0)
    np.testing.assert_array_equal(info["t"], 0.0)
    np.testing.assert_array_equal(info["leader_velocity"], 0.0)
    np.testing.assert_array_equal(info["termination_reason"], 0)
    np.testing.assert_array_equal(info["cost"], 0.0)
