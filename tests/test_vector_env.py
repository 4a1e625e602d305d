"""The native vector env: make_vec, bit-identity with the single env across autoresets, seeding."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import confine_env  # noqa: F401
from confine_env.vector_env import ConfineVectorEnv

ENV_ID = "confine_env/Confine-v0"


def test_make_vec_returns_the_native_env():
    venv = gym.make_vec(ENV_ID, num_envs=8, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, ConfineVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=0)
    assert obs.shape == (8, 18) and venv.observation_space.contains(obs)
    assert info["followers"].shape == (8, 3, 4) and info["_followers"].all()


def _single_reference(seed, actions, lane, mode, **kw):
    env = gym.make(ENV_ID, **kw)
    obs, _ = env.reset(seed=seed + lane)
    out, pending = [], False
    for a in actions:
        if pending:
            obs, _ = env.reset()
            out.append((obs, 0.0, False, False))
            pending = False
            continue
        obs, r, te, tr, _ = env.step(a[lane])
        if te or tr:
            if mode == AutoresetMode.NEXT_STEP:
                pending = True
            else:
                obs, _ = env.reset()
        out.append((obs, r, te, tr))
    return out


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_lane_is_bit_identical_to_single_env_across_autoresets(mode):
    kw = {"horizon": 0.4, "init_radius": 0.4}  # short episodes: several autoresets, some escapes
    venv = ConfineVectorEnv(num_envs=5, autoreset_mode=mode, **kw)
    venv.reset(seed=11)
    actions = np.random.default_rng(2).uniform(-1.3, 1.3, (70, 5, 2))
    got = []
    for a in actions:
        obs, r, te, tr, _ = venv.step(a)
        got.append((obs.copy(), r.copy(), te.copy(), tr.copy()))
    resets = 0
    for lane in (0, 3, 4):
        ref = _single_reference(11, actions, lane, mode, **kw)
        for (o, r, te, tr), (vo, vr, vte, vtr) in zip(ref, got):
            np.testing.assert_array_equal(o, vo[lane])
            assert (r, te, tr) == (vr[lane], vte[lane], vtr[lane])
            resets += te or tr
    assert resets >= 6


def test_same_step_reports_final_obs():
    venv = ConfineVectorEnv(num_envs=3, autoreset_mode=AutoresetMode.SAME_STEP, horizon=0.1)
    venv.reset(seed=0)
    for _ in range(5):
        obs, r, te, tr, info = venv.step(np.zeros((3, 2)))
    assert tr.all() and info["_final_obs"].all()
    assert info["final_obs"][0].shape == (18,) and np.isclose(info["final_info"]["t"][0], 0.1)
    assert np.all(info["t"] == 0.0)  # already reset


def test_seeding_and_bad_input():
    a = ConfineVectorEnv(num_envs=4)
    b = ConfineVectorEnv(num_envs=4)
    np.testing.assert_array_equal(a.reset(seed=3)[0], b.reset(seed=3)[0])
    np.testing.assert_array_equal(a.reset(seed=[5, 6, 7, 8])[0][1], b.reset(seed=6)[0][0])
    with pytest.raises(ValueError, match="shape"):
        a.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        a.step(np.full((4, 2), np.nan))
    with pytest.raises(ValueError, match="autoreset_mode"):
        ConfineVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.DISABLED)


def test_partial_reset_mask():
    v = ConfineVectorEnv(num_envs=3)
    v.reset(seed=0)
    for _ in range(3):
        v.step(np.full((3, 2), 0.2))
    _, info = v.reset(options={"reset_mask": np.array([False, True, False])})
    assert info["t"][1] == 0.0 and info["t"][0] > 0


def test_no_warnings_from_the_vector_api():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        v = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")
        v.reset(seed=0)
        v.step(v.action_space.sample())
        v.close()
    assert [str(w.message) for w in caught] == []


def test_threaded_vector_env_matches_one_thread():
    a = ConfineVectorEnv(num_envs=300)
    b = ConfineVectorEnv(num_envs=300, num_threads=2)
    a.reset(seed=1)
    b.reset(seed=1)
    actions = np.random.default_rng(0).uniform(-1, 1, (20, 300, 2))
    for act in actions:
        ra, rb = a.step(act), b.step(act)
        np.testing.assert_array_equal(ra[0], rb[0])
        np.testing.assert_array_equal(ra[1], rb[1])
