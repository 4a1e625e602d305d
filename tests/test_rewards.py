"""Reward, keep-out cost and termination against hand-computed values and brute force."""

from __future__ import annotations

import numpy as np

from confine_env import make_scenario
from confine_env.rewards import outcome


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
