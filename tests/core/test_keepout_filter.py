"""The keep-out safety filter (scenario option ``keepout_filter``): safe velocities pass unchanged,
unsafe ones are cut no more than needed, and under random actions no leader that starts outside
the keep-out disk ever enters it, measured by the env's own keep-out check."""

import numpy as np
import pytest

from confine_env.core.engine import BatchEngine
from confine_env.core.keepout_filter import filter_keepout
from confine_env.core.rewards import closest_approach
from confine_env.core.scenarios import make_scenario

R, DT, VMAX = 1.0, 0.02, 15.0


def _chord_minimum(p, u, d, samples=200_001):
    """The closest approach of ``p + s (u dt - d)``, s in [0, 1], by dense sampling (the reference)."""
    s = np.linspace(0.0, 1.0, samples)[:, None]
    return np.hypot(*(p + s * (u * DT - d)).T).min()


def _filtered(p, u, d, margin):
    vel = np.array(u, dtype=float).reshape(2, 1, 1)
    leader = np.array(p, dtype=float).reshape(2, 1, 1)
    target = np.zeros((2, 1))
    filter_keepout(vel, leader, target, np.array(d, dtype=float).reshape(2, 1), DT, (1.0 + margin) * R, VMAX)
    return vel[:, 0, 0]


def test_a_safe_velocity_passes_unchanged():
    rng = np.random.default_rng(1)
    for _ in range(200):
        p = rng.normal(size=2)
        p *= rng.uniform(1.2, 3.0) / np.hypot(*p)
        u = rng.uniform(-VMAX, VMAX, 2)
        d = rng.uniform(-0.01, 0.01, 2)
        if _chord_minimum(p, u, d) > 1.05 * R + 1e-9:
            assert np.array_equal(_filtered(p, u, d, 0.05), u)


@pytest.mark.parametrize("seed", range(3))
def test_an_unsafe_velocity_is_cut_to_the_margin_and_no_further(seed):
    rng = np.random.default_rng(seed)
    margin, cut = 0.05, 0
    while cut < 50:
        angle = rng.uniform(0.0, 2.0 * np.pi)
        p = rng.uniform(1.05, 1.3) * np.array([np.cos(angle), np.sin(angle)])
        u = rng.uniform(-VMAX, VMAX, 2)
        d = rng.uniform(-0.004, 0.004, 2)
        if _chord_minimum(p, u, d) >= (1.0 + margin) * R:
            continue
        cut += 1
        v = _filtered(p, u, d, margin)
        assert np.all(np.abs(v) <= VMAX)
        # safe (to the dense sampling's resolution) and on the margin: a smaller cut would not be safe
        assert _chord_minimum(p, v, d) == pytest.approx((1.0 + margin) * R, abs=1e-6)
        e = p / np.hypot(*p)
        assert np.dot(v - u, e) > 0.0  # the change is outward along p only (up to the speed bound)


def test_a_leader_in_the_margin_band_does_not_come_closer_and_is_not_thrown_out():
    """Inside the band the filter keeps the distance the leader has: it cuts the inward part of the
    chord to zero, no further (a 1-ulp mismatch between two distance formulas once sent about 3%
    of such leaders to the outward corner of the speed box)."""
    rng = np.random.default_rng(3)
    for _ in range(500):
        angle = rng.uniform(0.0, 2.0 * np.pi)
        e = np.array([np.cos(angle), np.sin(angle)])
        p = rng.uniform(1.0, 1.05) * e
        u = rng.uniform(-3.0, 3.0, 2) - rng.uniform(0.1, 3.0) * e  # inward, far from the speed bound
        d = rng.uniform(-0.002, 0.002, 2)
        v = _filtered(p, u, d, 0.05)
        if np.array_equal(v, u):
            assert _chord_minimum(p, u, d, 2001) >= np.hypot(*p) - 1e-12  # it was not inward after all
            continue
        radial = np.dot(v * DT - d, e) / DT  # the approach loses only radial^2: 1e-8 of it is below rounding
        assert abs(radial) < 1e-6  # the inward part cut, and nothing pushed outward
        assert closest_approach(*p, *(p + v * DT - d)) >= np.hypot(*p) * (1.0 - 1e-15)
        assert np.allclose(v - u, np.dot(v - u, e) * e, atol=1e-12)  # the change is along p only


def test_under_random_actions_no_leader_enters_the_keepout_disk():
    sc = make_scenario("case1", n_leaders=3, init_radius=0.4, keepout_filter=1e-6, residual=-1, residual_scale=0.5)
    unfiltered = make_scenario("case1", n_leaders=3, init_radius=0.4, residual=-1, residual_scale=0.5)
    entered = {}
    for name, scenario in (("filtered", sc), ("unfiltered", unfiltered)):
        engine = BatchEngine(scenario, 64)
        engine.reset(np.arange(64), [np.random.default_rng(i) for i in range(64)])
        rng = np.random.default_rng(0)
        closest = np.inf
        for _ in range(60):
            result = engine.step(rng.uniform(-1.0, 1.0, (64, 3, 2)))
            closest = min(closest, result.leader_distance.min())  # the env's own chord check
        entered[name] = closest
    assert entered["filtered"] >= R
    assert entered["unfiltered"] < R  # the check can fail: without the filter random leaders do enter


def test_a_margin_below_the_open_loops_clearance_leaves_the_phased_leaders_bit_for_bit():
    paths = []
    for margin in (None, 1e-10, 1e-6):
        sc = make_scenario("case1", n_leaders=3, init_radius=0.4, keepout_filter=margin, residual=-1,
                           residual_scale=0.5)
        engine = BatchEngine(sc, 16)
        engine.reset(np.arange(16), [np.random.default_rng(i) for i in range(16)])
        for _ in range(200):
            engine.step(np.zeros((16, 3, 2)))
        paths.append(np.concatenate([engine.leader.ravel(), engine.fol.ravel()]))
    assert np.array_equal(paths[0], paths[1])
    assert not np.array_equal(paths[0], paths[2])  # a margin above the orbit's clearance does act


def test_off_by_default_and_a_margin_must_be_positive():
    assert make_scenario("case1").leader.keepout_filter is None
    with pytest.raises(ValueError, match=r"keepout_filter.*\(0\.0, inf\]"):
        make_scenario("case1", keepout_filter=0.0)
