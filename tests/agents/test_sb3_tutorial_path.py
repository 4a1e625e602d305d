"""A shipped model loaded the way SB3's tutorials load one (``PPO.load``, then ``predict`` on the
env its card names) plays exactly as the documented path (``agents.load_policy`` on the env built
from the card's options); a single-leader env refuses a multi-leader card's id."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest

yaml = pytest.importorskip("yaml")  # the train extra: cards are YAML, models need SB3
pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402

from agents.sb3 import OBSERVATION_KEYS, load_sb3_policy, model_env_kwargs, play_options  # noqa: E402
from confine_env import REGISTERED_IDS, make_scenario, registered_id  # noqa: E402

MODELS = os.path.join(os.path.dirname(__file__), "..", "..", "baselines", "models")
CARDS = sorted(f[: -len(".config.yml")] for f in os.listdir(MODELS) if f.endswith(".config.yml"))
SINGLE_LEADER = [name for name in CARDS if registered_id(play_options(
    yaml.safe_load(open(os.path.join(MODELS, f"{name}.config.yml")))["hyperparams"]["env_kwargs"])) in REGISTERED_IDS]


def _card(name: str) -> dict:
    with open(os.path.join(MODELS, f"{name}.config.yml")) as f:
        return yaml.safe_load(f)


def _rewards(env, act, seed: int) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    rewards = []
    while True:
        obs, reward, terminated, truncated, _ = env.step(act(obs))
        rewards.append(reward)
        if terminated or truncated:
            return np.array(rewards)


def test_every_card_names_the_id_its_training_options_give():
    assert {"ppo_case1", "ppo_generalist", "ppo_distilled"} <= set(SINGLE_LEADER)
    for name in CARDS:
        card = _card(name)
        assert card["env_id"] == registered_id(play_options(card["hyperparams"]["env_kwargs"])), name


@pytest.mark.parametrize("name", SINGLE_LEADER)
def test_the_cards_id_makes_the_scenario_the_model_plays_in(name):
    path = os.path.join(MODELS, f"{name}.zip")
    assert gym.make(_card(name)["env_id"]).unwrapped.scenario == make_scenario("case1", **model_env_kwargs(path))


def test_an_id_is_named_only_for_the_options_it_fixes():
    assert registered_id({}) == "confine_env/Confine-v0"
    assert registered_id({"residual": -1, "residual_scale": 0.5}) == "confine_env/ConfineResidual-v0"
    assert registered_id({"residual": -1}) is None  # residual_scale 1: no registered id plays it
    assert registered_id({"residual": 1, "residual_scale": 0.5}) is None
    assert registered_id({"scenario": "case2"}) is None


@pytest.mark.parametrize("name", SINGLE_LEADER)
def test_sb3_loads_a_shipped_model_onto_the_cards_env(name):
    """PPO.load(path, env=...) checks that the spaces agree (the zips carry the float64 action space)."""
    card = _card(name)
    observation = {k: v for k, v in card["hyperparams"]["env_kwargs"].items() if k in OBSERVATION_KEYS}
    model = PPO.load(os.path.join(MODELS, f"{name}.zip"), env=gym.make(card["env_id"], **observation), device="cpu")
    assert model.action_space == gym.make(card["env_id"]).action_space


@pytest.mark.parametrize("name", SINGLE_LEADER)
def test_sb3s_tutorial_lines_on_the_cards_id_play_as_the_documented_path(name):
    path = os.path.join(MODELS, f"{name}.zip")
    card = _card(name)
    observation = {k: v for k, v in card["hyperparams"]["env_kwargs"].items() if k in OBSERVATION_KEYS}
    model = PPO.load(path, device="cpu")
    tutorial = _rewards(gym.make(card["env_id"], horizon=3.0, **observation),
                        lambda obs: model.predict(obs, deterministic=True)[0], seed=5)
    policy = load_sb3_policy(path)
    documented = _rewards(gym.make("confine_env/Confine-v0", horizon=3.0, **model_env_kwargs(path), **observation),
                          lambda obs: policy.predict(obs)[0], seed=5)
    np.testing.assert_array_equal(tutorial, documented)


def test_the_readmes_three_lines_score_what_the_readme_says():
    model = PPO.load(os.path.join(MODELS, "ppo_case1.zip"), device="cpu")
    env = Monitor(gym.make("confine_env/ConfineResidual-v0"))
    env.reset(seed=10_000)  # seeds the env's generator; evaluate_policy's own resets continue from it
    mean, _ = evaluate_policy(model, env, n_eval_episodes=2)
    assert mean > 6000  # the README: 6282.6 +- 6.0 over 200 episodes of 6284 steps; Confine-v0 gives -647


@pytest.mark.parametrize("name", sorted(set(CARDS) - set(SINGLE_LEADER)))
def test_a_multi_leader_cards_id_is_the_pettingzoo_envs_and_the_gymnasium_env_refuses_it(name):
    card = _card(name)
    pytest.importorskip("pettingzoo")
    from confine_env.envs.multi_leader import ENV_ID

    assert card["env_id"] == ENV_ID
    with pytest.raises(ValueError, match="n_leaders must be 1 for ConfineEnv"):
        gym.make("confine_env/ConfineResidual-v0", n_leaders=card["hyperparams"]["env_kwargs"]["n_leaders"])
