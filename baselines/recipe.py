"""Recipes: one file per model (``baselines/recipes/<name>.yml``), one command to rebuild it.

``confine train --recipe NAME --seed S [--run-dir DIR]`` runs every stage of the recipe into
``DIR`` (default ``runs/<name>_s<S>``), one folder per stage, and writes the model it builds as
``DIR/model.zip`` with its card ``DIR/model.config.yml`` (the env options the model acts in, how it
was made, and the recipe's name and seed). Rerunning the same command resumes: a finished stage is
not run again, a stopped one goes on from its last checkpoint or iteration, and a folder that holds
the finished model and its card (all that ``results/seeds`` keeps of a run) runs nothing. On the processor that
trained a shipped model, the card's seed rebuilds it bit for bit; ``confine train`` says whether
the weights are identical.

The schema, and the reading and checking of a recipe file, are :mod:`baselines.recipe_schema`'s.
"""

from __future__ import annotations

import json
import os
import shutil

import yaml

from baselines.atomic import write_text_atomically, written_atomically
from baselines.recipe_schema import MODELS, RECIPES, Recipe, Stage, load_recipe, recipe_names, train_settings
from baselines.run_lock import run_folder_lock

__all__ = ["MODELS", "RECIPES", "Recipe", "Stage", "load_recipe", "recipe_names", "run_recipe", "same_weights",
           "train_settings"]


def _substitute(value, built: dict[str, str]):
    if isinstance(value, str) and value.startswith("{") and value.endswith("}"):
        return built[value[1:-1]]
    if isinstance(value, dict):
        return {k: _substitute(v, built) for k, v in value.items()}
    if isinstance(value, list):
        return [_substitute(v, built) for v in value]
    return value


def run_recipe(name: str, seed: int, run_dir: str | None = None, progress: bool = True) -> str:
    """Run (or resume) every stage of recipe ``name`` with ``seed``; returns ``run_dir/model.zip``."""
    recipe = load_recipe(name)
    run_dir = run_dir or os.path.join("runs", f"{recipe.name}_s{seed}")
    with run_folder_lock(run_dir, "recipe"):  # one recipe run per folder
        return _run_stages(recipe, seed, run_dir, progress)


def _run_stages(recipe: Recipe, seed: int, run_dir: str, progress: bool) -> str:
    model = os.path.join(run_dir, "model.zip")
    card_path = os.path.join(run_dir, "model.config.yml")
    if os.path.exists(model) and os.path.exists(card_path):  # the card is written last: the run finished
        with open(card_path) as f:
            made = yaml.safe_load(f) or {}
        if (made.get("recipe"), made.get("seed")) != (recipe.name, seed):
            raise ValueError(f"{run_dir} holds the model of recipe {made.get('recipe')!r}, seed {made.get('seed')!r}, "
                             f"not of recipe {recipe.name!r}, seed {seed}: give another run folder")
        # a kept model without its stages' folders (a fresh clone of results/seeds) is finished too
        print(f"recipe {recipe.name}, seed {seed}: finished ({model}); nothing runs again", flush=True)
        return model
    built: dict[str, str] = {}
    for stage in recipe.stages:
        folder = os.path.join(run_dir, stage.name)
        print(f"recipe {recipe.name}, seed {seed}: stage {stage.name} ({stage.kind}) in {folder}", flush=True)
        built[stage.name] = _RUNNERS[stage.kind](recipe, stage, seed, folder, built, progress)
    last = built[recipe.stages[-1].name]
    card = dict(_card_of(last))
    card.update({"recipe": recipe.name, "seed": seed})
    with written_atomically(model) as tmp:
        shutil.copy(last, tmp)
    write_text_atomically(card_path, yaml.safe_dump(card, sort_keys=False))
    return model


def _card_of(model: str) -> dict:
    """The card of a stage's model: ``<model>.config.yml`` beside it, or its run folder's config."""
    stem = os.path.splitext(model)[0]
    folder = os.path.dirname(model)
    for path in (stem + ".config.yml", os.path.join(folder, "config.yml"),
                 os.path.join(os.path.dirname(folder), "config.yml")):
        if os.path.exists(path):
            with open(path) as f:
                return yaml.safe_load(f)
    raise FileNotFoundError(f"{model}: no card (config.yml) beside it or in its run folder")


