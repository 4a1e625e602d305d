"""The ``set`` observation (any N up to ``max_followers``), the deep-set extractor on it, training
over several follower counts at once, and the evaluation tools reading a model's encoding."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401
from confine_env.core.engine import BatchEngine
from confine_env.core.scenarios import make_scenario
from confine_env.envs.vector import ConfineVectorEnv

ENV_ID = "confine_env/Confine-v0"


def _expected_set(followers, leader, leader_vel, target, target_vel, sc, slots):
    """The set observation from physical quantities, written out here: own position, target and
    own velocity, then per slot (x, y, vx, vy, present) in label order, zeros for padding."""
    R, vmax = sc.physics.R, sc.leader.max_speed
    vscale = R * math.sqrt(sc.physics.A * (sc.physics.alpha - 1.0)) / R**sc.physics.alpha
    clip = np.clip
    out = [*clip((leader - target) / R, -10, 10), *clip(target_vel / vmax, -10, 10), *clip(leader_vel / vmax, -1, 1)]
    for s in range(slots):
        if s < len(followers):
            f = followers[s]
            out += [*clip((f[:2] - target) / R, -10, 10), *clip(f[2:] / vscale, -10, 10), 1.0]
        else:
            out += [0.0] * 5
    return np.array(out, dtype=np.float32)


@pytest.mark.parametrize("name, n, slots", [("case1", 3, 3), ("case1", 2, 6), ("pheeno", 1, 4)])
def test_set_observation_entry_by_entry(name, n, slots):
    env = gym.make(ENV_ID, scenario=name, n_followers=n, observation_encoding="set", max_followers=slots).unwrapped
    sc = env.scenario
    rng = np.random.default_rng(3)
    g = sc.trajectory.position(np.zeros(1))[:, 0]
    followers = np.column_stack([g + sc.physics.R * rng.uniform(-0.5, 0.5, (n, 2)),
                                 sc.velocity_scale * rng.uniform(-0.8, 0.8, (n, 2))])
    obs, info = env.reset(seed=0, options={"followers": followers})
    assert obs.shape == (6 + 5 * slots,) == env.observation_space.shape
    action = np.array([0.4, -0.7])
    obs, *_, info = env.step(action)
    t = info["t"]
    target_vel = (sc.trajectory.position(np.array([(t + 1e-6) / sc.T])) -
                  sc.trajectory.position(np.array([(t - 1e-6) / sc.T])))[:, 0] / 2e-6
    want = _expected_set(info["followers"], info["leader"], action * sc.leader.max_speed, info["target"],
                         target_vel, sc, slots)
    assert np.abs(want[6:]).max() > 0.05
    np.testing.assert_allclose(obs, want, rtol=2e-6, atol=1e-6)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("n_leaders", [1, 2])
def test_set_slots_clip_each_entry_on_both_sides_and_leave_padding_zero(n_leaders):
    """The compiled encoder on states far outside the bounds (both signs, every follower entry) and
    two lanes (the second's followers within them), against the written-out layout, for each
    agent (with two leaders the slots start after the other leader's 4 entries); pheeno's R != 1
    and velocity_scale != 1 keep each normaliser apart."""
    from confine_env.core.observations import encode_agents_into, observation_scales

    sc = make_scenario("pheeno", n_followers=3)
    slots, R, vs, vmax = 5, sc.physics.R, sc.velocity_scale, sc.leader.max_speed
    scales = observation_scales(sc, "set", slots)
    target = np.array([[0.3, -0.2], [0.1, 0.4]])  # (2, B)
    big = np.array([[15.0, -12.0, 25.0, -30.0], [-40.0, 11.0, -10.5, 12.0], [0.2, 0.1, -0.3, 0.25]])
    small = np.array([[0.5, -0.4, 0.2, -0.1], [0.0, 0.3, -0.6, 0.4], [-0.2, 0.1, 0.3, 0.0]])
    fol = np.empty((4, 3, 2))
    for b, table in enumerate((big, small)):
        fol[0, :, b] = target[0, b] + R * table[:, 0]
        fol[1, :, b] = target[1, b] + R * table[:, 1]
        fol[2, :, b] = vs * table[:, 2]
        fol[3, :, b] = vs * table[:, 3]
    leader = np.array([[[2.0, 0.5], [30.0, -5.0]], [[-1.0, 0.2], [1.5, -2.0]]])[:, :n_leaders]  # (2, M, B)
    leader_vel = np.array([[[3.0, -1.0], [-50.0, 4.0]], [[-2.0, 0.5], [1.0, 200.0]]])[:, :n_leaders]
    target_vel = np.array([[0.1, -0.05], [0.02, 0.03]])
    out = np.full((2, n_leaders, 6 + 4 * (n_leaders - 1) + 5 * slots), np.nan, dtype=np.float32)
    encode_agents_into(fol, leader, leader_vel, target, target_vel, scales, out)

    def seen(j, b):  # leader j's position (bound 10) and velocity (bound 1) entries
        return [*np.clip((leader[:, j, b] - target[:, b]) / R, -10, 10), *np.clip(leader_vel[:, j, b] / vmax, -1, 1)]

    for b, table in enumerate((big, small)):
        rows = [[*np.clip(row, -10, 10), 1.0] for row in table] + [[0.0] * 5] * (slots - 3)
        for j in range(n_leaders):
            own = seen(j, b)
            head = own[:2] + list(target_vel[:, b] / vmax) + own[2:]
            others = sum((seen((j + m) % n_leaders, b) for m in range(1, n_leaders)), [])
            want = np.array(head + others + sum(rows, []), dtype=np.float32)
            np.testing.assert_allclose(out[b, j], want, rtol=1e-6)
    assert np.abs(out[0, 0, -5 * slots:]).max() == 10.0


def test_set_follower_entries_are_the_plain_ones_padded():
    sc = make_scenario("case2", n_followers=3)
    plain = BatchEngine(sc, 4)
    padded = BatchEngine(sc, 4, "set", max_followers=7)
    rngs = [np.random.default_rng(s) for s in range(4)]
    plain.reset(np.arange(4), rngs)
    padded.restore(plain.snapshot())
    a = np.random.default_rng(0).uniform(-1, 1, (4, 2))
    p, s = plain.step(a).obs[:, 0], padded.step(a).obs[:, 0]
    np.testing.assert_array_equal(s[:, :6], p[:, :6])
    slots = s[:, 6:].reshape(4, 7, 5)
    np.testing.assert_array_equal(slots[:, :3, :4], p[:, 6:].reshape(4, 3, 4))
    np.testing.assert_array_equal(slots[:, :3, 4], 1.0)
    np.testing.assert_array_equal(slots[:, 3:], 0.0)
    np.testing.assert_array_equal(padded.state(), plain.state())  # the global state is not padded


def test_bad_encoding_options_name_the_parameter():
    with pytest.raises(ValueError, match=r"max_followers must be an integer in \[3, 10000\]"):
        gym.make(ENV_ID, observation_encoding="set", max_followers=2)
    with pytest.raises(ValueError, match="max_followers needs observation_encoding='set'"):
        gym.make(ENV_ID, max_followers=5)
    with pytest.raises(ValueError, match="observation_encoding must be one of"):
        ConfineVectorEnv(2, observation_encoding="bag")
    with pytest.raises(ValueError, match=r"max_followers must be an integer"):
        gym.make(ENV_ID, observation_encoding="set", max_followers=4.5)


@pytest.mark.parametrize("n_leaders", [1, 2, 3])
def test_set_layout_sizes_and_bounds_with_several_leaders(n_leaders):
    """The module docstring's tables, entry by entry: the agent's 6, 4 per other leader, then 5 per
    slot (position and velocity bounded by 10, presence by 1)."""
    from confine_env.core.observations import head_size, observation_bounds, observation_size

    slots, n = 4, 2
    head = [10, 10, 10, 10, 1, 1] + [10, 10, 1, 1] * (n_leaders - 1)
    expected = np.array(head + [10, 10, 10, 10, 1] * slots, dtype=np.float32)
    assert head_size(n_leaders) == len(head)
    assert observation_size(n, n_leaders, slots) == len(expected)
    np.testing.assert_array_equal(observation_bounds(n, n_leaders, slots), expected)
    engine = BatchEngine(make_scenario("case1", n_followers=n, n_leaders=n_leaders), 2, "set", max_followers=slots)
    assert engine.observation_space().shape == (len(expected),)
    assert engine.observe().shape == (2, n_leaders, len(expected))


def test_vector_and_sb3_envs_share_the_set_layout():
    pytest.importorskip("stable_baselines3")
    from confine_env.wrappers.sb3 import ConfineSB3VecEnv

    venv = ConfineVectorEnv(3, n_followers=2, observation_encoding="set", max_followers=4)
    sb3 = ConfineSB3VecEnv(3, n_followers=2, observation_encoding="set", max_followers=4)
    obs, _ = venv.reset(seed=9)
    sb3.seed(9)
    np.testing.assert_array_equal(sb3.reset(), obs)
    assert venv.single_observation_space == sb3.observation_space
    assert venv.single_observation_space.shape == (26,)


# ------------------------------------------------------------------------- the extractor
def _set_policy(slots: int, seed: int = 0):
    torch = pytest.importorskip("torch")
    from stable_baselines3 import PPO

    from agents.set_features import FollowerSetExtractor
    from confine_env.wrappers.sb3 import ConfineSB3VecEnv

    torch.manual_seed(seed)
    env = ConfineSB3VecEnv(2, n_followers=1, observation_encoding="set", max_followers=slots)
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=16, device="cpu", seed=seed,
                policy_kwargs={"features_extractor_class": FollowerSetExtractor, "net_arch": [16]})
    return model


def _obs(head, followers, slots, rng=None):
    """A set observation: ``head`` (6,), ``followers`` (n, 4) in the first slots; padding slots get
    garbage (``rng``) with presence 0, or zeros."""
    out = np.zeros((slots, 5), dtype=np.float32)
    if rng is not None:
        out[:] = rng.uniform(-5, 5, out.shape)
    out[:, 4] = 0.0
    out[:len(followers), :4] = followers
    out[:len(followers), 4] = 1.0
    return np.concatenate([head, out.ravel()]).astype(np.float32)


def test_permuting_followers_does_not_change_the_action():
    model = _set_policy(8)
    rng = np.random.default_rng(1)
    head = rng.uniform(-1, 1, 6).astype(np.float32)
    fol = rng.uniform(-1, 1, (5, 4)).astype(np.float32)
    base = _obs(head, fol, 8)
    action, _ = model.predict(base, deterministic=True)
    for _ in range(3):
        perm = rng.permutation(8)  # present and padding slots mixed
        shuffled = base[6:].reshape(8, 5)[perm].ravel()
        other, _ = model.predict(np.concatenate([head, shuffled]), deterministic=True)
        np.testing.assert_allclose(other, action, atol=1e-6)
    changed = base.copy()
    changed[6] += 0.5  # a real change of one follower does change it
    assert np.abs(model.predict(changed, deterministic=True)[0] - action).max() > 1e-4


def test_padding_changes_nothing():
    torch = pytest.importorskip("torch")
    big, small = _set_policy(10), _set_policy(3, seed=1)
    small.policy.load_state_dict(big.policy.state_dict())  # the weights do not depend on the slot count
    rng = np.random.default_rng(2)
    head = rng.uniform(-1, 1, 6).astype(np.float32)
    fol = rng.uniform(-1, 1, (3, 4)).astype(np.float32)
    with torch.no_grad():
        want = small.policy.predict(_obs(head, fol, 3), deterministic=True)[0]
        np.testing.assert_allclose(big.predict(_obs(head, fol, 10), deterministic=True)[0], want, atol=1e-6)
        np.testing.assert_allclose(big.predict(_obs(head, fol, 10, rng), deterministic=True)[0], want, atol=1e-6)


def test_the_target_velocity_gain_scales_those_two_entries_only():
    """The extractor with gain g on observation o is the extractor with gain 1 on o with entries 2
    and 3 multiplied by g; the gain is a setting, not a weight, so weights load across gains."""
    torch = pytest.importorskip("torch")
    from agents.set_features import FollowerSetExtractor

    space = gym.spaces.Box(-10, 10, (6 + 5 * 4,), np.float32)
    torch.manual_seed(0)
    plain, gained = FollowerSetExtractor(space), FollowerSetExtractor(space, target_velocity_gain=30.0)
    assert set(gained.state_dict()) == set(plain.state_dict())  # no saved entry for the gain
    gained.load_state_dict(plain.state_dict())
    rng = np.random.default_rng(3)
    obs = torch.as_tensor(np.stack([_obs(rng.uniform(-1, 1, 6), rng.uniform(-1, 1, (3, 4)), 4) for _ in range(5)]))
    scaled = obs.clone()
    scaled[:, 2:4] *= 30.0
    with torch.no_grad():
        torch.testing.assert_close(gained(obs), plain(scaled), rtol=0, atol=0)
        assert (gained(obs) - plain(obs)).abs().max() > 1e-3


def test_the_extractor_refuses_an_observation_that_is_not_set_encoded():
    pytest.importorskip("torch")
    from agents.set_features import FollowerSetExtractor

    with pytest.raises(ValueError, match="set-encoded observation of 6 \\+ 5 K entries"):
        FollowerSetExtractor(gym.spaces.Box(-1, 1, (18,)))


# --------------------------------------------------------------- several counts at once
def test_mixed_counts_rows_are_the_single_count_envs():
    pytest.importorskip("stable_baselines3")
    from confine_env.wrappers.sb3 import ConfineSB3VecEnv, make_sb3_vec_env

    mixed = make_sb3_vec_env(7, n_followers=[1, 4, 2], residual=-1)
    assert [p.num_envs for p in mixed.parts] == [3, 2, 2] and mixed.observation_space.shape == (26,)
    mixed.seed(100)
    obs = mixed.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (7, 2))
    stepped = mixed.step(actions)
    start = 0
    for n, size in ((1, 3), (4, 2), (2, 2)):
        alone = ConfineSB3VecEnv(size, n_followers=n, residual=-1, observation_encoding="set", max_followers=4)
        alone.seed(100 + start)  # row i of the mix is seeded seed + i
        np.testing.assert_array_equal(alone.reset(), obs[start:start + size])
        o, r, d, _ = alone.step(actions[start:start + size])
        np.testing.assert_array_equal(o, stepped[0][start:start + size])
        np.testing.assert_array_equal(r, stepped[1][start:start + size])
        start += size
    assert mixed.get_attr("scenario", [0])[0].n_followers == 1
    assert mixed.get_attr("scenario", [6])[0].n_followers == 2
    with pytest.raises(ValueError, match="needs observation_encoding='set'"):
        make_sb3_vec_env(4, n_followers=[1, 2], observation_encoding="plain")
    with pytest.raises(ValueError, match="1 to num_envs=2 counts"):
        make_sb3_vec_env(2, n_followers=[1, 2, 3])


def test_mixed_counts_env_speaks_the_vec_env_protocol_row_by_row():
    """num_envs, the row -> part map of get_attr/set_attr/env_method (negative and out-of-range rows
    as in DummyVecEnv), env_is_wrapped, and a one-part mix, which is that part."""
    pytest.importorskip("stable_baselines3")
    from confine_env.wrappers.sb3 import ConcatSB3VecEnv, ConfineSB3VecEnv, make_sb3_vec_env

    mixed = make_sb3_vec_env(9, n_followers=[1, 2, 3], residual=-1)
    assert mixed.num_envs == 9 and [p.num_envs for p in mixed.parts] == [3, 3, 3]
    counts = [s.n_followers for s in mixed.get_attr("scenario")]
    assert counts == [1, 1, 1, 2, 2, 2, 3, 3, 3]
    assert [s.n_followers for s in mixed.get_attr("scenario", [-1, -9, 4])] == [3, 1, 2]
    assert mixed.get_attr("scenario", 5)[0].n_followers == 2
    assert [e.n_followers for e in mixed.env_method("__getattribute__", "engine", indices=[8, 3])] == [3, 2]
    assert mixed.env_is_wrapped(gym.Wrapper) == [False] * 9
    mixed.set_attr("note", "part 2", indices=[7])
    assert mixed.parts[2].episodes.note == "part 2" and not hasattr(mixed.parts[1].episodes, "note")
    for bad in (9, -10):
        with pytest.raises(IndexError, match="num_envs=9"):
            mixed.get_attr("scenario", [bad])
    part = mixed.parts[1]
    for bad in (3, -4):  # a part checks its own rows too
        with pytest.raises(IndexError, match="num_envs=3"):
            part.get_attr("scenario", [bad])
        with pytest.raises(IndexError, match="num_envs=3"):
            part.set_attr("note", 1, [bad])
    assert part.get_attr("scenario", [-3])[0].n_followers == 2

    alone = ConfineSB3VecEnv(4, n_followers=2, residual=-1, observation_encoding="set", max_followers=2)
    one = ConcatSB3VecEnv([alone])
    assert one.num_envs == 4 and one.observation_space == alone.observation_space
    assert one.action_space == alone.action_space
    with pytest.raises(ValueError, match="same observation space"):  # the second part is checked too
        ConcatSB3VecEnv([alone, alone, ConfineSB3VecEnv(1, observation_encoding="set", max_followers=3)])
    with pytest.raises(ValueError, match="same observation space"):
        ConcatSB3VecEnv([alone, ConfineSB3VecEnv(1, observation_encoding="set", max_followers=3)])
    three = make_sb3_vec_env(3, n_followers=[1, 2, 3], residual=-1)  # as many counts as episodes: one each
    assert [p.num_envs for p in three.parts] == [1, 1, 1]


def test_a_set_model_is_evaluated_on_its_own_encoding(tmp_path):
    """A model's config names its encoding; roa and evaluate build their envs with it (a plain
    observation would not fit the network, so this fails if the encoding is lost)."""
    pytest.importorskip("stable_baselines3")
    import yaml

    from agents.loading import load_policy, policy_env_kwargs
    from baselines.evaluate import run_episodes
    from confine_env.analysis.roa import confinement_probability

    model = _set_policy(6)
    path = tmp_path / "model.zip"
    model.save(path)
    kwargs = {"observation_encoding": "set", "max_followers": 6, "n_followers": [1, 6], "residual": -1}
    (tmp_path / "config.yml").write_text(yaml.safe_dump({"hyperparams": {"env_kwargs": kwargs}}))
    assert policy_env_kwargs(str(path)) == {"residual": -1}  # the scenario options only
    sc = make_scenario("case1", n_followers=4, residual=-1, horizon=0.4)
    policy = load_policy(str(path), sc)
    assert policy.observation_options == {"observation_encoding": "set", "max_followers": 6}
    result = confinement_probability(sc, policy, 0.3, samples=3)
    engine = BatchEngine(sc, 3, "set", max_followers=6)  # the same draws, stepped here
    engine.reset(np.arange(3), [np.random.default_rng(0)] * 3, {"init_radius": 0.3})
    obs, ok = engine.observe(), np.ones(3, dtype=bool)
    for _ in range(sc.max_steps):
        res = engine.step(policy.predict(obs[:, 0], deterministic=True)[0])
        obs, ok = res.obs, ok & ~res.terminated
    assert result.successes == int((ok & engine.confined).sum())
    per, _, _ = run_episodes(str(path), {"scenario": "case1", "n_followers": 4, "residual": -1, "horizon": 0.4}, 2, 0)
    for b in range(2):
        env = gym.make(ENV_ID, n_followers=4, residual=-1, horizon=0.4, observation_encoding="set", max_followers=6)
        o, _ = env.reset(seed=b)
        total, done = 0.0, False
        while not done:
            o, r, term, trunc, _ = env.step(policy.predict(o, deterministic=True)[0])
            total, done = total + r, term or trunc
        assert per["return"][b] == pytest.approx(total, rel=1e-12)
