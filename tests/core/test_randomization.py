"""Domain randomisation: draws inside their documented ranges, every family drawn, and randomised
episodes reproducible from the seed (single env and the training VecEnv)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401
from confine_env.core.randomization import Randomization, draw_scenario
from confine_env.core.scenarios import make_scenario
from confine_env.core.trajectories import Circle, Line, Waypoints

ENV_ID = "confine_env/Confine-v0"
CASE1_SPEED = 2 * math.pi * 2.0 / (40 * math.pi)  # Case 1's circle: 4 pi long, traversed in T = 40 pi


def _path_length(trajectory, nodes=20001):
    p = trajectory.position(np.linspace(0.0, 1.0, nodes))
    return float(np.hypot(*np.diff(p, axis=1)).sum())


def test_draws_stay_in_their_ranges_and_cover_every_family():
    base = make_scenario("case1")
    rng = np.random.default_rng(0)
    r = Randomization()
    kinds = set()
    for _ in range(300):
        sc = draw_scenario(base, r, rng)
        kinds.add(type(sc.trajectory))
        assert 0.5 <= sc.physics.A <= 2.0 and 0.025 <= sc.physics.k <= 0.1 and 6.0 <= sc.physics.alpha <= 12.0
        assert 1 <= sc.n_followers <= 10 and 0.05 <= sc.init_radius <= 0.3
        np.testing.assert_allclose(sc.trajectory.position(np.zeros(1))[:, 0], [2.0, 0.0], atol=1e-12)  # same start
        speed = _path_length(sc.trajectory) / sc.T / CASE1_SPEED
        if isinstance(sc.trajectory, (Line, Circle)):  # constant speed: exactly the drawn multiple, in [0, 4]
            assert -1e-6 <= speed <= 4.0 + 1e-6
        else:  # a spline through waypoints one drawn step apart: its length is at least the chords'
            assert speed <= 4.0 * 1.6
    assert kinds == {Line, Circle, Waypoints}
    ns = [draw_scenario(base, r, np.random.default_rng(s)).n_followers for s in range(400)]
    assert set(ns) == set(range(1, 11))  # both ends of the integer range are drawn


def test_a_draw_is_a_function_of_the_generator_state():
    base = make_scenario("case1")
    a = draw_scenario(base, Randomization(), np.random.default_rng(7))
    b = draw_scenario(base, Randomization(), np.random.default_rng(7))
    c = draw_scenario(base, Randomization(), np.random.default_rng(8))
    assert a == b and a != c


def test_narrow_ranges_are_respected_exactly():
    r = Randomization(target_speed=(2.0, 2.0), families=("line",), A_scale=(1.5, 1.5), k_scale=(1.0, 1.0),
                      alpha=(7.0, 7.0), n_followers=(4, 4), init_radius=(0.2, 0.2))
    sc = draw_scenario(make_scenario("case1"), r, np.random.default_rng(1))
    assert isinstance(sc.trajectory, Line) and sc.n_followers == 4 and sc.init_radius == 0.2
    assert (sc.physics.A, sc.physics.k, sc.physics.alpha) == (1.5, 0.05, 7.0)
    assert _path_length(sc.trajectory) / sc.T == pytest.approx(2.0 * CASE1_SPEED, rel=1e-9)


@pytest.mark.parametrize("bad, match", [
    ({"alpha": (0.5, 2.0)}, "alpha must be a finite number"),
    ({"n_followers": (3, 2)}, "n_followers must have low <= high"),
    ({"families": ("spiral",)}, "families must be a non-empty subset"),
    ({"A_scale": 2.0}, r"A_scale must be a pair \(low, high\)"),
])
def test_bad_ranges_name_the_field(bad, match):
    with pytest.raises(ValueError, match=match):
        Randomization(**bad)


def _rollout(env, seed, steps=30):
    obs = [env.reset(seed=seed)[0]]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        o, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 2))
        obs.append(np.append(o, r))
        if term or trunc:
            break
    return obs


def test_randomised_single_env_replays_from_its_seed():
    env = gym.make(ENV_ID, observation_encoding="set", randomization=True, residual=-1)
    first = _rollout(env, 11)
    drawn = env.unwrapped.scenario
    other = _rollout(env, 12)
    again = _rollout(env, 11)
    assert env.unwrapped.scenario == drawn and env.observation_space.shape == (56,)
    assert len(first) == len(again) and all(np.array_equal(a, b) for a, b in zip(first, again))
    assert not np.array_equal(first[0], other[0])
    with pytest.raises(ValueError, match="needs observation_encoding='set'"):
        gym.make(ENV_ID, randomization=True)
    with pytest.raises(ValueError, match=r"\['alpha'\] are drawn by the randomisation"):
        gym.make(ENV_ID, observation_encoding="set", randomization=True, alpha=8.0)


def test_randomised_training_env_is_reproducible_and_truncates_at_a_redraw():
    pytest.importorskip("stable_baselines3")
    from confine_env.wrappers.sb3 import make_sb3_vec_env

    def run(seed, redraw_every=5):
        venv = make_sb3_vec_env(6, randomization=True, randomization_groups=3, redraw_every=redraw_every,
                                residual=-1)
        venv.seed(seed)
        out, final = [venv.reset()], None
        rng = np.random.default_rng(0)
        for step in range(1, 8):
            obs, reward, done, infos = venv.step(rng.uniform(-1, 1, (6, 2)))
            out.append(np.column_stack([obs, reward]))
            if step == 5 and redraw_every == 5:  # the redraw: every episode ends, truncated
                assert done.all() and all(i["TimeLimit.truncated"] for i in infos)
                final = np.stack([i["terminal_observation"] for i in infos])
        return out, [p.scenario for p in venv.parts], final

    a, scen_a, final = run(3)
    b, scen_b, _ = run(3)
    c, _, _ = run(4)
    assert scen_a == scen_b and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])
    # up to the redraw the env is the one that never redraws: the episodes' last observations are its
    no_redraw, _, _ = run(3, redraw_every=1000)
    np.testing.assert_array_equal(final, no_redraw[5][:, :-1])
    assert not np.array_equal(a[5][:, :-1], final)  # and the step returns the new episodes' first ones
    with pytest.raises(ValueError, match="are drawn by the randomisation"):
        make_sb3_vec_env(4, randomization=True, init_radius=0.2)


def test_the_training_env_redraws_every_redraw_every_steps_after_reset():
    pytest.importorskip("stable_baselines3")
    from gymnasium.error import ResetNeeded

    from confine_env.wrappers.sb3 import RandomizedSB3VecEnv

    venv = RandomizedSB3VecEnv(2, groups=1, redraw_every=2, residual=-1)
    zero = np.zeros((2, 2))
    with pytest.raises(ResetNeeded, match="call reset"):
        venv.step(zero)
    venv.seed(1)
    venv.reset()
    assert [bool(venv.step(zero)[2].all()) for _ in range(4)] == [False, True, False, True]
    venv.reset()
    venv.step(zero)
    venv.reset()  # a reset starts the count again
    assert [bool(venv.step(zero)[2].any()) for _ in range(5)] == [False, True, False, True, False]


def test_the_training_env_seeds_each_group_from_its_documented_stream():
    """Group g's scenario and its lanes' seed are the (2g)-th and (2g + 1)-th draws of
    ``default_rng(seed)``, the seed from [0, 2**31) (what ``tools/randomized_seeds.py`` relies on
    for evaluation seeds disjoint from training): rebuilt here from that stream alone."""
    pytest.importorskip("stable_baselines3")
    from confine_env.wrappers.sb3 import ConfineSB3VecEnv, RandomizedSB3VecEnv

    venv = RandomizedSB3VecEnv(5, groups=2, redraw_every=50, residual=-1)
    assert venv.randomization == Randomization() and venv.max_followers == 10  # the default ranges
    venv.seed(11)
    obs = venv.reset()
    rng = np.random.default_rng(11)
    start = 0
    for size in (3, 2):
        scenario = draw_scenario(venv.base, Randomization(), rng)
        lane_seed = int(rng.integers(0, 2**31))
        alone = ConfineSB3VecEnv(size, scenario=scenario, observation_encoding="set", max_followers=10)
        alone.seed(lane_seed)
        np.testing.assert_array_equal(alone.reset(), obs[start:start + size])
        start += size


@pytest.mark.parametrize("name, value", [("groups", 1.5), ("groups", 0), ("groups", 6), ("redraw_every", 2.5),
                                         ("redraw_every", 0)])
def test_the_training_env_refuses_bad_groups_and_redraw_every(name, value):
    pytest.importorskip("stable_baselines3")
    from confine_env.wrappers.sb3 import RandomizedSB3VecEnv

    kwargs = {"groups": 2, "redraw_every": 10, name: value}
    with pytest.raises(ValueError, match=name):
        RandomizedSB3VecEnv(5, **kwargs)


def test_make_sb3_vec_env_uses_eight_groups_or_one_lane_per_group():
    pytest.importorskip("stable_baselines3")
    from confine_env.wrappers.sb3 import make_sb3_vec_env

    assert len(make_sb3_vec_env(16, randomization=True).parts) == 8
    assert [p.num_envs for p in make_sb3_vec_env(5, randomization=True).parts] == [1] * 5
    assert [p.num_envs for p in make_sb3_vec_env(7, randomization=True, randomization_groups=3).parts] == [3, 2, 2]


def test_the_documented_ranges_are_the_dataclass_defaults():
    import dataclasses
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "environment.md").read_text()
    block = text.split("<!-- randomization-table:begin -->")[1].split("<!-- randomization-table:end -->")[0]
    rows = {line.split("|")[1].strip(): line.split("|")[2].strip() for line in block.strip().splitlines()[2:]}
    defaults = {f.name: str(getattr(Randomization(), f.name)) for f in dataclasses.fields(Randomization)}
    assert rows == defaults


def test_the_vector_env_refuses_randomization_and_says_where_it_is():
    with pytest.raises(ValueError, match="RandomizedSB3VecEnv"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", observation_encoding="set",
                     randomization=True)
