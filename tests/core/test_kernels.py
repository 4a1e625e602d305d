"""The integrator against scipy's DOP853 (benchmarks/reference.py), never against itself."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from kernel_batches import mixed_batch

import confine_env  # noqa: F401
from agents import OpenLoopLeader
from benchmarks.reference import closest_leader_distance, reference_interval
from confine_env.core import kernels
from confine_env.core.engine import reason_name
from confine_env.core.params import Physics
from confine_env.core.tableaus import METHODS

TOL = 1e-6


def _run_and_compare(env, actions_fn, n_steps, restart=True, track_closest=False):
    """Step ``env`` and a DOP853 reference side by side; return (max error, min leader distance).

    ``restart=True`` starts the reference from the env's state at every interval (the error over
    one control interval); ``False`` lets the reference carry its own state (trajectory error).
    """
    u = env.unwrapped
    sc = u.scenario
    ph = sc.physics
    ref = u.engine.fol[:, :, 0].T.copy()
    worst, closest = 0.0, np.inf
    obs = None
    for k in range(n_steps):
        action = actions_fn(k, obs)
        leader0 = u.engine.leader[:, 0, 0].copy()
        velocity = np.clip(action, -1, 1) * sc.leader.max_speed
        if restart:
            ref = u.engine.fol[:, :, 0].T.copy()
        ref = reference_interval(ref, leader0, velocity, sc.dt, ph)
        if track_closest:
            closest = min(closest, closest_leader_distance(u.engine.fol[:, :, 0].T, leader0, velocity, sc.dt, ph))
        obs, _, terminated, truncated, info = env.step(action)
        assert reason_name(info["termination_reason"]) != "integration_failed"
        worst = max(worst, float(np.max(np.abs(info["followers"] - ref))))
        if terminated or truncated:
            break
    return worst, closest


def test_every_interval_of_a_full_case1_horizon_matches_dop853():
    """Default tolerance: each control interval, from the env's state, within 1e-6 of DOP853."""
    env = gym.make("confine_env/Confine-v0")
    env.reset(seed=1)  # a draw from the 0.125 ball that the clockwise leader confines
    leader = OpenLoopLeader.from_env(env, direction=-1)
    steps = env.unwrapped.scenario.max_steps
    worst, _ = _run_and_compare(env, lambda k, obs: leader.action(k), steps)
    assert env.unwrapped.engine.steps[0] == steps  # the whole horizon ran
    assert worst < TOL, worst


def test_whole_case1_trajectory_matches_dop853_at_tight_tolerance():
    """The dynamics amplify perturbations about 1e5-fold over the Case 1 horizon, so trajectory-level
    agreement needs rtol = atol = 1e-12 (the default 1e-10 drifts by about 5e-5 by the end)."""
    env = gym.make("confine_env/Confine-v0", rtol=1e-12, atol=1e-12)
    env.reset(seed=1)
    leader = OpenLoopLeader.from_env(env, direction=-1)
    steps = env.unwrapped.scenario.max_steps
    worst, _ = _run_and_compare(env, lambda k, obs: leader.action(k), steps, restart=False)
    assert env.unwrapped.engine.steps[0] == steps
    assert worst < TOL, worst


@pytest.mark.parametrize("offset", [0.0, 0.15, 0.3, -0.25])
def test_forced_close_pass_alpha10(offset):
    """Follower and leader head-on at a relative speed of twice the speed bound, alpha = 10."""
    env = gym.make("confine_env/Confine-v0", n_followers=1, alpha=10.0, dt=0.02)
    vmax = env.unwrapped.scenario.leader.max_speed
    target = np.array([2.0, 0.0])
    follower = [[target[0] + 0.2, target[1] + offset, -vmax, 0.0]]
    env.reset(seed=0, options={"followers": follower, "leader": target + np.array([-1.3, 0.0])})
    worst, closest = _run_and_compare(env, lambda k, obs: np.array([1.0, 0.0]), 12, track_closest=True)
    assert closest < 0.62 + abs(offset)  # it really is a close pass
    assert worst < TOL, worst


def test_close_pass_reaches_point_six_R():
    env = gym.make("confine_env/Confine-v0", n_followers=1)
    vmax = env.unwrapped.scenario.leader.max_speed
    env.reset(seed=0, options={"followers": [[2.2, 0.0, -vmax, 0.0]], "leader": [0.7, 0.0]})
    _, closest = _run_and_compare(env, lambda k, obs: np.array([1.0, 0.0]), 12, track_closest=True)
    assert 0.55 < closest < 0.62  # relative speed 2 v_max reaches about 0.6 R at alpha = 10


