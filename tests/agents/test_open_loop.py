"""The paper's open-loop leader: closed-form path, keep-out along the whole path, SB3 protocol."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401
from agents import OpenLoopLeader

ENV_ID = "confine_env/Confine-v0"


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
        a = direction * sc.leader.omega * t
        g = sc.trajectory.position(np.array([t / sc.T]))[:, 0]
        want = g + sc.orbit_radius * np.array([math.cos(a), math.sin(a)])
        worst = max(worst, float(np.max(np.abs(info["leader"] - want))) / R)
        min_chord = min(min_chord, info["leader_distance"])
        assert info["cost"] == 0.0
        if term or trunc:
            break
    assert worst < 1e-9, worst
    assert min_chord >= R


@pytest.mark.parametrize("scenario, omega", [("case1", 10.0), ("case1", 14.5), ("pheeno", None)])
def test_orbit_chords_graze_R_and_never_enter_it(scenario, omega):
    """The open-loop leader's chords, sampled densely (not the sag formula): each chord of the default
    orbit comes within R of the (moving) target to 1e-6 R and never closer, so the orbit radius is
    the smallest that keeps the Definition's keep-out; a 0.1% smaller orbit enters the R disc."""
    kw = {} if omega is None else {"omega": omega, "leader_max_speed": 30.0}
    env = gym.make(ENV_ID, scenario=scenario, **kw).unwrapped
    sc = env.scenario
    R = sc.physics.R
    s = np.linspace(0.0, 1.0, 20001)[:, None, None]
    for radius, grazes in ((sc.orbit_radius, True), (0.999 * sc.orbit_radius, False)):
        leader = OpenLoopLeader(sc, direction=-1, radius=radius)
        _, info = env.reset(seed=0, options={"leader": leader.leader_position(0.0)[:, 0]})
        rel = [info["leader"] - info["target"]]
        for k in range(40):  # the leader and target positions the env produces
            *_, info = env.step(leader.action(k))
            rel.append(info["leader"] - info["target"])
        rel = np.array(rel)
        a, b = rel[:-1], rel[1:]  # each chord's ends, relative to the target
        closest = np.min(np.linalg.norm(a[None] + s * (b - a)[None], axis=2), axis=0) / R
        if grazes:
            assert np.all(closest >= 1.0 - 1e-9) and np.all(closest < 1.0 + 1e-6), closest
        else:
            assert np.all(closest < 1.0)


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
    from baselines.reproduce import simulate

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
    want = np.clip(base + 0.5 * np.array([1.0, -0.2]), -1, 1) * resid.scenario.leader.max_speed
    np.testing.assert_allclose(info["leader_velocity"], want, rtol=1e-12)
    with pytest.raises(ValueError, match="residual"):
        gym.make(ENV_ID, residual=2)
    with pytest.raises(ValueError, match="leader_start_phase"):
        gym.make(ENV_ID, residual=1, leader_start_phase=None)


def _episode(env, act, seed: int = 0):
    """One full episode; ``act(k, obs)`` gives the action. Returns (last info, return, steps)."""
    obs, info = env.reset(seed=seed)
    total = 0.0
    for k in range(env.unwrapped.scenario.max_steps):
        obs, reward, term, trunc, info = env.step(act(k, obs))
        total += reward
        if term or trunc:
            break
    return info, total, k + 1


def test_predict_without_state_plays_the_paper_leader():
    """The SB3 tutorial loop (``action, _ = model.predict(obs)``, no state passed back) plays the
    step-indexed leader's episode exactly: `confine reproduce`'s case1 cw row (seed 0) confines."""
    env = gym.make(ENV_ID)
    leader = OpenLoopLeader.from_env(env, direction=-1)
    indexed = _episode(env, lambda k, obs: leader.action(k))
    stateless = _episode(env, lambda k, obs: leader.predict(obs)[0])
    assert indexed[0]["confined"] and stateless[0]["confined"]
    assert stateless[1:] == indexed[1:]  # the same return over the same full horizon
    np.testing.assert_array_equal(stateless[0]["followers"], indexed[0]["followers"])
    err = np.linalg.norm(stateless[0]["followers"][:, :2] - stateless[0]["target"], axis=1).max()
    assert err < 1.0


def test_evaluate_policy_gives_the_paper_result():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: Monitor(gym.make(ENV_ID))])
    venv.seed(0)
    ends = []

    def record(local, _globals):
        if local["dones"][local["i"]]:
            ends.append(local["info"]["confined"])

    returns, lengths = evaluate_policy(OpenLoopLeader.from_env(venv.envs[0], direction=-1), venv,
                                       n_eval_episodes=1, return_episode_rewards=True, callback=record)
    env = gym.make(ENV_ID)
    leader = OpenLoopLeader.from_env(env, direction=-1)
    _, total, steps = _episode(env, lambda k, obs: leader.action(k))
    assert ends == [True]
    assert lengths == [steps] and returns[0] == pytest.approx(total, rel=1e-6)


def test_predict_without_state_off_the_path_raises():
    env = gym.make(ENV_ID)
    leader = OpenLoopLeader.from_env(env, direction=-1)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(leader.action(0))
    bumped = obs.copy()
    bumped[0] += 1e-3  # the leader is not where the path puts it at any step
    with pytest.raises(ValueError, match="on no step of the open-loop path"):
        leader.predict(bumped)
    with pytest.raises(ValueError, match="state"):
        OpenLoopLeader.from_env(env, direction=1).predict(obs)  # the other direction's path


