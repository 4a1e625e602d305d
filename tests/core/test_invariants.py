"""Invariants of the dynamics as test oracles that need no reference solver (metamorphic tests).

eq:MainSys depends only on differences of positions and is isotropic, so rotating or translating
the whole scene (followers, leader, target path, actions) rotates or translates the trajectory;
uncoupled followers are interchangeable, so permuting them permutes the trajectory and leaves the
reward as it was; a leader far away leaves followers that only feel the damping, ``v(t) = v_0
e^(-k t)``. The integrator's error control is not rotation-invariant (it weighs each component),
so rotated runs agree to its tolerance, not bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from confine_env.core.engine import BatchEngine
from confine_env.core.scenarios import make_scenario
from confine_env.core.trajectories import Circle

LANES, STEPS = 4, 25
EXAMPLES = settings(max_examples=20, deadline=None, derandomize=True)
_unit = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def _scenes(draw):
    """Followers in the 0.3 ball about the target's start, a leader 1.2 to 2 from it, and actions
    of at most 0.5 per component, so that a rotated action needs no clip (|R a| <= 0.71 < 1)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(1, 4))
    followers = rng.uniform(-0.3, 0.3, (LANES, n, 4))
    angle = rng.uniform(0, 2 * math.pi, LANES)
    distance = rng.uniform(1.2, 2.0, LANES)
    leaders = np.stack([distance * np.cos(angle), distance * np.sin(angle)], axis=1)[:, None, :]
    actions = rng.uniform(-0.5, 0.5, (STEPS, LANES, 1, 2))
    return n, followers, leaders, actions


def _run(circle: Circle, n: int, followers: np.ndarray, leaders: np.ndarray, actions: np.ndarray):
    """The followers ``(4, N, B)`` after the actions, and every step's reward, on ``circle``; the
    states are given relative to the path's start."""
    engine = BatchEngine(make_scenario("case1", trajectory=circle, n_followers=n, horizon=10.0), LANES)
    start = circle.position(np.zeros(1))[:, 0]
    shifted = followers.copy()
    shifted[..., 0:2] += start
    engine.reset_lanes(np.arange(LANES), shifted, leaders + start)
    rewards = [engine.step(a).reward.copy() for a in actions]
    fol = engine.fol.copy()
    fol[0:2] -= start[:, None, None]
    return fol, np.array(rewards)


def _rotation(theta: float) -> np.ndarray:
    return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


def _rotate_states(rot: np.ndarray, states: np.ndarray) -> np.ndarray:
    """``(..., 4)`` follower states (position, velocity) rotated by ``rot``."""
    out = states.copy()
    out[..., 0:2] = states[..., 0:2] @ rot.T
    out[..., 2:4] = states[..., 2:4] @ rot.T
    return out


@EXAMPLES
@given(scene=_scenes(), theta=st.floats(0.0, 2 * math.pi), dx=_unit, dy=_unit)
def test_rotating_and_translating_the_scene_rotates_and_translates_the_trajectory(scene, theta, dx, dy):
    n, followers, leaders, actions = scene
    rot = _rotation(theta)
    base = Circle(radius=2.0, turns=1.0)
    moved = Circle(radius=2.0, turns=1.0, center=(10.0 * dx, 10.0 * dy), phase=theta)
    fol, rewards = _run(base, n, followers, leaders, actions)
    fol_moved, rewards_moved = _run(moved, n, _rotate_states(rot, followers), leaders @ rot.T, actions @ rot.T)
    np.testing.assert_allclose(fol_moved.transpose(2, 1, 0), _rotate_states(rot, fol.transpose(2, 1, 0)),
                               rtol=0, atol=1e-7)
    np.testing.assert_allclose(rewards_moved, rewards, rtol=0, atol=1e-9)


@EXAMPLES
@given(scene=_scenes(), order_seed=st.integers(0, 1000))
def test_permuting_the_followers_permutes_the_trajectory_and_keeps_the_reward(scene, order_seed):
    n, followers, leaders, actions = scene
    order = np.random.default_rng(order_seed).permutation(n)
    circle = Circle(radius=2.0, turns=1.0)
    fol, rewards = _run(circle, n, followers, leaders, actions)
    fol_permuted, rewards_permuted = _run(circle, n, followers[:, order], leaders, actions)
    np.testing.assert_array_equal(fol_permuted, fol[:, order])  # each follower's arithmetic is its own
    np.testing.assert_allclose(rewards_permuted, rewards, rtol=0, atol=1e-12)  # sums in another order


@pytest.mark.parametrize("k", [0.05, 0.5])
def test_followers_far_from_the_leader_only_feel_the_damping(k):
    """A leader 1e4 away pushes with ``A / r^(2 alpha - 1)``, about 1e-76: ``v = v_0 e^(-k t)`` and
    ``p = p_0 + v_0 (1 - e^(-k t)) / k``."""
    sc = make_scenario("case1", k=k, horizon=10.0)
    engine = BatchEngine(sc, 2)
    followers = np.random.default_rng(3).uniform(-0.3, 0.3, (2, 3, 4))
    engine.reset_lanes(np.arange(2), followers, np.full((2, 1, 2), 1e4))
    for _ in range(50):
        engine.step(np.zeros((2, 1, 2)))
    t = 50 * sc.dt
    v0, p0 = followers[..., 2:4], followers[..., 0:2]
    state = engine.fol.transpose(2, 1, 0)
    np.testing.assert_allclose(state[..., 2:4], v0 * math.exp(-k * t), rtol=0, atol=1e-9)
    np.testing.assert_allclose(state[..., 0:2], p0 + v0 * (1 - math.exp(-k * t)) / k, rtol=0, atol=1e-9)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), outside=st.floats(0, 3), tracking=st.floats(0, 3),
       keepout=st.floats(0, 3), escape=st.floats(1.5, 4))
def test_the_reward_stays_in_its_bounds_and_the_cost_is_the_keep_out(seed, outside, tracking, keepout, escape):
    """``1 >= r >= -(outside (escape - 1) + tracking escape + keepout)`` (the rewards module's
    formula with the leash and margin terms off), and ``cost = 1`` exactly when some leader came
    within R of the target during the step."""
    sc = make_scenario("case1", outside_penalty=outside, tracking_penalty=tracking, keepout_penalty=keepout,
                       escape_factor=escape, init_radius=0.8, horizon=3.0)
    engine = BatchEngine(sc, 16)
    rng = np.random.default_rng(seed)
    engine.reset(np.arange(16), [np.random.default_rng(s) for s in rng.integers(0, 2**32, 16)])
    low = -(outside * (escape - 1.0) + tracking * escape + keepout)
    for _ in range(60):
        res = engine.step(rng.uniform(-1, 1, (16, 1, 2)))
        assert np.all(res.reward <= 1.0) and np.all(res.reward >= low - 1e-12)
        np.testing.assert_array_equal(res.cost, (res.leader_distance < sc.physics.R).astype(float))
