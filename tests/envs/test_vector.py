"""The native vector env: make_vec, bit-identity with the single env across autoresets, seeding."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import confine_env  # noqa: F401
from confine_env.envs.single import ConfineEnv
from confine_env.envs.vector import ConfineVectorEnv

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


ESCAPING = [[2.0, 0.0, -3.0, 0.0]]  # one follower running away from the leader: escapes after about 50 steps


def _lane_reference(mode, seed, actions, lane, escaping=False, **kw):
    """What lane ``lane`` of a vector env in ``mode`` must return at each step, from a ConfineEnv with
    the same seed and actions: (obs, reward, terminated, truncated, info, final), where ``final`` is
    the ended episode's last (obs, info) in SAME_STEP mode and None otherwise."""
    env = ConfineEnv(**kw)
    env.reset(seed=seed + lane)
    if escaping:  # as the vector env's masked reset: the lane's stream goes on, the option replaces the draw
        env.reset(options={"followers": ESCAPING})
    out, pending = [], False
    for a in actions:
        if pending:  # NEXT_STEP: this step is the reset; its action is ignored
            obs, info = env.reset()
            out.append((obs, 0.0, False, False, info, None))
            pending = False
            continue
        obs, r, te, tr, info = env.step(a[lane])
        final = None
        if (te or tr) and mode == AutoresetMode.SAME_STEP:
            final = (obs, info)
            obs, info = env.reset()
        pending = (te or tr) and mode == AutoresetMode.NEXT_STEP
        out.append((obs, r, te, tr, info, final))
    return out


def _assert_lane_info(got: dict, lane: int, want: dict):
    assert set(want) <= set(got)
    for key, value in want.items():
        np.testing.assert_array_equal(got[key][lane], value, err_msg=key)


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_final_obs_and_infos_are_the_single_envs_across_an_escape_and_a_truncation(mode):
    """Lane 0 escapes (terminates) before the horizon, lanes 1 and 2 are truncated at it (1.6 = 80
    steps). Every step, each lane's observation, reward, flags and info equal a ConfineEnv's with the
    same seed and actions. SAME_STEP: on the ending step ``final_obs[lane]`` / ``final_info`` are
    exactly that env's last observation and info and the returned observation is already its reset
    observation; lanes that did not end are masked out. NEXT_STEP: the ending step returns the last
    observation, the next one the reset observation with reward 0."""
    kw = {"n_followers": 1, "horizon": 1.6}
    venv = ConfineVectorEnv(num_envs=3, autoreset_mode=mode, **kw)
    venv.reset(seed=20)
    venv.reset(options={"reset_mask": np.array([True, False, False]), "followers": ESCAPING})
    actions = np.random.default_rng(3).uniform(-0.2, 0.2, (100, 3, 2))  # gentle: lanes 1, 2 stay
    refs = [_lane_reference(mode, 20, actions, lane, escaping=lane == 0, **kw) for lane in range(3)]
    ended = {0: [], 1: [], 2: []}
    for k, a in enumerate(actions):
        obs, reward, term, trunc, info = venv.step(a)
        for lane, ref in enumerate(refs):
            s_obs, s_r, s_te, s_tr, s_info, final = ref[k]
            np.testing.assert_array_equal(obs[lane], s_obs)
            assert (reward[lane], term[lane], trunc[lane]) == (s_r, s_te, s_tr)
            _assert_lane_info(info, lane, s_info)
            if s_te or s_tr:
                ended[lane].append((k, (s_info if final is None else final[1])["termination_reason"]))
            if final is None:
                assert "_final_obs" not in info or (not info["_final_obs"][lane] and info["final_obs"][lane] is None)
                assert "_final_info" not in info or not info["_final_info"][lane]
                continue
            assert info["_final_obs"][lane] and info["_final_info"][lane]
            np.testing.assert_array_equal(info["final_obs"][lane], final[0])
            _assert_lane_info(info["final_info"], lane, final[1])
            assert not np.array_equal(info["final_obs"][lane], obs[lane])
    assert len(ended[0]) == 1 and ended[0][0][0] < 79 and ended[0][0][1] == 1  # escaped, once, before the horizon
    assert ended[1] == ended[2] == [(79, 0)]  # truncated after exactly 80 steps
    last = refs[1][79][5][1] if mode == AutoresetMode.SAME_STEP else refs[1][79][4]
    assert np.isclose(last["t"], 1.6)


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
        ConfineVectorEnv(num_envs=2, autoreset_mode="sometimes")
    for kwargs, name in (({"num_envs": 2.5}, "num_envs"), ({"num_envs": 0}, "num_envs"),
                         ({"num_envs": 2, "num_threads": 1.5}, "num_threads"),
                         ({"num_envs": 2, "num_threads": 0}, "num_threads")):
        with pytest.raises(ValueError, match=name):
            ConfineVectorEnv(**kwargs)


