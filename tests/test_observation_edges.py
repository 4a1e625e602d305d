"""Observation edge cases that tests/test_observations.py does not reach: a non-finite state entry
encodes as 0 (the encoder's documented NaN rule), and values exactly at a bound pass unchanged."""

from __future__ import annotations

import numpy as np

from confine_env.env import ConfineEnv


def test_a_nan_state_entry_encodes_as_zero_and_leaves_the_others_alone():
    env = ConfineEnv(n_followers=2)
    env.reset(seed=0)
    before = env.engine.observe()[0, 0].copy()
    env.engine.fol[0, 1, 0] = np.nan  # follower 1's x: observation entry 6 + 4 = 10
    env.engine.fol[3, 0, 0] = np.nan  # follower 0's v_y: entry 9
    obs = env.engine.observe()[0, 0]
    assert obs[10] == 0.0 and obs[9] == 0.0
    keep = np.ones(obs.size, bool)
    keep[[9, 10]] = False
    np.testing.assert_array_equal(obs[keep], before[keep])


def test_values_at_the_bounds_are_kept():
    env = ConfineEnv(n_followers=1)
    env.reset(seed=0)
    sc = env.scenario
    e = env.engine
    e.target_pos[:, 0] = 0.0
    e.leader[:, 0, 0] = [10.0 * sc.physics.R, -10.0 * sc.physics.R]
    e.leader_vel[:, 0, 0] = [sc.leader_max_speed, -sc.leader_max_speed]
    e.fol[:, 0, 0] = [-10.0 * sc.physics.R, 10.0 * sc.physics.R, 10.0 * sc.velocity_scale, -10.0 * sc.velocity_scale]
    np.testing.assert_array_equal(e.observe()[0, 0, [0, 1, 4, 5, 6, 7, 8, 9]], [10, -10, 1, -1, -10, 10, 10, -10])
