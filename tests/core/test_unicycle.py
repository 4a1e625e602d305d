"""The differential-drive follower: deadband, heading tracking, and the holonomic limit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401
from agents import OpenLoopLeader

ENV_ID = "confine_env/Confine-v0"


def _robot_env(**kw):
    return gym.make(ENV_ID, scenario="pheeno", follower_model="unicycle", **kw).unwrapped


def test_deadband_no_motion_below_the_threshold():
    # far from a standing leader the commanded speed stays below 2 cm/s: the robot must not move
    env = _robot_env()
    _, info = env.reset(seed=0, options={"followers": [[67.0, 0.0, 1.5, 0.0]], "leader": [67.0 - 150.0, 0.0]})
    start = info["followers"][0, :2].copy()
    for _ in range(50):
        *_, info = env.step(np.zeros(2))
    np.testing.assert_array_equal(info["followers"][0, :2], start)
    np.testing.assert_array_equal(info["followers"][0, 2:], 0.0)
    # the same robot without a deadband creeps
    env = _robot_env(robot_min_speed=0.0)
    env.reset(seed=0, options={"followers": [[67.0, 0.0, 1.5, 0.0]], "leader": [67.0 - 150.0, 0.0]})
    for _ in range(50):
        *_, info = env.step(np.zeros(2))
    assert np.linalg.norm(info["followers"][0, :2] - start) > 0.5  # about 1.5 cm: w decays as exp(-k t)


@pytest.mark.parametrize("reference", ["away_from_leader", "desired_velocity"])
def test_heading_tracks_its_reference(reference):
    env = _robot_env(robot_heading_reference=reference, robot_min_speed=0.0)
    env.reset(seed=0, options={"followers": [[67.0, 20.0, 1.0, 0.0]], "leader": [67.0, -25.0]})
    env.engine.robot[4, 0, 0] += 1.0  # start one radian off
    errors = []
    for _ in range(40):  # 4 s, leader standing still
        env.step(np.zeros(2))
        r = env.engine.robot[:, 0, 0]
        held = env.engine.robot_held[:, 0]
        ref = np.arctan2(r[1] - held[1], r[0] - held[0]) if reference == "away_from_leader" else np.arctan2(r[3], r[2])
        errors.append(abs((ref - r[4] + np.pi) % (2 * np.pi) - np.pi))
    assert errors[0] > 0.3 and errors[-1] < 0.02


def _paths(follower_model, steps=400, **kw):
    env = gym.make(ENV_ID, scenario="pheeno", follower_model=follower_model, **kw).unwrapped
    leader = OpenLoopLeader.from_env(env, direction=1)
    env.reset(seed=0, options={"followers": [[67.0 + 8.0, 5.0, 0.0, 0.0]]})
    out = []
    for k in range(steps):
        *_, info = env.step(leader.action(k))
        out.append(info["followers"][0, :2])
    return np.array(out)


def test_fast_heading_loop_without_deadband_approaches_the_holonomic_follower():
    holo = _paths("point")
    common = {"robot_min_speed": 0.0, "robot_sensing_period": 0.0, "robot_heading_reference": "desired_velocity",
              "robot_substeps": 100}
    fast = _paths("unicycle", robot_heading_kp=200.0, robot_heading_ki=0.0, **common)
    slow = _paths("unicycle", robot_heading_kp=1.0, robot_heading_ki=0.0, **common)
    fast_err = np.max(np.linalg.norm(fast - holo, axis=1))
    slow_err = np.max(np.linalg.norm(slow - holo, axis=1))
    assert fast_err < 0.5  # cm, over 40 s of a 38 cm orbit
    assert slow_err > 4 * fast_err  # the limit is approached, not met by construction


def test_bad_robot_parameters_raise():
    with pytest.raises(ValueError, match="follower_model"):
        gym.make(ENV_ID, follower_model="tank")
    with pytest.raises(ValueError, match="robot_min_speed"):
        gym.make(ENV_ID, robot_min_speed=-1.0)
    with pytest.raises(ValueError, match="robot_heading_reference"):
        gym.make(ENV_ID, robot_heading_reference="north")


def test_reproduce_pheeno_reports_the_episodes_it_plots(tmp_path):
    """`confine reproduce --experiment pheeno`: every number in the returned rows and pheeno.json is
    the one measured here on ConfineEnv episodes (the holonomic follower at the orbit's centre, the
    robot 10 cm from it, the counter-clockwise open-loop leader), and the paper's claims hold."""
    import json

    from baselines.reproduce import format_pheeno_table, reproduce_pheeno

    rows = reproduce_pheeno(out=str(tmp_path))
    assert json.loads((tmp_path / "pheeno.json").read_text()) == rows
    assert (tmp_path / "pheeno.png").stat().st_size > 10_000
    for row, model, offset in zip(rows, ("point", "unicycle"), (0.0, -10.0)):
        env = gym.make(ENV_ID, scenario="pheeno", follower_model=model).unwrapped
        leader = OpenLoopLeader.from_env(env, direction=1)
        center = env.scenario.trajectory.position(np.zeros(1))[:, 0]
        _, info = env.reset(options={"followers": [[center[0] + offset, center[1], 0.0, 0.0]]})
        dev = [np.linalg.norm(info["followers"][0, :2] - info["target"])]
        for k in range(env.scenario.max_steps):
            *_, term, trunc, info = env.step(leader.action(k))
            dev.append(np.linalg.norm(info["followers"][0, :2] - info["target"]))
            assert not term
        dev = np.array(dev)
        assert row["follower"] == ("holonomic" if model == "point" else "robot")
        assert row["max_deviation_cm"] == pytest.approx(dev.max(), rel=1e-12)
        assert row["mean_deviation_cm"] == pytest.approx(dev.mean(), rel=1e-12)
        assert row["duration_s"] == pytest.approx(info["t"], rel=1e-12) and row["R_cm"] == env.scenario.physics.R
        assert row["confined"] is bool(dev.max() < env.scenario.physics.R)
    holo, robot = rows
    assert holo["confined"] and robot["confined"]
    assert robot["mean_deviation_cm"] > holo["mean_deviation_cm"]
    assert f"| robot | {robot['max_deviation_cm']:.2f} | {robot['mean_deviation_cm']:.2f} | yes |" in \
        format_pheeno_table(rows)


