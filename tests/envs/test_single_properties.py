"""Property tests: arbitrary finite actions and alpha give clipped leader velocities, observations and
rewards that are the documented functions of the state, and bad inputs raise naming the culprit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from confine_env.envs.single import ConfineEnv

finite32 = st.floats(allow_nan=False, allow_infinity=False, width=32)
actions = st.lists(st.tuples(finite32, finite32), min_size=1, max_size=40)


def _expected_obs(env, info, sort):
    """The observation from the info's physical state, written from the spec's table: positions
    relative to the target / R, target velocity (central difference of gamma) and the leader's last
    velocity / leader_max_speed, follower velocities / velocity_scale; clipped to +-10 (+-1 for the
    leader velocity)."""
    sc = env.scenario
    p = sc.physics
    R, vmax, vscale = p.R, sc.leader.max_speed, p.R * np.sqrt(p.A * (p.alpha - 1.0)) / p.R**p.alpha
    eps = 1e-6
    g = sc.trajectory.position
    tv = (g(np.array([(info["t"] + eps) / sc.T])) - g(np.array([(info["t"] - eps) / sc.T])))[:, 0] / (2 * eps)
    head = [*np.clip((info["leader"] - info["target"]) / R, -10, 10), *np.clip(tv / vmax, -10, 10),
            *np.clip(info["leader_velocity"] / vmax, -1, 1)]
    fol = info["followers"]
    rel = fol[:, :2] - info["target"]
    order = np.argsort(-(rel[:, 0] ** 2 + rel[:, 1] ** 2), kind="stable") if sort else range(len(fol))
    rows = [[*np.clip(rel[i] / R, -10, 10), *np.clip(fol[i, 2:] / vscale, -10, 10)] for i in order]
    return np.array(head + [x for row in rows for x in row], dtype=np.float32)


def _expected_reward(env, info):
    sc = env.scenario
    R, ef, w = sc.physics.R, sc.reward.escape_factor, sc.reward
    d = np.hypot(*(info["followers"][:, :2] - info["target"]).T)
    return ((d < R).mean() - w.outside_penalty * np.minimum(np.maximum(d / R - 1, 0), ef - 1).mean()
            - w.tracking_penalty * np.minimum(d / R, ef).mean() - w.keepout_penalty * info["cost"])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(alpha=st.floats(1.5, 10.0), seq=actions, seed=st.integers(0, 2**31 - 1),
       encoding=st.sampled_from(["plain", "sorted"]), model=st.sampled_from(["point", "unicycle"]))
def test_any_finite_actions_act_clipped_and_obs_and_reward_follow_the_state(alpha, seq, seed, encoding, model):
    """Arbitrary finite actions (float32, huge ones included): the applied leader velocity is the
    clipped action, every observation entry is the spec's formula of the info's state (so inside the
    space because the formula clips, not because the space was checked), and the reward is the
    documented formula of that state, within its two-sided bounds."""
    env = ConfineEnv(alpha=alpha, dt=0.05, observation_encoding=encoding, init_radius=0.5, follower_model=model,
                     outside_penalty=0.5, tracking_penalty=0.3, keepout_penalty=0.7)
    sort = encoding == "sorted"
    obs, info = env.reset(seed=seed)
    np.testing.assert_allclose(obs, _expected_obs(env, info, sort), rtol=2e-6, atol=2e-6)
    vmax = env.scenario.leader.max_speed
    for a in seq:
        a = np.array(a, dtype=np.float32)
        obs, r, term, trunc, info = env.step(a)
        np.testing.assert_array_equal(info["leader_velocity"], np.clip(a.astype(np.float64), -1, 1) * vmax)
        np.testing.assert_allclose(obs, _expected_obs(env, info, sort), rtol=2e-6, atol=2e-6)
        assert env.observation_space.contains(obs)
        assert np.all(np.isfinite(info["followers"]))
        assert r == pytest.approx(_expected_reward(env, info), rel=1e-12, abs=1e-12)
        assert -0.5 * 2.0 - 0.3 * 3.0 - 0.7 <= r <= 1.0
        if term or trunc:
            obs, info = env.reset()
            np.testing.assert_allclose(obs, _expected_obs(env, info, sort), rtol=2e-6, atol=2e-6)


@settings(max_examples=25, deadline=None)
@given(bad=st.sampled_from([np.nan, np.inf, -np.inf]), index=st.integers(0, 1))
def test_non_finite_actions_are_rejected(bad, index):
    env = ConfineEnv()
    env.reset(seed=0)
    a = np.zeros(2)
    a[index] = bad
    with pytest.raises(ValueError, match="finite"):
        env.step(a)


@settings(max_examples=30, deadline=None)
@given(name=st.sampled_from(["A", "k", "alpha", "R", "dt", "init_radius", "leader_max_speed", "T"]),
       value=st.sampled_from([-1.0, float("nan"), float("inf"), -1e-9]))
def test_bad_parameter_values_name_the_parameter(name, value):
    with pytest.raises(ValueError, match=name):
        ConfineEnv(**{name: value})
