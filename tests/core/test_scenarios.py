"""``make_scenario``: flat keywords reach their groups, named graphs, and bad parameters raise
naming the culprit in Python's wording."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401
from confine_env.envs.single import ConfineEnv

ENV_ID = "confine_env/Confine-v0"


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