@pytest.mark.parametrize("bound", [None, 1.5])
def test_speed_and_turn_rate_bounds_hold_and_bind(bound):
    """``robot_max_speed`` and ``robot_max_turn_rate`` bound the reported speed and the heading's
    change over every step (RK4 substeps of a clipped rate), and they bind: the free robot, pushed
    by a close leader and starting 2 rad off, exceeds both."""
    kw = {"robot_min_speed": 0.0, "robot_sensing_period": 0.0}
    if bound is not None:
        kw.update(robot_max_speed=bound, robot_max_turn_rate=bound)
    env = _robot_env(**kw)
    env.reset(seed=0, options={"followers": [[67.0, 10.0, 0.0, 0.0]], "leader": [67.0, -15.0]})
    env.engine.robot[4, 0, 0] += 2.0
    dt = env.scenario.dt
    speeds, turns = [], []
    for _ in range(30):
        heading = env.engine.robot[4, 0, 0]
        *_, info = env.step(np.zeros(2))
        speeds.append(np.linalg.norm(info["followers"][0, 2:]))
        turn = (env.engine.robot[4, 0, 0] - heading + np.pi) % (2 * np.pi) - np.pi  # the heading is wrapped
        turns.append(abs(turn) / dt)
    if bound is None:
        assert max(speeds) > 3 * 1.5 and max(turns) > 3 * 1.5
    else:
        assert max(speeds) <= 1.5 + 1e-12 and max(turns) <= 1.5 + 1e-6
        assert max(speeds) > 1.5 - 1e-9 and max(turns) > 1.5 - 1e-6  # at the bound: it binds


