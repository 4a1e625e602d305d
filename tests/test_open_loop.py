"""The paper's open-loop leader: closed-form path, keep-out along the whole path, SB3 protocol."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401
from agents import OpenLoopLeader

ENV_ID = "confine_env/Confine-v0"


def test_evaluate_policy_runs():
    sb3 = pytest.importorskip("stable_baselines3.common.evaluation")
    from stable_baselines3.common.monitor import Monitor

    evaluate_policy = sb3.evaluate_policy
    env = Monitor(gym.make(ENV_ID, horizon=5.0))
    mean, std = evaluate_policy(OpenLoopLeader.from_env(env, direction=-1), env, n_eval_episodes=2)
    assert np.isfinite(mean) and mean > 0


@pytest.mark.parametrize("scenario, direction", [("case1", 1), ("case1", -1), ("case2", -1), ("pheeno", 1)])
def test_leader_is_on_the_closed_form_path_at_every_instant(scenario, direction):
    env = gym.make(ENV_ID, scenario=scenario).unwrapped
    leader = OpenLoopLeader.from_env(env, direction=direction)
    _, info = env.reset(seed=0, options={"init_radius": 0.0})
    sc = env.scenario
    R = sc.physics.R
    worst, min_chord = 0.0, np.inf
    for k in range(min(sc.max_steps, 3000)):
        _, _, term, trunc, info = env.step(leader.action(k))
        # the paper's closed form, written independently of the agent
        t = (k + 1) * sc.dt
        a = direction * sc.omega * t
        g = sc.trajectory.position(np.array([t / sc.T]))[:, 0]
        want = g + sc.orbit_radius * np.array([math.cos(a), math.sin(a)])
        worst = max(worst, float(np.max(np.abs(info["leader"] - want))) / R)
        min_chord = min(min_chord, info["leader_distance"])
        assert info["cost"] == 0.0
        if term or trunc:
            break
    assert worst < 1e-9, worst
    assert min_chord >= R


def test_chord_sags_by_the_documented_amount():
    sc = gym.make(ENV_ID).unwrapped.scenario
    sag = sc.orbit_radius * (1 - math.cos(sc.omega * sc.dt / 2))
    assert math.isclose(sc.orbit_radius - sag, sc.physics.R, rel_tol=1e-8)


def test_too_fast_orbit_raises():
    env = gym.make(ENV_ID, leader_max_speed=5.0)
    with pytest.raises(ValueError, match="leader_max_speed"):
        OpenLoopLeader.from_env(env)
    with pytest.raises(ValueError, match="direction"):
        OpenLoopLeader.from_env(gym.make(ENV_ID), direction=0)
    with pytest.raises(ValueError, match="phase"):
        OpenLoopLeader.from_env(gym.make(ENV_ID, leader_start_phase=None))


def test_batched_predict_and_episode_start():
    sc = gym.make(ENV_ID).unwrapped.scenario
    leader = OpenLoopLeader(sc, direction=-1)
    obs = np.zeros((3, 18), np.float32)
    a0, state = leader.predict(obs, None, np.ones(3, bool))
    a1, state = leader.predict(obs, state, np.array([False, True, False]))
    np.testing.assert_array_equal(a1[1], a0[1])
    np.testing.assert_array_equal(a1[0], leader.action(1))
    assert a0.dtype == np.float64  # full precision reaches the env


def test_direction_matters_in_case1():
    """Erratum 1: from rest at the target, clockwise confines in Case 1 and counter-clockwise does not."""
    from confine_env.reproduce import simulate

    cw = simulate("case1", -1, seed=0, init_radius=0.0).summary()
    ccw = simulate("case1", 1, seed=0, init_radius=0.0).summary()
    assert cw["confined"] and not ccw["confined"]


def test_residual_mode_with_zero_correction_is_the_open_loop_leader():
    plain = gym.make(ENV_ID).unwrapped
    resid = gym.make(ENV_ID, residual=-1).unwrapped
    leader = OpenLoopLeader.from_env(plain, direction=-1)
    plain.reset(seed=3)
    resid.reset(seed=3)
    for k in range(300):
        a = plain.step(leader.action(k))
        b = resid.step(np.zeros(2))
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[4]["leader"], b[4]["leader"])


def test_residual_correction_is_added_and_clipped():
    resid = gym.make(ENV_ID, residual=1, residual_scale=0.5).unwrapped
    base = OpenLoopLeader.from_env(resid, direction=1).action(0)
    resid.reset(seed=0)
    *_, info = resid.step(np.array([3.0, -0.2]))
    want = np.clip(base + 0.5 * np.array([1.0, -0.2]), -1, 1) * resid.scenario.leader_max_speed
    np.testing.assert_allclose(info["leader_velocity"], want, rtol=1e-12)
    with pytest.raises(ValueError, match="residual"):
        gym.make(ENV_ID, residual=2)
    with pytest.raises(ValueError, match="leader_start_phase"):
        gym.make(ENV_ID, residual=1, leader_start_phase=None)