def _run_train(recipe: Recipe, stage: Stage, seed: int, folder: str, built: dict, progress: bool) -> str:
    from baselines.train import start_run, train

    options = _substitute(dict(stage.options), built)
    output = options.pop("output", "best")
    start_run(folder, {**options, "seed": seed, "recipe": recipe.name})
    train(resume=folder, progress=progress, command=f"confine train --recipe {recipe.name} --seed {seed}")
    return os.path.join(folder, "best", "best_model.zip") if output == "best" else os.path.join(folder, "model.zip")


def _run_select(recipe: Recipe, stage: Stage, seed: int, folder: str, built: dict, progress: bool) -> str:
    from baselines.evaluate import evaluate
    from baselines.train import checkpoints

    opts = stage.options
    source = os.path.join(os.path.dirname(folder), opts["from"])
    model = os.path.join(folder, "model.zip")
    record_path = os.path.join(folder, "selection.json")
    if os.path.exists(record_path) and os.path.exists(model):
        return model
    candidates = [path for steps, path in checkpoints(source) if steps >= float(opts["after_steps"])]
    candidates += [os.path.join(source, "model.zip"), os.path.join(source, "best", "best_model.zip")]
    scores = []
    for path in candidates:
        row = evaluate([path], episodes=int(opts["episodes"]), seed=int(opts["seed"]), out=None, gif=False,
                       **opts["env_kwargs"])[0]
        scores.append({"model": os.path.relpath(path, source), "success": row.success_rate})
        print(f"  {scores[-1]['model']}: {row.success_rate:.3f}", flush=True)
    best = max(range(len(scores)), key=lambda i: (scores[i]["success"], -i))  # the first of the highest
    os.makedirs(folder, exist_ok=True)
    with written_atomically(model) as tmp:
        shutil.copy(candidates[best], tmp)
    write_text_atomically(os.path.join(folder, "model.config.yml"),
                          yaml.safe_dump(_card_of(candidates[best]), sort_keys=False))
    write_text_atomically(record_path, json.dumps({"selected": scores[best]["model"], "scores": scores}, indent=1))
    return model


def _run_distill(recipe: Recipe, stage: Stage, seed: int, folder: str, built: dict, progress: bool) -> str:
    from baselines import distill

    model = os.path.join(folder, "model.zip")
    argv = distill.argv_of({**_substitute(dict(stage.options), built), "seed": seed, "out": folder, "save": model})
    if distill.main(argv) != 0:
        raise RuntimeError(f"recipe {recipe.name}, stage {stage.name}: distillation failed")
    return model


def _run_evolve(recipe: Recipe, stage: Stage, seed: int, folder: str, built: dict, progress: bool) -> str:
    from baselines.evolution import EvolutionSettings, evolve

    return evolve(EvolutionSettings.from_options(dict(stage.options or {})), seed, folder, progress)


def _run_recipe_stage(recipe: Recipe, stage: Stage, seed: int, folder: str, built: dict, progress: bool) -> str:
    return run_recipe(stage.options, seed, folder, progress)


_RUNNERS = {"train": _run_train, "select": _run_select, "distill": _run_distill, "evolve": _run_evolve,
            "recipe": _run_recipe_stage}


def same_weights(a: str, b: str) -> list[str]:
    """The names of the policy tensors in which two SB3 zips differ (``[]``: bit for bit the same)."""
    import torch
    from stable_baselines3 import PPO

    first = PPO.load(a, device="cpu").policy.state_dict()
    second = PPO.load(b, device="cpu").policy.state_dict()
    if first.keys() != second.keys():
        return sorted(set(first) ^ set(second))
    return [k for k in first if not torch.equal(first[k], second[k])]


def shipped_check(recipe_name: str, seed: int, model: str) -> str | None:
    """A line saying whether ``model`` equals the shipped model of the recipe, when ``seed`` is
    the shipped card's; ``None`` otherwise."""
    recipe = load_recipe(recipe_name)
    if not recipe.shipped:
        return None
    shipped = MODELS / f"{recipe.shipped}.zip"
    if not shipped.exists():
        return None
    card = _card_of(str(shipped))
    if card.get("seed") != seed:
        return None
    differ = same_weights(model, str(shipped))
    if not differ:
        return f"identical to the shipped {shipped.name}: every policy tensor is equal"
    return (f"differs from the shipped {shipped.name} in {len(differ)} tensors ({', '.join(differ[:3])}, ...): "
            "PPO's floating-point results depend on the processor")