def test_a_reset_robot_heads_away_from_the_leader_with_an_empty_integrator():
    """Each robot starts facing straight away from the leader (the paper's heading reference) with
    its PI integrator at zero and its state on the point-mass follower's."""
    from confine_env.core.engine import BatchEngine
    from confine_env.core.scenarios import make_scenario

    sc = make_scenario("pheeno", follower_model="unicycle", n_followers=3)
    engine = BatchEngine(sc, 2)
    followers = np.array([[[80.0, 5.0, 1.0, 0.0], [60.0, -30.0, 0.0, 2.0], [67.0, 40.0, -1.0, -1.0]],
                          [[50.0, 50.0, 0.0, 0.0], [90.0, 10.0, 0.5, 0.5], [70.0, -5.0, 0.0, -1.0]]])
    leaders = np.array([[[67.0, -20.0]], [[100.0, 100.0]]])
    engine.reset_lanes(np.arange(2), followers, leaders)
    for b in range(2):
        away = followers[b, :, :2] - leaders[b, 0]
        np.testing.assert_allclose(engine.robot[4, :, b], np.arctan2(away[:, 1], away[:, 0]), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(engine.robot[5, :, b], 0.0)
        np.testing.assert_array_equal(engine.robot[0:4, :, b], followers[b].T)
        np.testing.assert_array_equal(engine.robot_held[:, b], leaders[b, 0])
    np.testing.assert_array_equal(engine.robot_next_sample, 0.0)  # the first sample is taken at once


def test_threads_do_not_change_a_robot_episode():
    """``num_threads`` only shares the point-mass kernel's lane blocks; a robot lane has its own
    integrator, and its episode (state, substep count, outcome) is the same with any thread count."""
    from confine_env.core.engine import BatchEngine
    from confine_env.core.scenarios import make_scenario

    sc = make_scenario("pheeno", follower_model="unicycle", n_followers=2)
    engines = [BatchEngine(sc, 3, num_threads=n) for n in (1, 2)]
    for e in engines:
        e.reset(np.arange(3), [np.random.default_rng(s) for s in range(3)])
    for a in np.random.default_rng(1).uniform(-1, 1, (5, 3, 2)):
        results = [e.step(a) for e in engines]
        np.testing.assert_array_equal(results[1].obs, results[0].obs)
        for key, value in engines[0].infos().items():
            np.testing.assert_array_equal(engines[1].infos()[key], value, err_msg=key)


def test_a_robot_lane_whose_integration_fails_keeps_its_state_and_leaves_the_others_alone():
    """A follower exactly on the leader makes the RK4 step non-finite: that lane ends with
    integration_failed and keeps the state of the step's start (robot, held leader position,
    next sensing time), while the other lanes step exactly as they would without it."""
    from confine_env.core.engine import REASON_INTEGRATION, BatchEngine
    from confine_env.core.scenarios import make_scenario

    sc = make_scenario("pheeno", follower_model="unicycle", n_followers=2, robot_sensing_period=0.25)
    followers = np.array([[[80.0, 5.0, 0.0, 0.0], [60.0, -30.0, 0.0, 0.0]],
                          [[67.0, -20.0, 0.0, 0.0], [70.0, 0.0, 0.0, 0.0]],  # follower 0 on the leader
                          [[50.0, 50.0, 0.0, 0.0], [90.0, 10.0, 0.0, 0.0]]])
    leaders = np.array([[[67.0, -25.0]], [[67.0, -20.0]], [[100.0, 100.0]]])
    engine, others = BatchEngine(sc, 3), BatchEngine(sc, 2)
    engine.reset_lanes(np.arange(3), followers, leaders)
    others.reset_lanes(np.arange(2), followers[[0, 2]], leaders[[0, 2]])
    before = engine.snapshot()
    res = engine.step(np.full((3, 2), 0.3))
    assert list(res.reason) == [0, REASON_INTEGRATION, 0] and np.isfinite(engine.robot).all()
    after = engine.snapshot([1])
    for name in ("robot", "robot_held", "robot_next_sample", "fol", "leader", "t"):
        np.testing.assert_array_equal(after[name], before[name][..., [1]], err_msg=name)
    others.step(np.full((2, 2), 0.3))
    moved, alone = engine.snapshot([0, 2]), others.snapshot()
    for name in ("robot", "robot_held", "robot_next_sample", "fol"):
        np.testing.assert_array_equal(moved[name], alone[name], err_msg=name)
    assert (alone["robot_next_sample"] == 0.25).all()  # they did sense, and move on
