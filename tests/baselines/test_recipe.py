"""Recipes (baselines/recipes/*.yml): the files agree with the shipped cards, the rl-zoo3 file and
the distillation's defaults; bad recipes are refused by key; a staged recipe rebuilds bit for bit."""

from __future__ import annotations

import json
import os

import pytest
import yaml

from baselines.recipe import MODELS, load_recipe, recipe_names, run_recipe, same_weights

SHIPPED = sorted(p[: -len(".config.yml")] for p in os.listdir(MODELS) if p.endswith(".config.yml"))


def _card(name: str) -> dict:
    with open(MODELS / f"{name}.config.yml") as f:
        return yaml.safe_load(f)


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_card_names_its_recipe_and_seed_and_the_recipe_builds_it(name):
    card = _card(name)
    recipe = load_recipe(card["recipe"])
    assert recipe.shipped == name and isinstance(card["seed"], int)
    last = recipe.stages[-1]
    if last.kind == "distill":
        options = {k: v for k, v in last.options.items() if k not in ("student", "planner")}
        assert {k: card["distill"][k] for k in options} == options
        assert card["distill"]["seed"] == card["seed"]
    elif last.kind == "evolve":
        from baselines.evolution import EvolutionSettings

        assert card["evolution"] == {**vars(EvolutionSettings.from_options(last.options)),
                                     "init_radius": list(last.options["init_radius"])}
    else:
        stage = recipe.train_stage()
        assert card["hyperparams"] == stage["hyperparams"]
        assert (card["eval_episodes"], card["checkpoint_every"]) == (stage["eval_episodes"], stage["checkpoint_every"])


def test_every_recipe_loads_and_each_shipped_recipe_has_a_card():
    for name in recipe_names():
        recipe = load_recipe(name)
        assert recipe.description, name
        if recipe.shipped:
            assert recipe.shipped in SHIPPED


def test_the_rl_zoo3_entries_are_the_case1_recipes():
    """rl-zoo3 reads hyperparams/<algo>.yml by env id; it must train what the recipes train."""
    from baselines.train import load_hyperparams

    assert load_hyperparams("ppo") == load_recipe("ppo_case1").train_stage()["hyperparams"]
    assert load_hyperparams("sac") == load_recipe("sac_case1").train_stage()["hyperparams"]


def test_the_distillation_defaults_are_the_distilled_recipe():
    from baselines import distill

    parsed = vars(distill.build_parser().parse_args([]))
    stage = load_recipe("ppo_distilled").stage("distill").options
    assert {k: parsed[k] for k in stage if k != "student"} == {k: v for k, v in stage.items() if k != "student"}
    assert parsed["student"] == os.path.join("baselines", "models", "ppo_case1.zip")