@pytest.mark.parametrize("alpha", [1.5, 2.0, 2.5, 3.7, 5.0, 7.25, 10.0])
def test_alpha_modes_match_dop853(alpha):
    rng = np.random.default_rng(int(alpha * 100))
    fol = rng.uniform(-0.3, 0.3, (3, 4))
    leader0, vel = np.array([1.0, 0.2]), np.array([-3.0, 9.0])
    ph = Physics(alpha=alpha)
    args = kernels.kernel_args(ph, 3, 1e-10, 1e-10)
    state = np.ascontiguousarray(fol.T[:, :, None])
    h = np.array([0.02])
    for _ in range(5):
        ref = reference_interval(fol, leader0, vel, 0.02, ph)
        status, _ = kernels.integrate_interval(state, leader0[:, None].copy(), vel[:, None].copy(), 0.02, h, args)
        assert status[0] == kernels.STATUS_OK
        assert np.max(np.abs(state[:, :, 0].T - ref)) < TOL
        fol, leader0 = ref, leader0 + vel * 0.02


def test_power_mode_specialises_integer_and_half_integer():
    assert kernels.power_mode(10.0) == (kernels.POW_INTEGER, 10)
    assert kernels.power_mode(2.5) == (kernels.POW_HALF_INTEGER, 2)
    assert kernels.power_mode(3.7)[0] == kernels.POW_GENERAL
    assert kernels.power_mode(64.0)[0] == kernels.POW_GENERAL


def test_consensus_coupling_matches_dop853():
    edges = ((0, 1), (1, 2), (2, 0))
    env = gym.make("confine_env/Confine-v0", graph=edges, consensus_position_gain=1.0,
                   consensus_velocity_gain=0.5, init_radius=0.3)
    env.reset(seed=5)
    leader = OpenLoopLeader.from_env(env, direction=-1)
    worst, _ = _run_and_compare(env, lambda k, obs: leader.action(k), 400)
    assert worst < TOL, worst


def test_consensus_changes_the_dynamics():
    """The coupling term is really applied (a test of the test above)."""
    fol = np.ascontiguousarray(np.random.default_rng(0).uniform(-0.3, 0.3, (4, 3, 1)))
    lead = np.array([[1.0], [0.0]])
    plain = kernels.follower_derivative(fol, lead, kernels.kernel_args(Physics(), 3, 1e-10, 1e-10))
    ph = Physics(graph=((0, 1),), consensus_position_gain=2.0)
    coupled = kernels.follower_derivative(fol, lead, kernels.kernel_args(ph, 3, 1e-10, 1e-10))
    expected = -2.0 * (fol[0:2, 0, 0] - fol[0:2, 1, 0])
    np.testing.assert_allclose(coupled[2:4, 0, 0] - plain[2:4, 0, 0], expected, rtol=1e-12)
    np.testing.assert_array_equal(coupled[:, 2], plain[:, 2])


def _random_batch(B: int, seed: int):
    """Followers, leader positions and velocities of ``B`` lanes (3 followers) in ordinary motion."""
    rng = np.random.default_rng(seed)
    fol = np.ascontiguousarray(rng.uniform(-0.4, 0.4, (4, 3, B)))
    lead = np.ascontiguousarray(rng.uniform(0.8, 1.2, (2, B)))
    vel = np.ascontiguousarray(rng.uniform(-15, 15, (2, B)))
    return fol, lead, vel, kernels.kernel_args(Physics(), 3, 1e-10, 1e-10)


def test_batch_lane_is_bit_identical_to_single_lane():
    B = 37
    fol, lead, vel, args = _random_batch(B, seed=1)
    batch, h = fol.copy(), np.full(B, 0.02)
    kernels.integrate_interval(batch, lead, vel, 0.02, h, args)
    for b in (0, 5, 36):
        one, h1 = np.ascontiguousarray(fol[:, :, b : b + 1]), np.array([0.02])
        kernels.integrate_interval(one, lead[:, b : b + 1].copy(), vel[:, b : b + 1].copy(), 0.02, h1, args)
        np.testing.assert_array_equal(one[:, :, 0], batch[:, :, b])