def test_several_leaders_point_to_the_multi_leader_env():
    with pytest.raises(ValueError, match="multi_leader_v1"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", n_leaders=2)


def test_disabled_autoreset_leaves_resets_to_the_caller():
    """DISABLED mode (TorchRL's preference): ended lanes stay ended until reset with a mask, and each
    lane stays bit-identical to a single env with the same seed."""
    v = ConfineVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.DISABLED, n_followers=1)
    single = ConfineEnv(n_followers=1)
    escaping = [[2.0, 0.0, 3.0, 0.0]]
    v.reset(seed=[0, 1])
    v.reset(options={"reset_mask": np.array([True, False]), "followers": escaping})
    single.reset(seed=0, options={"followers": escaping})
    for _ in range(500):
        obs, reward, term, trunc, info = v.step(np.zeros((2, 2)))
        s_obs, s_reward, s_term, *_ = single.step(np.zeros(2))
        np.testing.assert_array_equal(obs[0], s_obs)
        assert reward[0] == s_reward
        if term[0]:
            break
    assert term[0] and not term[1] and s_term
    with pytest.raises(ValueError, match="reset_mask"):
        v.step(np.zeros((2, 2)))
    obs, info = v.reset(seed=[7, None], options={"reset_mask": term})
    np.testing.assert_array_equal(obs[0], ConfineEnv(n_followers=1).reset(seed=7)[0])
    assert info["t"][0] == 0.0 and info["t"][1] > 0
    v.step(np.zeros((2, 2)))  # both lanes run again


def test_info_keys_and_dtypes_never_change():
    """Same keys and dtypes after reset, during the episode and at termination (TorchRL builds
    its specs from the first info)."""
    v = ConfineVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP, n_followers=1)
    _, first = v.reset(seed=0, options={"followers": [[2.0, 0.0, 3.0, 0.0]]})
    signature = {k: (np.asarray(x).dtype, np.asarray(x).shape) for k, x in first.items()}
    for _ in range(300):
        *_, info = v.step(np.zeros((2, 2)))
        common = {k: x for k, x in info.items() if not k.startswith(("final", "_final"))}
        assert {k: (np.asarray(x).dtype, np.asarray(x).shape) for k, x in common.items()} == signature
        if "final_info" in info:
            final = info["final_info"]
            assert {k: (x.dtype, x.shape) for k, x in final.items()} == signature
            assert final["termination_reason"].tolist() == [1, 1]
            break
    else:
        raise AssertionError("the escaping follower never terminated the episode")


def test_partial_reset_mask():
    v = ConfineVectorEnv(num_envs=3)
    v.reset(seed=0)
    for _ in range(3):
        v.step(np.full((3, 2), 0.2))
    _, info = v.reset(options={"reset_mask": np.array([False, True, False])})
    assert info["t"][1] == 0.0 and info["t"][0] > 0


def test_a_step_before_every_lane_was_reset_is_refused():
    """Before its first reset a lane holds a placeholder state, not an episode: stepping it would
    report nonsense (a leader at the target), so the step says what to do instead."""
    from gymnasium.error import ResetNeeded

    v = ConfineVectorEnv(num_envs=3)
    with pytest.raises(ResetNeeded, match=r"3 of 3 lanes \(the first: \[0, 1, 2\]\) have never been reset"):
        v.step(np.zeros((3, 2)))
    v.reset(seed=0, options={"reset_mask": np.array([False, True, False])})
    with pytest.raises(ResetNeeded, match=r"2 of 3 lanes \(the first: \[0, 2\]\)"):
        v.step(np.zeros((3, 2)))
    v.reset(seed=0)
    v.step(np.zeros((3, 2)))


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
