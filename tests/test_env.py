"""Gymnasium and SB3 conformance, seeding, pickling, input validation, info and rendering."""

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


def test_sb3_check_env_has_no_warnings():
    sb3_check_env = pytest.importorskip("stable_baselines3.common.env_checker").check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(gym.make(ENV_ID).unwrapped, warn=True)
    assert [str(w.message) for w in caught] == []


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


@pytest.mark.parametrize("action, match", [
    (np.array([np.nan, 0.0]), "finite"),
    (np.array([np.inf, 0.0]), "finite"),
    (np.zeros(3), "shape"),
    (np.zeros((1, 2)), "shape"),
    ("left", "action"),
])
def test_bad_actions_raise(action, match):
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_out_of_range_action_acts_as_nearest_admissible():
    a, b = gym.make(ENV_ID).unwrapped, gym.make(ENV_ID).unwrapped
    a.reset(seed=1)
    b.reset(seed=1)
    for big, clipped in [([5.0, -3.0], [1.0, -1.0]), ([0.5, 1e9], [0.5, 1.0])]:
        x, y = a.step(np.array(big)), b.step(np.array(clipped))
        np.testing.assert_array_equal(x[0], y[0])
        np.testing.assert_array_equal(x[4]["leader_velocity"], np.array(clipped) * a.scenario.leader.max_speed)


@pytest.mark.parametrize("options, match", [
    ({"followers": np.zeros((2, 4))}, "followers"),
    ({"followers": np.full((3, 4), np.nan)}, "followers"),
    ({"leader": [1.0]}, "leader"),
    ({"init_radius": -1.0}, "init_radius"),
    ({"init_radius": float("nan")}, "init_radius"),
    ({"speed": 1.0}, "speed"),
])
def test_bad_options_raise(options, match):
    env = gym.make(ENV_ID).unwrapped
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_follower_on_the_leader_is_rejected():
    env = gym.make(ENV_ID, n_followers=1).unwrapped
    with pytest.raises(ValueError, match="on a leader"):
        env.reset(options={"followers": [[1.0, 2.0, 0.0, 0.0]], "leader": [1.0, 2.0]})


@pytest.mark.parametrize("kwargs, match", [
    ({"alpha": 1.0}, "alpha"), ({"alpha": -2}, "alpha"), ({"A": 0.0}, "A"), ({"k": -0.1}, "k"),
    ({"R": 0}, "R"), ({"dt": -0.1}, "dt"), ({"n_followers": 0}, "n_followers"),
    ({"n_followers": 2.5}, "n_followers"), ({"leader_max_speed": float("inf")}, "leader_max_speed"),
    ({"init_radius": -1}, "init_radius"), ({"horizon": 0}, "horizon"), ({"escape_factor": 1.0}, "escape_factor"),
    ({"scenario": "case9"}, "scenario"), ({"render_mode": "ascii"}, "render_mode"),
    ({"observation_encoding": "graph"}, "observation_encoding"), ({"graph": ((0, 0),)}, "graph"),
    ({"graph": ((0, 5),)}, "graph"), ({"omega": 200.0}, "omega"), ({"rtol": 1.0}, "rtol"),
    ({"graph": "ringg"}, "graph must be one of .'none', 'ring', 'complete'."), ({"max_substeps": 0}, "max_substeps"),
    ({"robot_heading_kp": -1.0}, "robot_heading_kp"), ({"follower_model": "point", "robot_min_speed": 1.0},
                                                         "need follower_model='unicycle'"),
])
def test_bad_parameters_raise_naming_the_culprit(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ConfineEnv(**kwargs)


def test_unknown_keyword_is_a_type_error_in_pythons_wording():
    """TorchRL (and any caller probing keywords) expects Python's TypeError for an unknown keyword."""
    with pytest.raises(TypeError, match=r"ConfineEnv.__init__\(\) got an unexpected keyword argument 'frameskip'; "
                                        r"accepted: .*alpha"):
        gym.make(ENV_ID, frameskip=4)
    with pytest.raises(TypeError, match="unexpected keyword argument 'bogus'"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", bogus=1)


def test_flat_overrides_reach_their_groups():
    env = gym.make(ENV_ID, alpha=8, robot_heading_kp=4.0, rtol=1e-9, max_substeps=500, tracking_penalty=0.25).unwrapped
    sc = env.scenario
    assert (sc.physics.alpha, sc.integrator.rtol, sc.integrator.max_substeps) == (8, 1e-9, 500)
    assert sc.reward.tracking_penalty == 0.25
    assert sc.robot is not None and sc.robot.heading_kp == 4.0 and sc.follower_model == "unicycle"
    assert gym.make(ENV_ID).unwrapped.scenario.robot is None  # the point mass by default


@pytest.mark.parametrize("name, edges", [("ring", ((0, 1), (1, 2), (2, 0))), ("complete", ((0, 1), (0, 2), (1, 2))),
                                         ("none", ())])
def test_named_graphs_are_accepted(name, edges):
    by_name = gym.make(ENV_ID, graph=name, consensus_position_gain=1.0, consensus_velocity_gain=1.0).unwrapped
    by_edges = gym.make(ENV_ID, graph=edges, consensus_position_gain=1.0, consensus_velocity_gain=1.0).unwrapped
    np.testing.assert_array_equal(by_name.scenario.physics.laplacian(3), by_edges.scenario.physics.laplacian(3))
    assert by_name.scenario.physics.coupled == bool(edges)
    a, b = by_name.reset(seed=3)[0], by_edges.reset(seed=3)[0]
    for _ in range(20):
        a, b = by_name.step(np.array([0.3, -0.2]))[0], by_edges.step(np.array([0.3, -0.2]))[0]
    np.testing.assert_array_equal(a, b)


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


def test_rgb_array_render_is_headless_and_draws_each_body_where_it_is():
    """Case 1's frame spans the target circle (radius 2) plus the escape radius (3) each side, 10
    units in 500 pixels, centred on the origin, y up: so a body at (x, y) is at pixel column
    250 + 50 x, row 250 - 50 y, in its colour."""
    env = gym.make(ENV_ID, render_mode="rgb_array")
    followers = np.array([[2.0, 1.0, 0.0, 0.0], [-1.0, -2.0, 0.0, 0.0], [0.5, 3.0, 0.0, 0.0]])
    env.reset(seed=0, options={"followers": followers, "leader": np.array([3.5, 0.5])})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (500, 500, 3)

    def pixel(x, y):
        return tuple(frame[int(250 - 50 * y), int(250 + 50 * x)])

    assert pixel(3.5, 0.5) == (40, 90, 220)  # the leader
    assert all(pixel(x, y) == (200, 40, 40) for x, y in followers[:, :2])  # the followers
    assert pixel(2.0, 0.0) == (230, 80, 160)  # the target, gamma(0)
    assert pixel(-4.0, 4.0) == (250, 250, 250)  # background far from everything
    env.step(np.array([0.5, 0.5]))
    assert not np.array_equal(env.render(), frame)  # the bodies moved
    env.close()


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
        readme = (Path(__file__).resolve().parents[1] / "docs" / "environment.md").read_text()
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


def test_human_render_mode_runs_with_a_dummy_display(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make(ENV_ID, render_mode="human", horizon=0.1)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(2))
    assert env.unwrapped._renderer.window is not None
    env.close()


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
