"""Observation values, entry by entry, against formulas written here independently of
``confine_env.core.observations``: for every encoding, the single env, the vector env, each agent of the
multi-leader env and its ``state()``, with a moving target, non-zero follower velocities and R != 1;
and every entry inside the bounds its space declares, in all three envs."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401
from confine_env.envs.single import ConfineEnv
from confine_env.envs.vector import ConfineVectorEnv

ENV_ID = "confine_env/Confine-v0"


def _expected(info_followers, leaders, leader_vels, target, target_vel, sc, j=0, sort=False):
    """Agent j's observation from physical quantities: own position minus target / R, target velocity
    / vmax, own velocity / vmax, the others cyclically, then the followers."""
    R, vmax = sc.physics.R, sc.leader.max_speed
    vscale = R * math.sqrt(sc.physics.A * (sc.physics.alpha - 1.0)) / R**sc.physics.alpha
    m = len(leaders)
    clip = np.clip
    out = [*clip((leaders[j] - target) / R, -10, 10), *clip(target_vel / vmax, -10, 10),
           *clip(leader_vels[j] / vmax, -1, 1)]
    for d in range(1, m):
        o = (j + d) % m
        out += [*clip((leaders[o] - target) / R, -10, 10), *clip(leader_vels[o] / vmax, -1, 1)]
    fol = np.asarray(info_followers)
    order = range(len(fol))
    if sort:
        order = sorted(order, key=lambda i: -np.hypot(*(fol[i, :2] - target)))
    for i in order:
        out += [*clip((fol[i, :2] - target) / R, -10, 10), *clip(fol[i, 2:] / vscale, -10, 10)]
    return np.array(out, dtype=np.float32)


def _target_velocity(sc, t):
    eps = 1e-6  # central difference of gamma(t/T): independent of the trajectory's own derivative
    return (sc.trajectory.position(np.array([(t + eps) / sc.T])) -
            sc.trajectory.position(np.array([(t - eps) / sc.T])))[:, 0] / (2 * eps)


SCENARIOS = [("case1", {}), ("pheeno", {"n_followers": 3}), ("case2", {"n_followers": 2})]


def _start(sc, rng):
    g = sc.trajectory.position(np.zeros(1))[:, 0]
    R = sc.physics.R
    fol = np.column_stack([g + R * rng.uniform(-0.5, 0.5, (sc.n_followers, 2)),
                           sc.velocity_scale * rng.uniform(-0.8, 0.8, (sc.n_followers, 2))])
    return fol


@pytest.mark.parametrize("name, kw", SCENARIOS)
@pytest.mark.parametrize("encoding", ["plain", "sorted"])
def test_single_env_observation_entry_by_entry(name, kw, encoding):
    env = gym.make(ENV_ID, scenario=name, observation_encoding=encoding, **kw).unwrapped
    sc = env.scenario
    rng = np.random.default_rng(1)
    followers = _start(sc, rng)
    obs, info = env.reset(seed=0, options={"followers": followers})
    want = _expected(info["followers"], info["leader"][None], np.zeros((1, 2)), info["target"],
                     _target_velocity(sc, 0.0), sc, sort=encoding == "sorted")
    np.testing.assert_allclose(obs, want, rtol=2e-6, atol=1e-6)
    action = np.array([0.6, -0.3])
    obs, *_, info = env.step(action)
    want = _expected(info["followers"], info["leader"][None], (action * sc.leader.max_speed)[None], info["target"],
                     _target_velocity(sc, info["t"]), sc, sort=encoding == "sorted")
    assert np.abs(want[6:]).max() > 0.05  # the follower entries are really exercised
    assert np.abs(want[2:4]).max() > 1e-4 and np.abs(obs[8:10]).max() > 0.05  # moving target, moving followers
    np.testing.assert_allclose(obs, want, rtol=2e-6, atol=1e-6)


def test_vector_env_lanes_are_the_single_env_observation():
    venv = ConfineVectorEnv(num_envs=3, scenario="pheeno", n_followers=2)
    obs, info = venv.reset(seed=5)
    actions = np.array([[0.5, 0.1], [-0.2, 0.9], [0.0, -1.0]])
    obs, *_, info = venv.step(actions)
    sc = venv.scenario
    for b in range(3):
        want = _expected(info["followers"][b], info["leader"][b][None], (actions[b] * sc.leader.max_speed)[None],
                         info["target"][b], _target_velocity(sc, info["t"][b]), sc)
        np.testing.assert_allclose(obs[b], want, rtol=2e-6, atol=1e-6)


def test_multi_leader_observations_and_state_entry_by_entry():
    pytest.importorskip("pettingzoo")
    from confine_env import multi_leader_v1

    env = multi_leader_v1.parallel_env(n_leaders=3, scenario="pheeno", n_followers=2)
    sc = env.scenario
    env.reset(seed=0, options={"followers": _start(sc, np.random.default_rng(2))})
    acts = {"leader_0": np.array([0.5, 0.0]), "leader_1": np.array([0.0, -0.7]), "leader_2": np.array([0.9, 0.9])}
    obs, _, _, _, infos = env.step(acts)
    info = infos["leader_0"]
    vels = np.array([acts[a] for a in env.possible_agents]) * sc.leader.max_speed
    tv = _target_velocity(sc, info["t"])
    for j, agent in enumerate(env.possible_agents):
        want = _expected(info["followers"], info["leader"], vels, info["target"], tv, sc, j=j)
        np.testing.assert_allclose(obs[agent], want, rtol=2e-6, atol=1e-6)
        assert obs[agent].shape == env.observation_space(agent).shape
    R, vmax = sc.physics.R, sc.leader.max_speed
    want_state = np.concatenate([np.column_stack([(info["leader"] - info["target"]) / R, vels / vmax]).ravel(),
                                 tv / vmax, _expected(info["followers"], info["leader"][:1], vels[:1], info["target"],
                                                      tv, sc)[6:]])
    np.testing.assert_allclose(env.state(), want_state, rtol=2e-6, atol=1e-6)
    with_one = ConfineEnv(scenario="pheeno", n_followers=2)
    assert with_one.observation_space.shape[0] == env.observation_space("leader_0").shape[0] - 8


def _far_state(sc, rng):
    """Followers and leader far outside every bound, with huge velocities (set directly in the engine)."""
    R, shape = sc.physics.R, (sc.n_followers, 2)
    sign = rng.choice([-1.0, 1.0], (2, *shape))
    return R * sign[0] * rng.uniform(15, 60, shape), sc.velocity_scale * sign[1] * rng.uniform(15, 60, shape)


def _force_extremes(engine, rng):
    sc = engine.scenario
    R = sc.physics.R
    pos, vel = _far_state(sc, rng)
    engine.fol[0:2, :, :] = pos.T[:, :, None]
    engine.fol[2:4, :, :] = vel.T[:, :, None]
    engine.leader[...] = 40 * R
    engine.target_vel[...] = 1e3 * sc.leader.max_speed
    engine.leader_vel[...] = -5 * sc.leader.max_speed  # beyond the action box: clipped to 1


def test_every_entry_is_clipped_to_its_declared_bound_in_all_three_envs():
    rng = np.random.default_rng(0)
    single = ConfineEnv()
    single.reset(seed=0)
    _force_extremes(single.engine, rng)
    obs = single.engine.observe()[0, 0]
    assert single.observation_space.contains(obs)
    assert set(np.abs(obs).tolist()) <= {10.0, 1.0}  # every entry sits at its own bound, not a shared one
    np.testing.assert_array_equal(np.abs(obs), single.observation_space.high)

    venv = ConfineVectorEnv(num_envs=4)
    venv.reset(seed=0)
    _force_extremes(venv.engine, rng)
    assert venv.observation_space.contains(venv.engine.observe()[:, 0])

    pytest.importorskip("pettingzoo")
    from confine_env import multi_leader_v1

    env = multi_leader_v1.parallel_env(n_leaders=3)
    env.reset(seed=0)
    _force_extremes(env.engine, rng)
    for agent, o in env._observations().items():
        assert env.observation_space(agent).contains(o)
        np.testing.assert_array_equal(np.abs(o), env.observation_space(agent).high)
    assert env.state_space.contains(env.state())
    np.testing.assert_array_equal(np.abs(env.state()), env.state_space.high)
