"""Property tests: arbitrary finite actions and alpha keep observations in the space and rewards finite."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from confine_env.env import ConfineEnv

finite32 = st.floats(allow_nan=False, allow_infinity=False, width=32)
actions = st.lists(st.tuples(finite32, finite32), min_size=1, max_size=40)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(alpha=st.floats(1.5, 10.0), seq=actions, seed=st.integers(0, 2**31 - 1),
       encoding=st.sampled_from(["plain", "sorted"]), model=st.sampled_from(["point", "unicycle"]))
def test_any_finite_actions_keep_obs_in_space_and_rewards_finite(alpha, seq, seed, encoding, model):
    env = ConfineEnv(alpha=alpha, dt=0.05, observation_encoding=encoding, init_radius=0.5, follower_model=model)
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    for a in seq:
        obs, r, term, trunc, info = env.step(np.array(a, dtype=np.float32))
        assert env.observation_space.contains(obs), obs
        assert np.isfinite(r)
        assert np.all(np.isfinite(info["followers"]))
        if term or trunc:
            obs, _ = env.reset()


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
