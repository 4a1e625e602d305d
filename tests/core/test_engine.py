"""The batched engine: reset draws and the confined flag at reset, the target it steps, and Python
trajectories stepped like the compiled series."""

from __future__ import annotations

import numpy as np
import pytest

import confine_env  # noqa: F401

ENV_ID = "confine_env/Confine-v0"


@pytest.mark.parametrize("n_leaders", [1, 3])
def test_a_random_start_phase_is_drawn_after_the_followers_from_the_lane_stream(n_leaders):
    """With ``leader_start_phase=None`` the phase is ``uniform(0, 2 pi)`` drawn from the episode's
    generator right after the followers (N x 4 normals, then N uniforms): the seeding contract,
    replayed here with numpy alone. Leader j then sits at phase + 2 pi j / M on the orbit."""
    from confine_env.core.engine import BatchEngine
    from confine_env.core.scenarios import make_scenario

    sc = make_scenario("case1", leader_start_phase=None, n_leaders=n_leaders)
    engine = BatchEngine(sc, 4)
    engine.reset(np.arange(4), [np.random.default_rng(s) for s in range(4)])
    for s in range(4):
        rng = np.random.default_rng(s)
        rng.standard_normal((3, 4))
        rng.random(3)
        phase = rng.uniform(0.0, 2.0 * np.pi)
        for j in range(n_leaders):
            angle = phase + 2.0 * np.pi * j / n_leaders
            want = np.array([2.0, 0.0]) + sc.orbit_radius * np.array([np.cos(angle), np.sin(angle)])
            np.testing.assert_allclose(engine.leader[:, j, s], want, rtol=0, atol=1e-12)

def test_the_confined_flag_at_reset_measures_from_where_the_target_starts():
    """At reset a lane is confined iff every follower is strictly within R of gamma(0) and every
    leader at least R from it, on a target that starts off both axes."""
    from confine_env.core.engine import BatchEngine
    from confine_env.core.scenarios import make_scenario
    from confine_env.core.trajectories import Line

    sc = make_scenario("case1", trajectory=Line((1.0, 4.0), (6.0, 4.0)), n_followers=2)
    inside = [[1.2, 4.5, 0.0, 0.0], [0.6, 3.8, 0.3, -0.2]]
    followers = np.array([inside,
                          [inside[0], [1.0, 5.2, 0.0, 0.0]],  # 1.2 above the target
                          [inside[0], [2.2, 4.0, 0.0, 0.0]],  # 1.2 to its right
                          [inside[0], [1.0, 5.0, 0.0, 0.0]],  # exactly R: not strictly inside
                          inside, inside])
    # the last two leaders: 0.8 from the target (inside the keep-out), exactly R from it (outside)
    leaders = np.array([[[1.0, 2.5]], [[1.0, 2.5]], [[1.0, 2.5]], [[1.0, 2.5]], [[1.0, 3.2]], [[1.0, 3.0]]])
    engine = BatchEngine(sc, 6)
    engine.reset_lanes(np.arange(6), followers, leaders)
    np.testing.assert_array_equal(engine.confined, [True, False, False, False, False, True])
    np.testing.assert_allclose(engine.leader_distance, [1.5, 1.5, 1.5, 1.5, 0.8, 1.0], rtol=1e-12)

def test_a_python_trajectory_steps_exactly_like_the_compiled_series_it_equals():
    """The engine evaluates a Python trajectory outside the compiled step, at the step's end; a
    FunctionTrajectory that is Case 1's circle must give the same episode as the circle itself."""
    from confine_env.core.engine import BatchEngine
    from confine_env.core.scenarios import make_scenario
    from confine_env.core.trajectories import Circle, FunctionTrajectory

    circle = Circle(radius=2.0, turns=1.0)
    python = FunctionTrajectory(position_fn=circle.position, derivative_fn=circle.derivative, vectorized=True)
    engines = [BatchEngine(make_scenario("case1", trajectory=t, T=10.0), 2) for t in (circle, python)]
    for e in engines:
        e.reset(np.arange(2), [np.random.default_rng(s) for s in (4, 5)])
    actions = np.random.default_rng(0).uniform(-1, 1, (20, 2, 2))
    for a in actions:
        obs = [e.step(a).obs for e in engines]
        np.testing.assert_allclose(obs[1], obs[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(engines[1].target_pos, engines[0].target_pos, rtol=1e-12, atol=1e-12)
    assert abs(engines[0].target_vel).max() > 0.5  # a fast target: a time offset would show

def test_the_engine_target_is_gamma_of_t_over_T_and_its_time_derivative():
    """``BatchEngine.target(t)``: Case 1's circle written out, gamma = 2 (cos, sin)(2 pi t / T)."""
    from confine_env.core.engine import BatchEngine
    from confine_env.core.scenarios import make_scenario

    sc = make_scenario("case1")
    t = np.array([0.0, 1.0, 30.0, 100.0])
    pos, vel = BatchEngine(sc, 1).target(t)
    w = 2.0 * np.pi / sc.T
    np.testing.assert_allclose(pos, 2.0 * np.array([np.cos(w * t), np.sin(w * t)]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(vel, 2.0 * w * np.array([-np.sin(w * t), np.cos(w * t)]), rtol=0, atol=1e-12)


def _stepped_engine(n_leaders: int = 1):
    from confine_env.core.engine import BatchEngine
    from confine_env.core.scenarios import make_scenario

    engine = BatchEngine(make_scenario("case1", n_leaders=n_leaders), 5)
    engine.reset(np.arange(5), [np.random.default_rng(s) for s in range(5)])
    engine.step(np.zeros((5, n_leaders, 2)))
    return engine


@pytest.mark.parametrize("n_leaders", [1, 2])
def test_a_nan_action_is_refused_naming_its_lanes_and_steps_no_lane(n_leaders):
    engine = _stepped_engine(n_leaders)
    before = engine.snapshot()
    action = np.full((5, n_leaders, 2), 0.3)
    action[1, 0, 0] = np.nan
    action[4, n_leaders - 1, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN in 2 of 5 lanes \(the first: \[1, 4\]\)"):
        engine.step(action)
    for name, value in engine.snapshot().items():
        np.testing.assert_array_equal(value, before[name], err_msg=name)


def test_signed_infinite_actions_clip_to_the_speed_bound():
    engine, clipped = _stepped_engine(), _stepped_engine()
    engine.step(np.array([[np.inf, -np.inf]] * 5)[:, None, :])
    clipped.step(np.array([[1.0, -1.0]] * 5)[:, None, :])
    np.testing.assert_array_equal(engine.leader_vel, clipped.leader_vel)
    assert engine.leader_vel[0, 0, 0] == engine.scenario.leader.max_speed


def test_the_episode_batch_refuses_a_nan_action_too():
    from confine_env.core.episodes import EpisodeBatch
    from confine_env.core.scenarios import make_scenario

    episodes = EpisodeBatch(make_scenario("case1"), 3)
    episodes.reset(seed=0)
    action = np.zeros((3, 1, 2))
    action[2, 0, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN in 1 of 3 lanes \(the first: \[2\]\)"):
        episodes.step(action)