def test_failed_lane_is_left_at_its_start_state():
    fol = np.ascontiguousarray(np.array([[1e-160], [0.0], [0.0], [0.0]])[:, :, None] * np.ones((4, 1, 1)))
    fol[1:] = 0.0
    start = fol.copy()
    args = kernels.kernel_args(Physics(), 1, 1e-10, 1e-10)
    status, _ = kernels.integrate_interval(fol, np.zeros((2, 1)), np.zeros((2, 1)), 0.02, np.array([0.02]),
                                           args, max_substeps=50)
    assert status[0] == kernels.STATUS_FAILED
    np.testing.assert_array_equal(fol, start)
    assert np.all(np.isfinite(fol))


def test_orbit_radius_keeps_chord_outside_R():
    env = gym.make("confine_env/Confine-v0")
    sc = env.unwrapped.scenario
    assert math.isclose(sc.orbit_radius * math.cos(sc.leader.omega * sc.dt / 2), sc.physics.R, rel_tol=1e-8)
    assert sc.orbit_radius * math.cos(sc.leader.omega * sc.dt / 2) >= sc.physics.R


def test_threads_are_bit_identical_to_one_thread():
    B = 1000
    fol, lead, vel, args = _random_batch(B, seed=7)
    one, h1 = fol.copy(), np.full(B, 0.02)
    two, h2 = fol.copy(), np.full(B, 0.02)
    s1, n1 = kernels.integrate_interval(one, lead, vel, 0.02, h1, args)
    s2, n2 = kernels.integrate_interval(two, lead, vel, 0.02, h2, args, threads=2)
    np.testing.assert_array_equal(one, two)
    np.testing.assert_array_equal(h1, h2)
    np.testing.assert_array_equal(n1, n2)


def test_threads_leave_numba_thread_count_as_it_was():
    import numba

    saved = numba.get_num_threads()
    B = 200
    fol = np.ascontiguousarray(np.random.default_rng(3).uniform(-0.4, 0.4, (4, 2, B)))
    args = kernels.kernel_args(Physics(), 2, 1e-10, 1e-10)
    try:
        numba.set_num_threads(1)
        kernels.integrate_interval(fol, np.ones((2, B)), np.zeros((2, B)), 0.02, np.full(B, 0.02), args,
                                   threads=2)
        assert numba.get_num_threads() == 1
    finally:
        numba.set_num_threads(saved)


@pytest.mark.parametrize("M", [1, 2])
def test_lanes_needing_many_substeps_leave_the_others_bit_identical(M):
    """More lanes than one block holds, a fifth of them in close passes at alpha = 10: every lane of
    the batch (serial or threaded) equals the same lane run alone, substeps included."""
    B, N = 150, 2
    fol, lead, vel = mixed_batch(B, N, 11, M)
    args = kernels.kernel_args(Physics(alpha=10.0), N, 1e-10, 1e-10)
    results = []
    for threads in (1, 2):
        batch, h = fol.copy(), np.full(B, 0.02)
        for _ in range(3):
            status, n = kernels.integrate_interval(batch, lead, vel, 0.02, h, args, threads=threads)
        results.append((batch, h, n))
    assert n.max() > 5 * np.median(n)  # the close passes really are stiff
    np.testing.assert_array_equal(results[0][0], results[1][0])
    for b in (0, 1, 63, 64, 65, 100, 149):
        one, h1 = np.ascontiguousarray(fol[:, :, b : b + 1]), np.array([0.02])
        for _ in range(3):
            _, n1 = kernels.integrate_interval(one, lead[..., b : b + 1].copy(), vel[..., b : b + 1].copy(), 0.02, h1,
                                               args)
        np.testing.assert_array_equal(one[:, :, 0], results[0][0][:, :, b])
        assert h1[0] == results[0][1][b] and n1[0] == results[0][2][b]


@pytest.mark.parametrize("method", sorted(METHODS))
def test_register_path_is_bit_identical_to_the_stage_major_path(method):
    """Uncoupled followers take the register path; a zero coupling forces the stage-major one,
    which does the same arithmetic in another order of loops."""
    B, N = 100, 3
    fol, lead, vel = mixed_batch(B, N, 5)
    fast = kernels.kernel_args(Physics(), N, 1e-10, 1e-10, method)
    staged = fast._replace(coupled=True, laplacian=np.zeros((N, N)))
    out = []
    for args in (fast, staged):
        state, h = fol.copy(), np.full(B, 0.02)
        for _ in range(3):
            _, n = kernels.integrate_interval(state, lead, vel, 0.02, h, args)
        out.append((state, h, n))
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