def test_the_ci_floor_is_the_cards_and_the_card_is_the_evaluation_record():
    import importlib.util

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    spec = importlib.util.spec_from_file_location("training_recipe", os.path.join(root, "tools", "training_recipe.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with open(os.path.join(root, "results", "records", "evaluate.json")) as f:
        rows = {os.path.basename(r["policy"]): r for r in json.load(f)["results"]}
    for name in SHIPPED:
        held_out = _card(name).get("held_out")
        if held_out is None:
            continue
        row = rows[f"{name}.zip"]
        assert held_out["success"] == row["success_rate"] and held_out["episodes"] == row["episodes"]
        assert held_out["success_ci"] == [row["success_ci_low"], row["success_ci_high"]]
    assert module.floor() == _card("ppo_case1")["held_out"]["success_ci"][0]


@pytest.mark.parametrize("recipe, error", [
    ({"stages": [{"name": "a", "trian": {}}]}, "exactly one of"),
    ({"stages": [{"name": "a", "train": {"hyperparams": {}, "output": "last"}}]}, "output must be one of"),
    ({"stages": [{"name": "a", "train": {"hyperparams": {}, "n_steps": 5}}]}, "train takes"),
    ({"stages": [{"name": "a", "distill": {"student": "{b}"}}]}, r"\{b\} is not an earlier stage"),
    ({"stages": [{"name": "a", "select": {"from": "a"}}]}, "select takes exactly"),
    ({"stages": []}, "no stages"),
    ({"stages": [{"name": "a", "recipe": "ppo_case1"}], "seeds": [0]}, "unknown keys"),
])
def test_a_bad_recipe_is_refused_naming_what_is_wrong(tmp_path, recipe, error):
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump(recipe))
    with pytest.raises(ValueError, match=error):
        load_recipe(str(path))
    with pytest.raises(ValueError, match="no recipe 'nonesuch'"):
        load_recipe("nonesuch")


def test_confine_train_runs_a_recipe_as_written_only():
    from baselines.train_command import main

    with pytest.raises(SystemExit, match="--timesteps"):
        main(["--recipe", "ppo_case1", "--timesteps", "1000"])


TINY = {"n_envs": 2, "n_timesteps": 256, "n_steps": 64, "batch_size": 128, "n_epochs": 1}


def _tiny_recipe(tmp_path) -> str:
    """ppo_m3's shape in miniature: train, select a checkpoint, distil."""
    recipe = load_recipe("ppo_case1")
    stage = recipe.train_stage()
    hp = {**stage["hyperparams"], **TINY, "env_kwargs": {**stage["hyperparams"]["env_kwargs"], "horizon": 0.5}}
    tiny = {"description": "a staged recipe in miniature", "shipped": None, "stages": [
        {"name": "ppo", "train": {"algo": "ppo", "hyperparams": hp, "eval_episodes": 1, "checkpoint_every": 128,
                                  "output": "final"}},
        {"name": "pick", "select": {"from": "ppo", "after_steps": 128, "episodes": 2, "seed": 5_000_000,
                                    "env_kwargs": {"horizon": 1.0}}},
        {"name": "distill", "distill": {"student": "{pick}", "iterations": 1, "lanes_per_radius": 2, "radii": [0.2],
                                        "horizon": 0.4, "epochs": 1, "selection_samples": 2, "workers": 1,
                                        "fit_threads": 1, "planner": ["noise=constant", "horizon=0.2",
                                                                      "candidates=2", "period=10"]}},
    ]}
    path = tmp_path / "tiny.yml"
    path.write_text(yaml.safe_dump(tiny, sort_keys=False))
    return str(path)


def test_a_staged_recipe_rebuilds_bit_for_bit_resumes_and_writes_its_card(tmp_path, capsys):
    path = _tiny_recipe(tmp_path)
    first = run_recipe(path, seed=3, run_dir=str(tmp_path / "a"), progress=False)
    second = run_recipe(path, seed=3, run_dir=str(tmp_path / "b"), progress=False)
    assert same_weights(first, second) == []
    other = run_recipe(path, seed=4, run_dir=str(tmp_path / "c"), progress=False)
    assert same_weights(first, other) != []
    card = yaml.safe_load(open(os.path.splitext(first)[0] + ".config.yml"))
    assert (card["recipe"], card["seed"], card["made_by"]) == ("tiny", 3, "python -m baselines.distill")
    selection = json.loads(open(tmp_path / "a" / "pick" / "selection.json").read())
    assert [s["model"] for s in selection["scores"]][-2:] == ["model.zip", os.path.join("best", "best_model.zip")]
    stamp = os.path.getmtime(tmp_path / "a" / "ppo" / "model.zip")
    capsys.readouterr()
    again = run_recipe(path, seed=3, run_dir=str(tmp_path / "a"), progress=False)  # finished: nothing runs again
    assert "nothing runs again" in capsys.readouterr().out
    assert os.path.getmtime(tmp_path / "a" / "ppo" / "model.zip") == stamp and same_weights(again, first) == []
    # what results/seeds keeps of a run, the model and its card, is a finished run too
    kept = tmp_path / "kept"
    kept.mkdir()
    for name in ("model.zip", "model.config.yml"):
        (kept / name).write_bytes((tmp_path / "a" / name).read_bytes())
    assert run_recipe(path, seed=3, run_dir=str(kept), progress=False) == str(kept / "model.zip")
    assert sorted(os.listdir(kept)) == [".recipe.lock", "model.config.yml", "model.zip"]  # no stage ran
    with pytest.raises(ValueError, match=r"recipe 'tiny', seed 3, not of recipe 'tiny', seed 4"):
        run_recipe(path, seed=4, run_dir=str(kept), progress=False)


def test_the_other_trainers_read_the_recipe_and_not_defaults_of_their_own():
    """RLlib's PPO gets the recipe's batch, epochs, discount, rate and env options, and its
    default iterations cover the recipe's steps."""
    from baselines.recipe import train_settings
    from baselines.rllib_multi_leader import recipe_config

    hp, env_kwargs = train_settings("ppo_m2")
    kwargs, iterations = recipe_config("ppo_m2", seed=7)
    assert kwargs["n_leaders"] == env_kwargs.pop("n_leaders") == 2 and kwargs["env_kwargs"] == env_kwargs
    assert (kwargs["train_batch_size"], kwargs["minibatch_size"], kwargs["num_epochs"]) == (256 * 64, 4096, 5)
    assert kwargs["ppo"] == {"gamma": hp["gamma"], "lr": hp["learning_rate"], "lambda_": hp["gae_lambda"],
                             "clip_param": hp["clip_range"]}
    assert iterations * kwargs["train_batch_size"] == pytest.approx(hp["n_timesteps"], rel=1e-3)
    assert kwargs["seed"] == 7
