"""The SB3 VecEnv adapter: SB3's contract, NaN checks, truncation bootstrapping info, PPO smoke."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor, VecNormalize

from confine_env.envs.single import ConfineEnv
from confine_env.wrappers.sb3 import ConfineSB3VecEnv

ESCAPING = [[2.0, 0.0, -3.0, 0.0]]  # one follower running away from the leader: escapes after about 50 steps


def test_vecenv_contract():
    venv = ConfineSB3VecEnv(num_envs=6, horizon=0.1)
    venv.seed(4)
    obs = venv.reset()
    assert obs.shape == (6, 18) and obs.dtype == np.float32
    for _ in range(5):
        venv.step_async(np.random.default_rng(0).uniform(-1, 1, (6, 2)))
        obs, rew, dones, infos = venv.step_wait()
        assert rew.shape == (6,) and dones.shape == (6,) and len(infos) == 6
    assert dones.all()  # the 0.1 horizon is 5 steps
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (18,)
    np.testing.assert_allclose(obs[:, 0], venv.scenario.orbit_radius, rtol=1e-6)  # already reset: leader at its start


def _same_step_reference(seed, actions, lane, escaping, **kw):
    """A ConfineEnv replaying one lane with SB3's same-step autoreset: per step (obs after the
    autoreset, reward, terminated, truncated, last obs and info of the ended episode or None)."""
    env = ConfineEnv(**kw)
    env.reset(seed=seed + lane)
    if escaping:
        env.reset(options={"followers": ESCAPING})
    out = []
    for a in actions:
        obs, r, te, tr, info = env.step(a[lane])
        final = None
        if te or tr:
            final = (obs, info)
            obs, _ = env.reset()
        out.append((obs, r, te, tr, final))
    return out


def _check_sb3_steps(horizon, actions, escaping_lanes):
    n = actions.shape[1]
    kw = {"n_followers": 1, "horizon": horizon}
    venv = ConfineSB3VecEnv(num_envs=n, **kw)
    venv.seed(20)
    venv.reset()
    mask = np.isin(np.arange(n), escaping_lanes)
    # once (indices=[0]): reset the masked lanes from ESCAPING, their streams going on
    venv.env_method("reset", options={"reset_mask": mask, "followers": ESCAPING}, indices=[0])
    refs = [_same_step_reference(20, actions, lane, lane in escaping_lanes, **kw) for lane in range(n)]
    flags = {lane: [] for lane in range(n)}
    for k, a in enumerate(actions):
        venv.step_async(a)
        obs, rew, dones, infos = venv.step_wait()
        assert rew.dtype == np.float32 and dones.dtype == bool
        for lane, ref in enumerate(refs):
            s_obs, s_r, s_te, s_tr, final = ref[k]
            np.testing.assert_array_equal(obs[lane], s_obs)
            assert rew[lane] == np.float32(s_r) and dones[lane] == (s_te or s_tr)
            if final is None:
                assert infos[lane] == {}
                continue
            assert {"terminal_observation", "TimeLimit.truncated", "confined", "termination_reason"} <= set(infos[lane])
            np.testing.assert_array_equal(infos[lane]["terminal_observation"], final[0])
            assert not np.array_equal(infos[lane]["terminal_observation"], obs[lane])
            assert infos[lane]["TimeLimit.truncated"] is (s_tr and not s_te)
            assert infos[lane]["confined"] is bool(final[1]["confined"])
            assert infos[lane]["termination_reason"] == final[1]["termination_reason"]
            flags[lane].append((k, s_te, s_tr, infos[lane]["TimeLimit.truncated"]))
    return flags


def test_terminal_observation_and_time_limit_truncated_for_an_escape_and_a_horizon_end():
    """Lane 0 escapes before the horizon (terminated: no bootstrap, TimeLimit.truncated False); lanes 1
    and 2 reach the horizon (80 steps: TimeLimit.truncated True). terminal_observation is exactly the
    last observation of a ConfineEnv with the same seed and actions, the returned obs its reset."""
    actions = np.random.default_rng(3).uniform(-0.2, 0.2, (100, 3, 2))
    flags = _check_sb3_steps(1.6, actions, escaping_lanes=[0])
    assert len(flags[0]) == 1 and flags[0][0][0] < 79 and flags[0][0][1:] == (True, False, False)
    assert flags[1] == flags[2] == [(79, False, True, True)]


def test_an_escape_on_the_last_step_is_not_a_time_limit_truncation():
    """Terminated and truncated on the same step: SB3 must not bootstrap, TimeLimit.truncated False."""
    env = ConfineEnv(n_followers=1)
    env.reset(seed=20)
    env.reset(options={"followers": ESCAPING})
    n = 1
    while not env.step(np.zeros(2))[2]:
        n += 1
    flags = _check_sb3_steps(n * env.scenario.dt, np.zeros((n, 2, 2)), escaping_lanes=[0])
    assert flags[0] == [(n - 1, True, True, False)]  # escaped on the horizon's step
    assert flags[1] == [(n - 1, False, True, True)]


def test_seed_is_applied_at_next_reset():
    a, b = ConfineSB3VecEnv(num_envs=3), ConfineSB3VecEnv(num_envs=3)
    a.seed(7)
    b.seed(7)
    first = a.reset()
    np.testing.assert_array_equal(first, b.reset())
    second = a.reset()  # unseeded: each lane's stream continues, identically in both
    np.testing.assert_array_equal(second, b.reset())
    assert not np.array_equal(first, second)


def test_attr_and_method_forwarding():
    venv = ConfineSB3VecEnv(num_envs=2)
    assert venv.get_attr("scenario")[0].name == "case1"
    assert len(venv.env_method("reset", seed=0)) == 2
    assert venv.env_is_wrapped(object) == [False, False]


@pytest.mark.parametrize("kw", [{}, {"n_leaders": 2, "residual": -1, "residual_scale": 0.5}],
                         ids=["one leader", "two leaders' rows"])
def test_wrappers_and_ppo_smoke_run_with_seed(kw):
    """A seeded PPO run reproduces bit for bit, on the single-leader rows and on the batched
    multi-leader rows (one row per episode and leader)."""
    torch.set_num_threads(1)

    def run():
        venv = VecCheckNan(VecNormalize(VecMonitor(ConfineSB3VecEnv(num_envs=16, horizon=1.0, **kw))),
                           raise_exception=True)
        model = PPO("MlpPolicy", venv, n_steps=16, batch_size=128, n_epochs=2, seed=3, device="cpu")
        model.learn(512)
        return model.policy.state_dict()

    a, b = run(), run()
    for key in a:
        assert torch.equal(a[key], b[key]), key


def test_set_options_apply_to_every_lane_at_the_next_reset_only():
    """SB3's ``set_options`` (here ``init_radius=0``: every follower exactly at gamma(0)) applies to all
    lanes, with one lane as with several, and is forgotten after that reset."""
    for n in (1, 3):
        venv = ConfineSB3VecEnv(num_envs=n)
        venv.seed(0)
        venv.set_options({"init_radius": 0.0})
        obs = venv.reset()
        want = ConfineEnv().reset(seed=0, options={"init_radius": 0.0})[0]
        for lane in range(n):
            np.testing.assert_array_equal(obs[lane], want)
        assert not np.array_equal(venv.reset()[0], want)  # options are used once


def test_get_attr_reads_the_episode_batch():
    from gymnasium.vector import AutoresetMode

    venv = ConfineSB3VecEnv(num_envs=3)
    assert venv.get_attr("autoreset_mode") == [AutoresetMode.SAME_STEP] * 3
    assert venv.get_attr("render_mode", [0, 2]) == [None, None]
    venv.set_attr("marker", 5)
    assert venv.get_attr("marker", [1]) == [5]


def test_a_list_of_initial_balls_splits_the_episodes_and_keeps_row_seeding():
    """``init_radius=[...]``: episodes split over the balls in order (the first parts take the
    remainder); a part whose rows start at row s seeds its episode b with ``seed + s + b``, as it
    would alone, so the seeds stay distinct and each episode starts as alone with its ball."""
    from confine_env.wrappers.sb3 import ConcatSB3VecEnv, make_sb3_vec_env

    venv = make_sb3_vec_env(5, init_radius=[0.0, 0.3], n_leaders=2)
    assert isinstance(venv, ConcatSB3VecEnv) and [p.n_episodes for p in venv.parts] == [3, 2]
    venv.seed(40)
    obs = venv.reset().reshape(5, 2, -1)
    for lane, (radius, seed) in enumerate([(0.0, 40), (0.0, 41), (0.0, 42), (0.3, 46), (0.3, 47)]):
        alone = ConfineSB3VecEnv(num_envs=1, n_leaders=2, init_radius=radius)
        alone.seed(seed)  # the second part's rows start at row 6
        np.testing.assert_array_equal(obs[lane], alone.reset().reshape(2, -1))
    with pytest.raises(ValueError, match="init_radius and n_followers"):
        make_sb3_vec_env(4, init_radius=[0.1, 0.2], n_followers=[1, 2])
    with pytest.raises(ValueError, match="num_envs=1"):
        make_sb3_vec_env(1, init_radius=[0.1, 0.2])


def test_a_list_of_horizons_truncates_each_part_at_its_own():
    """``horizon=[...]``: the first part's episodes truncate (bootstrapped, ``TimeLimit.truncated``)
    at the short horizon, the second part's run on; one list-valued mixture at a time."""
    from confine_env.wrappers.sb3 import ConcatSB3VecEnv, make_sb3_vec_env

    venv = make_sb3_vec_env(4, horizon=[0.05, 30.0])
    assert isinstance(venv, ConcatSB3VecEnv) and [p.n_episodes for p in venv.parts] == [2, 2]
    steps = venv.parts[0].episodes.scenario.max_steps
    assert steps < venv.parts[1].episodes.scenario.max_steps
    venv.seed(3)
    venv.reset()
    for _ in range(steps):
        _, _, dones, infos = venv.step(np.zeros((4, 2)))
    assert dones.tolist() == [True, True, False, False]
    assert all(infos[i]["TimeLimit.truncated"] for i in (0, 1))
    with pytest.raises(ValueError, match="only one of init_radius, horizon"):
        make_sb3_vec_env(4, init_radius=[0.1, 0.2], horizon=[1.0, 2.0])
    with pytest.raises(ValueError, match="horizon and n_followers"):
        make_sb3_vec_env(4, horizon=[1.0, 2.0], n_followers=[1, 2])
