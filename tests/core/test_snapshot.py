"""Snapshot and restore of the full simulator state (the planning-state API): exact, cheap to
clone one lane into many, and never disturbing the episode it was taken from."""

from __future__ import annotations

import numpy as np
import pytest

from confine_env.core.engine import BatchEngine
from confine_env.core.scenarios import make_scenario


def _engine(b: int, **kw) -> BatchEngine:
    eng = BatchEngine(make_scenario("case1", **kw), b)
    eng.reset(np.arange(b), [np.random.default_rng(s) for s in range(b)], {"init_radius": 0.3})
    return eng


@pytest.mark.parametrize("kw", [{}, {"follower_model": "unicycle"}, {"n_leaders": 2}])
def test_restore_then_replay_is_bit_identical(kw):
    eng = _engine(3, **kw)
    rng = np.random.default_rng(0)
    m = eng.n_leaders
    for _ in range(30):
        eng.step(rng.uniform(-1, 1, (3, m, 2)))
    snap = eng.snapshot()
    actions = rng.uniform(-1, 1, (40, 3, m, 2))
    first = [eng.step(a).obs.copy() for a in actions]
    after = eng.snapshot()
    eng.restore(snap)
    second = [eng.step(a).obs.copy() for a in actions]
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)
    for name, value in eng.snapshot().items():
        np.testing.assert_array_equal(value, after[name], err_msg=name)


def test_clone_one_lane_into_many_and_leave_the_source_untouched():
    src = _engine(2)
    rng = np.random.default_rng(1)
    for _ in range(25):
        src.step(rng.uniform(-1, 1, (2, 2)))
    before = src.snapshot()
    planner = BatchEngine(src.scenario, 8)
    planner.restore(src.snapshot(1), np.arange(8))  # lane 1, eight times
    out = planner.step(np.zeros((8, 2)))
    assert np.all(out.obs == out.obs[0])  # every clone is the same episode
    lone = src.take([1])
    np.testing.assert_array_equal(lone.step(np.zeros((1, 2))).obs[0], out.obs[0])
    for name, value in src.snapshot().items():  # planning never changed the real episode
        np.testing.assert_array_equal(value, before[name], err_msg=name)


@pytest.mark.parametrize("n_leaders", [1, 3])
def test_one_lanes_info_is_that_lane_of_every_lanes_info(n_leaders):
    """``lane_info`` (the single env's, written out key by key for speed) and ``infos`` (every
    lane's) give the same keys, in :data:`INFO_KEYS` order, and lane b's values, with Python
    scalars where the batch has a vector."""
    from confine_env.core.engine import INFO_KEYS

    engine = BatchEngine(make_scenario("case1", n_followers=2, n_leaders=n_leaders), 3)
    engine.reset(np.arange(3), [np.random.default_rng(k) for k in range(3)])
    engine.step(np.random.default_rng(5).uniform(-1, 1, (3, n_leaders, 2)))
    every = engine.infos()
    assert tuple(every) == INFO_KEYS
    for lane in range(3):
        one = engine.lane_info(lane)
        assert tuple(one) == INFO_KEYS
        for key in INFO_KEYS:
            np.testing.assert_array_equal(one[key], every[key][lane], err_msg=key)
            assert np.ndim(one[key]) == np.ndim(every[key]) - 1, key
            if np.ndim(one[key]) == 0:
                assert type(one[key]) in (float, bool, int), key
