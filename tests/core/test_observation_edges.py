"""Observation edge cases that tests/core/test_observations.py does not reach: a non-finite state entry
encodes as 0 (the encoder's documented NaN rule), and values exactly at a bound pass unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from confine_env.envs.single import ConfineEnv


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
    e.leader_vel[:, 0, 0] = [sc.leader.max_speed, -sc.leader.max_speed]
    e.fol[:, 0, 0] = [-10.0 * sc.physics.R, 10.0 * sc.physics.R, 10.0 * sc.velocity_scale, -10.0 * sc.velocity_scale]
    np.testing.assert_array_equal(e.observe()[0, 0, [0, 1, 4, 5, 6, 7, 8, 9]], [10, -10, 1, -1, -10, 10, 10, -10])


def _sorted_state(engine, b):
    """Lane b's global state from the engine's raw arrays, followers by decreasing target distance."""
    sc = engine.scenario
    R, vmax, vscale = sc.physics.R, sc.leader.max_speed, sc.velocity_scale
    target, tv = engine.target_pos[:, b], engine.target_vel[:, b]
    out = []
    for j in range(engine.n_leaders):
        out += [*np.clip((engine.leader[:, j, b] - target) / R, -10, 10),
                *np.clip(engine.leader_vel[:, j, b] / vmax, -1, 1)]
    out += [*np.clip(tv / vmax, -10, 10)]
    fol = engine.fol[:, :, b].T
    rel = fol[:, :2] - target
    for i in sorted(range(len(fol)), key=lambda i: -(rel[i] @ rel[i])):
        out += [*np.clip(rel[i] / R, -10, 10), *np.clip(fol[i, 2:] / vscale, -10, 10)]
    return np.array(out, dtype=np.float32)


def test_sorted_state_of_fewer_lanes_than_followers():
    """``state()`` with the sorted encoding, one lane and five followers (more followers than lanes:
    the encoder's scratch arrays are per follower), then three lanes."""
    from confine_env import make_scenario
    from confine_env.core.engine import BatchEngine

    sc = make_scenario("case1", n_followers=5, n_leaders=2)
    for lanes in (1, 3):
        engine = BatchEngine(sc, lanes, "sorted")
        rngs = [np.random.default_rng(k) for k in range(lanes)]
        engine.reset(np.arange(lanes), rngs, {"init_radius": 0.6})
        engine.step(np.random.default_rng(9).uniform(-1, 1, (lanes, 2, 2)))
        state = engine.state()
        for b in range(lanes):
            np.testing.assert_allclose(state[b], _sorted_state(engine, b), rtol=2e-6, atol=1e-6)


def test_sorted_followers_at_equal_distances_keep_their_label_order():
    """The sorted encoding's order is a stable sort by decreasing distance: followers at exactly
    the same distance from the target stay in label order, in the observation and in the state,
    for a few followers and for many (the encoder sorts each lane in place)."""
    from confine_env import make_scenario
    from confine_env.core.engine import BatchEngine

    # offsets with exactly equal squared lengths: (r, 0), (0, r), (-r, 0), (0, -r), (3 s, 4 s), ...
    base = np.array([[1, 0], [0, 1], [-1, 0], [0, -1], [0.75, 1], [1, 0.75], [-0.75, 1], [1, -0.75]])
    for n in (4, 40):
        sc = make_scenario("case1", n_followers=n)
        engine = BatchEngine(sc, 2, "sorted")
        engine.reset(np.arange(2), [np.random.default_rng(k) for k in range(2)], {"init_radius": 0.6})
        rng = np.random.default_rng(n)
        for b in range(2):
            engine.target_pos[:, b] = 0.0  # so that the offsets are the relative positions, exactly
            offsets = base[rng.integers(0, len(base), n)] * rng.choice([0.125, 0.25, 0.5], n)[:, None]
            engine.fol[:2, :, b] = offsets.T
            engine.fol[2:, :, b] = rng.normal(size=(2, n))
        obs, state = engine.observe(), engine.state()
        for b in range(2):
            rel = engine.fol[:2, :, b].T
            d2 = rel[:, 0] * rel[:, 0] + rel[:, 1] * rel[:, 1]
            assert len(np.unique(d2)) < n  # there are ties to keep
            order = np.argsort(-d2, kind="stable")
            expected = np.concatenate([np.clip(rel[order] / sc.physics.R, -10, 10),
                                       np.clip(engine.fol[2:, order, b].T / sc.velocity_scale, -10, 10)], axis=1)
            np.testing.assert_array_equal(obs[b, 0, 6:].reshape(n, 4), expected.astype(np.float32))
            np.testing.assert_array_equal(state[b, 6:].reshape(n, 4), expected.astype(np.float32))


def test_a_nan_follower_is_listed_last_by_the_sorted_encoding():
    """As numpy's argsort does with a NaN key: the other followers keep their distance order."""
    from confine_env import make_scenario
    from confine_env.core.engine import BatchEngine

    engine = BatchEngine(make_scenario("case1", n_followers=4), 1, "sorted")
    engine.reset(np.arange(1), [np.random.default_rng(0)], {"init_radius": 0.6})
    engine.target_pos[:, 0] = 0.0
    engine.fol[:2, :, 0] = np.array([[0.1, 0.0], [np.nan, 0.0], [0.3, 0.0], [0.2, 0.0]]).T
    engine.fol[2, :, 0] = [1.0, 2.0, 3.0, 4.0]  # labels, visible in the velocity entries
    engine.fol[3, :, 0] = 0.0
    vx = engine.observe()[0, 0, 6:].reshape(4, 4)[:, 2] * engine.scenario.velocity_scale
    np.testing.assert_allclose(vx, [3.0, 4.0, 1.0, 2.0], rtol=1e-6)


def test_the_encoders_refuse_an_output_that_is_not_c_contiguous():
    """They write through one flat view of ``out``: a Fortran-ordered ``out`` would be filled in
    the wrong order and a strided one copied, so both are refused (a strided one when compiling)."""
    from numba.core.errors import TypingError

    from confine_env import make_scenario
    from confine_env.core.engine import BatchEngine
    from confine_env.core.observations import encode_agents_into, encode_state_into

    e = BatchEngine(make_scenario("case1", n_followers=2), 2)
    e.reset(np.arange(2), [np.random.default_rng(k) for k in range(2)])
    args = (e.fol, e.leader, e.leader_vel, e.target_pos, e.target_vel, e._config.scales)
    with pytest.raises(ValueError, match="C-contiguous"):
        encode_agents_into(*args, np.empty((2, 1, e.obs_size), dtype=np.float32, order="F"))
    with pytest.raises(ValueError, match="C-contiguous"):
        encode_state_into(*args, np.empty((2, e.state_size), dtype=np.float32, order="F"))
    with pytest.raises((ValueError, TypingError)):
        encode_agents_into(*args, np.empty((2, 1, 2 * e.obs_size), dtype=np.float32)[..., ::2])
