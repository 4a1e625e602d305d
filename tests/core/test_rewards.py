"""Reward, keep-out cost and termination against hand-computed values and brute force."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from confine_env import make_scenario
from confine_env.core.rewards import outcome


def _fol(points):
    p = np.asarray(points, float)
    f = np.zeros((4, len(p), 1))
    f[0:2, :, 0] = p.T
    return f


def test_reward_values():
    sc = make_scenario("case1", outside_penalty=0.5)
    target = np.array([[0.0], [0.0]])
    far = np.array([[5.0], [0.0]])
    out = outcome(_fol([[0.5, 0], [0, 1.5], [0, -0.2]]), far, far, target, sc)
    assert np.isclose(out["reward"][0], 2 / 3 - 0.5 * (0.5 / 3))
    assert out["cost"][0] == 0.0 and not out["confined"][0] and not out["escaped"][0]
    out = outcome(_fol([[0.5, 0], [10.0, 0], [0, 0]]), far, far, target, sc)
    assert out["escaped"][0]
    assert np.isclose(out["reward"][0], 2 / 3 - 0.5 * (2.0 / 3))  # the outside term is capped


def test_keepout_cost_is_exact_on_the_chord():
    sc = make_scenario("case1")
    rng = np.random.default_rng(0)
    target = np.zeros((2, 1))
    for _ in range(300):
        a, b = rng.uniform(-2.5, 2.5, (2, 2))
        s = np.linspace(0, 1, 20001)
        brute = np.min(np.linalg.norm(a[None] + s[:, None] * (b - a)[None], axis=1))
        if abs(brute - 1.0) < 1e-3:
            continue
        out = outcome(_fol([[0, 0]]), a[:, None], b[:, None], target, sc)
        assert out["cost"][0] == float(brute < 1.0)


def test_confined_flag_is_sticky():
    sc = make_scenario("case1")
    target = np.zeros((2, 1))
    far = np.array([[3.0], [0.0]])
    flag = np.array([False])
    out = outcome(_fol([[0, 0]]), far, far, target, sc, confined=flag)
    assert not out["confined"][0]


def test_tracking_penalty():
    sc = make_scenario("case1", tracking_penalty=0.5)
    target = np.zeros((2, 1))
    far = np.array([[5.0], [0.0]])
    out = outcome(_fol([[0.5, 0], [0, 0.2], [0, 0]]), far, far, target, sc)
    assert np.isclose(out["reward"][0], 1.0 - 0.5 * (0.7 / 3))


# ------------------------------------------------------------------ property tests against numpy
# The reward written here from its definition (the rewards.py docstring), independently of the
# compiled code: per lane, with d_i the follower-target distances at the step's end,
#   r = mean_i 1[d_i < R] - outside * mean_i min(max(0, d_i / R - 1), ef - 1)
#       - tracking * mean_i min(d_i / R, ef) - keepout * c,
# c = 1 when some leader's straight chord (start to end, relative to the target) comes within R.

def _segment_distance(a, b):
    """Distance from the origin to the segment [a, b] (arrays (..., 2)), by cases: an end point, or
    the foot of the perpendicular (|a x b| / |b - a|) when it falls inside the segment."""
    ab = b - a
    length2 = np.sum(ab * ab, axis=-1)
    ends = np.minimum(np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1))
    inside = (np.sum(-a * ab, axis=-1) > 0) & (np.sum(b * ab, axis=-1) > 0) & (length2 > 0)
    cross = np.abs(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])
    foot = np.divide(cross, np.sqrt(length2), out=np.full_like(cross, np.inf), where=length2 > 0)
    return np.where(inside, np.minimum(foot, ends), ends)


def _numpy_outcome(fol_xy, target, rel0, rel1, reward, confined):
    """fol_xy (B, N, 2), target (B, 2), rel0 / rel1 (B, M, 2) leader minus target at the step's start
    / end; ``reward`` is ``(R, escape_factor, (outside, tracking, keepout) penalties)``."""
    R, ef, (outside, tracking, keepout) = reward
    d = np.sqrt(np.sum((fol_xy - target[:, None, :]) ** 2, axis=2))  # (B, N)
    inside = (d < R).mean(axis=1)
    out_term = np.minimum(np.maximum(0.0, d / R - 1.0), ef - 1.0).mean(axis=1)
    track = np.minimum(d / R, ef).mean(axis=1)
    lead = _segment_distance(rel0, rel1)  # (B, M)
    cost = (lead.min(axis=1) < R).astype(float)
    return {
        "reward": inside - outside * out_term - tracking * track - keepout * cost,
        "cost": cost,
        "escaped": np.any(d > ef * R, axis=1),
        "outside": np.any(d >= R, axis=1),
        "confined": confined & (inside == 1.0) & (cost == 0.0),
        "leader_distance": lead.min(axis=1),
        "leader_cost": (lead < R).astype(float).T,
        "d": d,
    }


_DIRECTIONS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


@st.composite
def _steps(draw):
    """A batch of lanes: R, every penalty non-zero, followers at distances from 0 to beyond the escape
    radius (exactly 0, R and ef R among them, on the axes so that the distance is exact), 1-3 leaders."""
    R = draw(st.sampled_from([1.0, 0.5, 2.0, 38.0]))
    ef = draw(st.sampled_from([1.5, 2.0, 3.0, 4.25]))
    penalties = [draw(st.floats(0.01, 4.0)) for _ in range(3)]
    b, n, m = draw(st.integers(1, 3)), draw(st.integers(1, 5)), draw(st.integers(1, 3))
    ratio = st.one_of(st.sampled_from([0.0, 1.0, ef, 0.5, 1.25, 1.5 * ef]), st.floats(0.0, 1.6 * ef))
    target = np.array([[draw(st.integers(-8, 8)) / 4, draw(st.integers(-8, 8)) / 4] for _ in range(b)])
    fol = np.empty((b, n, 2))
    for k in range(b):
        for i in range(n):
            u = draw(ratio)
            if draw(st.booleans()):  # on an axis: d is exactly u R
                fol[k, i] = target[k] + u * R * _DIRECTIONS[draw(st.integers(0, 3))]
            else:
                angle = draw(st.floats(0.0, 2 * np.pi))
                fol[k, i] = target[k] + u * R * np.array([np.cos(angle), np.sin(angle)])
    lead = st.floats(-3.0, 3.0)
    rel0 = np.array([[[draw(lead) * R, draw(lead) * R] for _ in range(m)] for _ in range(b)])
    rel1 = np.array([[[draw(lead) * R, draw(lead) * R] for _ in range(m)] for _ in range(b)])
    confined = np.array([draw(st.booleans()) for _ in range(b)])
    return R, ef, penalties, fol, target, rel0, rel1, confined


@settings(max_examples=80, deadline=None)
@given(case=_steps())
def test_reward_cost_and_flags_match_numpy(case):
    R, ef, (outside, tracking, keepout), fol_xy, target, rel0, rel1, confined = case
    lead = _segment_distance(rel0, rel1)
    assume(np.all(np.abs(lead - R) > 1e-9 * R))  # a chord grazing R is decided by rounding
    sc = make_scenario("case1", R=R, escape_factor=ef, outside_penalty=outside, tracking_penalty=tracking,
                       keepout_penalty=keepout)
    b, n, _ = fol_xy.shape
    fol = np.zeros((4, n, b))
    fol[0:2] = fol_xy.transpose(2, 1, 0)
    fol[2:4] = 7.0  # velocities play no part
    leader = (rel1 + target[:, None, :]).transpose(2, 1, 0)
    got = outcome(fol, rel0.transpose(2, 1, 0), leader, target.T, sc, confined=confined)
    want = _numpy_outcome(fol_xy, target, rel0, rel1, (R, ef, (outside, tracking, keepout)), confined)
    np.testing.assert_allclose(got["reward"], want["reward"], rtol=1e-12, atol=1e-12)
    for key in ("cost", "escaped", "confined", "leader_cost", "outside"):
        if key in got:  # "outside": a follower at or beyond R at the step's end
            np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    np.testing.assert_allclose(got["leader_distance"], want["leader_distance"], rtol=1e-12, atol=1e-12 * R)
    # two-sided bounds: 1 at best; the capped outside term bounds it below, even on an escape
    low = -outside * (ef - 1.0) - tracking * ef - keepout
    assert np.all(low - 1e-12 <= got["reward"]) and np.all(got["reward"] <= 1.0 - keepout * want["cost"] + 1e-12)
    all_in = np.all(want["d"] < R, axis=1)
    np.testing.assert_allclose(got["reward"][all_in], (1.0 - tracking * (want["d"] / R).mean(axis=1)
                                                       - keepout * want["cost"])[all_in], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("R", [1.0, 38.0])
def test_distance_exactly_R_counts_as_outside_and_exactly_the_escape_radius_does_not_escape(R):
    """The Definition is strict (d < R); escape is d > escape_factor R; a leader at exactly R is no cost."""
    sc = make_scenario("case1", R=R, outside_penalty=0.5, tracking_penalty=0.25, keepout_penalty=2.0)
    target = np.zeros((2, 1))
    at_R = np.array([[R], [0.0]])
    out = outcome(_fol([[R, 0.0]]), at_R, at_R, target, sc)
    assert out["reward"][0] == -0.25 * 1.0 and out["cost"][0] == 0.0 and not out["confined"][0]
    assert out["leader_distance"][0] == R and out["leader_cost"][0, 0] == 0.0  # each leader's cost is strict too
    just_in = np.nextafter(R, 0.0)
    out = outcome(_fol([[just_in, 0.0]]), np.array([[just_in], [0.0]]), at_R, target, sc)
    assert out["cost"][0] == 1.0 and out["reward"][0] == pytest.approx(1.0 - 0.25 - 2.0, abs=1e-12)
    out = outcome(_fol([[3.0 * R, 0.0]]), 3 * at_R, 3 * at_R, target, sc)
    assert not out["escaped"][0] and out["reward"][0] == pytest.approx(-0.5 * 2.0 - 0.25 * 3.0, rel=1e-12)
    out = outcome(_fol([[np.nextafter(3.0 * R, np.inf), 0.0]]), 3 * at_R, 3 * at_R, target, sc)
    assert out["escaped"][0] and out["reward"][0] == pytest.approx(-0.5 * 2.0 - 0.25 * 3.0, rel=1e-12)


def test_several_leaders_each_have_their_own_cost_and_the_lane_takes_the_closest():
    sc = make_scenario("case1", keepout_penalty=1.5)
    target = np.zeros((2, 1))
    rel0 = np.array([[[3.0], [-2.0], [0.0]], [[0.0], [0.0], [4.0]]])  # (2, M=3, B=1)
    rel1 = np.array([[[3.0], [2.0], [0.0]], [[1.0], [0.5], [1.5]]])  # leader 1's chord crosses at 0.5
    out = outcome(_fol([[0.2, 0.0]]), rel0, rel1, target, sc)
    np.testing.assert_array_equal(out["leader_cost"][:, 0], [0.0, 1.0, 0.0])
    assert out["cost"][0] == 1.0
    # leader 1 moves from (-2, 0) to (2, 0.5): its chord passes the target at 1 / sqrt(16.25)
    np.testing.assert_allclose(out["leader_distance"][0], 1.0 / np.sqrt(16.25), rtol=1e-12)
    assert out["reward"][0] == pytest.approx(1.0 - 1.5)


def test_a_leader_that_stands_still_is_measured_at_its_position():
    """A zero-length chord (the leader did not move): its closest approach is its distance, inside R
    a cost, outside none."""
    sc = make_scenario("case1", keepout_penalty=1.0)
    target = np.zeros((2, 1))
    for x, cost in ((0.5, 1.0), (1.5, 0.0)):
        at = np.array([[x], [0.0]])
        out = outcome(_fol([[0.0, 0.2]]), at, at, target, sc)
        assert out["leader_distance"][0] == x and out["cost"][0] == cost and out["leader_cost"][0, 0] == cost


def test_leash_penalty_charges_each_leader_beyond_the_leash_by_its_excess_capped_at_one():
    """Three leaders at 1.5, 2.8 and 9 R with the leash at 2.5 R: excesses 0, 0.3 and 1 (capped),
    averaged over the leaders; the keep-out cost and the Definition do not see the leash."""
    sc = make_scenario("case1", leash_factor=2.5, leash_penalty=2.0, R=2.0)
    target = np.array([[1.0], [-1.0]])
    ends = np.array([[[1.0 + 3.0], [1.0], [1.0 + 18.0 * 0.6]], [[-1.0], [-1.0 + 5.6], [-1.0 + 18.0 * 0.8]]])
    out = outcome(_fol([[1.0, -0.5]]), ends - target[:, None], ends, target, sc)
    assert out["reward"][0] == pytest.approx(1.0 - 2.0 * (0.0 + 0.3 + 1.0) / 3, rel=1e-12)
    assert out["cost"][0] == 0.0 and out["confined"][0]
    off = outcome(_fol([[1.0, -0.5]]), ends - target[:, None], ends, target, make_scenario("case1", R=2.0))
    assert off["reward"][0] == 1.0  # the default: no leash


def test_keepout_margin_charges_each_leader_by_its_depth_in_the_band_capped_at_one():
    """Band 0.5 R wide, R = 2: leaders resting at 1.4, 1.2 and 0.6 R (closest approaches equal to
    their places) are 0.2, 0.6 and 1 (capped) deep in it; one at 3 R pays nothing. The keep-out
    cost and the Definition still use R alone, and without the options the reward is unchanged."""
    sc = make_scenario("case1", keepout_margin=0.5, keepout_margin_penalty=3.0, R=2.0)
    target = np.array([[0.0], [0.0]])
    at = np.array([[[2.8], [0.0], [0.0], [-6.0]], [[0.0], [2.4], [-1.2], [0.0]]])
    out = outcome(_fol([[0.0, 0.5]]), at, at, target, sc)
    assert out["reward"][0] == pytest.approx(1.0 - 3.0 * (0.2 + 0.6 + 1.0 + 0.0) / 4, rel=1e-12)
    assert out["cost"][0] == 1.0 and out["leader_cost"][:, 0].tolist() == [0.0, 0.0, 1.0, 0.0]
    plain = outcome(_fol([[0.0, 0.5]]), at, at, target, make_scenario("case1", R=2.0))
    assert plain["reward"][0] == 1.0 and plain["cost"][0] == 1.0
    with pytest.raises(ValueError, match="keepout_margin_penalty needs a keepout_margin"):
        make_scenario("case1", keepout_margin_penalty=1.0)
    with pytest.raises(ValueError, match="keepout_margin"):
        make_scenario("case1", keepout_margin=-0.1)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_leash_factor_range_is_named(bad):
    with pytest.raises(ValueError, match="leash_factor"):
        make_scenario("case1", leash_factor=bad)


def test_a_leader_beyond_the_leash_ends_the_episode_only_when_asked():
    from confine_env.core.engine import BatchEngine, reason_name

    for terminate in (False, True):
        sc = make_scenario("case1", leash_factor=2.0, terminate_on_leash=terminate, horizon=1.0)
        engine = BatchEngine(sc, 2)
        engine.reset(np.arange(2), [np.random.default_rng(s) for s in (0, 1)], {"init_radius": 0.0})
        engine.leader[:, 0, 1] = engine.target_pos[:, 1] + [1.99, 0.0]  # lane 1: just inside the leash
        action = np.zeros((2, 2))
        action[1] = [1.0, 0.0]  # ... and moving out by 15 * 0.02 = 0.3 R in one step
        res = engine.step(action)
        assert not res.terminated[0]
        assert res.terminated[1] == terminate
        assert reason_name(res.reason[1]) == ("leader_left_leash" if terminate else "none")
    with pytest.raises(ValueError, match="finite leash_factor"):
        make_scenario("case1", terminate_on_leash=True)