def test_phased_leaders_predict_without_state():
    pytest.importorskip("pettingzoo")
    from agents import PhasedOpenLoopLeaders
    from confine_env import multi_leader_v1

    env = multi_leader_v1.parallel_env(n_leaders=3, horizon=2.0)
    leaders = PhasedOpenLoopLeaders.from_env(env, direction=-1)
    obs, _ = env.reset(seed=0)
    k = 0
    while env.agents:
        actions, _ = leaders.predict(obs["leader_0"])  # leader 0's view locates the step for all
        want = leaders.actions(k)
        for j, agent in enumerate(env.possible_agents):
            np.testing.assert_array_equal(actions[j], want[agent])
        obs, *_ = env.step(want)
        k += 1
    assert k == env.scenario.max_steps


def test_open_loop_actions_validate_omega_and_radius():
    """omega in [0, pi / dt) and a finite radius > 0; at omega = 0 the leader only follows the target."""
    from confine_env import make_scenario
    from confine_env.core.open_loop_path import open_loop_actions

    sc = make_scenario("case1", horizon=1.0)
    g = sc.trajectory.position(np.arange(sc.max_steps + 1) * sc.dt / sc.T)
    np.testing.assert_allclose(open_loop_actions(sc, omega=0.0, phase=0.0),
                               np.diff(g, axis=1).T / sc.dt / sc.leader.max_speed, rtol=1e-9, atol=1e-12)
    assert np.abs(open_loop_actions(sc, omega=1e-3, phase=0.0)).max() > 0
    for omega in (-1e-9, -1.0, float("nan"), float("inf"), math.pi / sc.dt, 2 * math.pi / sc.dt):
        with pytest.raises(ValueError, match="omega must be in"):
            open_loop_actions(sc, omega=omega, phase=0.0)
    for radius in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="radius must be a finite number > 0"):
            open_loop_actions(sc, phase=0.0, radius=radius)
    target = np.diff(g, axis=1).T / sc.dt / sc.leader.max_speed  # the orbit's part scales with the radius
    np.testing.assert_allclose(open_loop_actions(sc, phase=0.0, radius=1e-3) - target,
                               (open_loop_actions(sc, phase=0.0, radius=2e-3) - target) / 2, rtol=1e-7, atol=1e-12)


@pytest.mark.parametrize("turns", [1.0, -1.0])  # the target's sense decides which sign is the largest component
def test_a_speed_bound_at_the_orbits_largest_component_is_admissible_and_clipped(turns):
    """The secant's largest component relative to the bound may exceed 1 by 1e-12 (rounding): such an
    orbit is accepted and its actions are clipped into the box; 1e-11 beyond, or 1.5 x, it is refused."""
    from confine_env import make_scenario
    from confine_env.core.open_loop_path import open_loop_actions
    from confine_env.core.trajectories import Circle

    kw = {"horizon": 2.0, "trajectory": Circle(radius=2.0, turns=turns)}
    top = np.abs(open_loop_actions(make_scenario("case1", **kw), phase=0.0)).max() * 15.0
    a = open_loop_actions(make_scenario("case1", leader_max_speed=top * (1 - 1e-13), **kw), phase=0.0)
    extreme = 1.0 if turns > 0 else -1.0
    assert np.abs(a).max() == 1.0 and extreme in a  # clipped exactly onto the bound
    for vmax in (top * (1 - 1e-11), top / 1.5):
        with pytest.raises(ValueError, match="above leader_max_speed"):
            open_loop_actions(make_scenario("case1", leader_max_speed=vmax, **kw), phase=0.0)


def test_residual_mode_applies_the_open_loop_on_a_one_step_episode():
    """A horizon of one control step still has an open-loop base (one action): a zero correction
    moves the leader with the open loop's first velocity, not at rest."""
    from confine_env.core.engine import BatchEngine
    from confine_env.core.open_loop_path import open_loop_actions
    from confine_env.core.scenarios import make_scenario

    sc = make_scenario("case1", residual=-1, horizon=0.02)
    assert sc.max_steps == 1
    engine = BatchEngine(sc, 1)
    engine.reset(np.zeros(1, dtype=np.int64), [np.random.default_rng(0)])
    engine.step(np.zeros((1, 2)))
    base = open_loop_actions(sc, phase=0.0, direction=-1)[0]
    np.testing.assert_allclose(engine.leader_vel[:, 0, 0], base * sc.leader.max_speed, rtol=1e-12)
    assert np.abs(base).max() > 0.1
    strong = BatchEngine(make_scenario("case1", residual=-1, horizon=0.02, residual_scale=2.0), 1)
    for sign in (1.0, -1.0):  # base +- 2 leaves the box in both components: clipped to the bound
        strong.reset(np.zeros(1, dtype=np.int64), [np.random.default_rng(0)])
        strong.step(np.full((1, 2), sign))
        assert np.abs(base + 2.0 * sign).min() > 1.0
        np.testing.assert_allclose(strong.leader_vel[:, 0, 0], np.full(2, sign * sc.leader.max_speed), rtol=1e-12)
