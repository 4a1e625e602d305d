"""The recipe schema: one file per model (``baselines/recipes/<name>.yml``), read and checked.

A recipe is a mapping with ``description``, ``shipped`` (the shipped model it builds, or null) and
``stages``, an ordered list. Each stage has a ``name`` and exactly one of:

``train``
    A run of :mod:`baselines.train`, in the schema of a run folder's ``config.yml`` (``algo``,
    ``hyperparams``, ``eval_episodes``, ``checkpoint_every``, ``init_from``) less the seed, plus
    ``output``: the model the stage passes on, ``best`` (``best/best_model.zip``, the model
    selection's pick) or ``final`` (``model.zip``).
``select``
    A checkpoint of an earlier train stage (``from``), picked by held-out success: its checkpoints
    of at least ``after_steps`` steps in order, then its final model, then its best model, each
    played on ``episodes`` full-horizon episodes from env seed ``seed`` with ``env_kwargs``; the
    first with the highest success fraction wins.
``distill``
    A run of :mod:`baselines.distill` with these options (its argument names, ``_`` for ``-``;
    the seed is the recipe's).
``evolve``
    A CMA-ES search of :mod:`baselines.evolution`, with these
    :class:`~baselines.evolution.EvolutionSettings` (the seed is the recipe's).
``recipe``
    Another recipe, run with the same seed.

A string ``"{stage}"`` in a stage's options is the model an earlier stage built.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

RECIPES = Path(__file__).resolve().parent / "recipes"
MODELS = Path(__file__).resolve().parent / "models"
STAGE_KINDS = ("train", "select", "distill", "evolve", "recipe")
TRAIN_KEYS = {"algo", "hyperparams", "eval_episodes", "checkpoint_every", "init_from", "output"}
SELECT_KEYS = {"from", "after_steps", "episodes", "seed", "env_kwargs"}
OUTPUTS = ("best", "final")

__all__ = ["RECIPES", "Recipe", "Stage", "load_recipe", "recipe_names", "train_settings"]


@dataclass(frozen=True)
class Stage:
    """One stage: its name, its kind (:data:`STAGE_KINDS`) and its options."""

    name: str
    kind: str
    options: Any


@dataclass(frozen=True)
class Recipe:
    """A recipe file, checked: its name, what it says it is, the shipped model it builds, its stages."""

    name: str
    description: str
    shipped: str | None
    stages: tuple[Stage, ...]
    path: Path

    def stage(self, name: str) -> Stage:
        for stage in self.stages:
            if stage.name == name:
                return stage
        raise KeyError(f"recipe {self.name!r} has no stage {name!r}; stages: {[s.name for s in self.stages]}")

    def train_stage(self) -> dict:
        """The options of the recipe's only train stage (the base of an ad-hoc ``confine train``)."""
        trains = [s for s in self.stages if s.kind == "train"]
        if len(trains) != 1:
            raise ValueError(f"recipe {self.name!r} has {len(trains)} train stages; a base needs exactly one")
        return dict(trains[0].options)


def train_settings(name: str) -> tuple[dict, dict]:
    """The PPO hyperparameters and the env options of recipe ``name``'s train stage: what the
    other trainers (SuperSuit's shared policy, RLlib) read, so that no second set of defaults exists."""
    hp = dict(load_recipe(name).train_stage()["hyperparams"])
    return hp, dict(hp.pop("env_kwargs", {}))


def recipe_names() -> list[str]:
    """The recipes shipped in ``baselines/recipes``."""
    return sorted(p.stem for p in RECIPES.glob("*.yml"))


def load_recipe(name: str) -> Recipe:
    """The recipe ``name`` (a file of :data:`RECIPES`) or the recipe file at path ``name``, checked."""
    path = Path(name) if name.endswith((".yml", ".yaml")) else RECIPES / f"{name}.yml"
    if not path.exists():
        raise ValueError(f"no recipe {name!r}; recipes: {recipe_names()} (or the path of a .yml file)")
    with open(path) as f:
        raw = yaml.safe_load(f)
    where = f"recipe {str(path)!r}"
    unknown = set(raw) - {"description", "shipped", "stages"}
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)}; a recipe has description, shipped, stages")
    stages, seen = [], set()
    for i, entry in enumerate(raw.get("stages") or []):
        kinds = [k for k in STAGE_KINDS if k in entry]
        extra = set(entry) - {"name", *STAGE_KINDS}
        if len(kinds) != 1 or extra or "name" not in entry:
            raise ValueError(f"{where}, stage {i}: needs a name and exactly one of {list(STAGE_KINDS)}, "
                             f"got keys {sorted(entry)}")
        stage = Stage(str(entry["name"]), kinds[0], entry[kinds[0]])
        if stage.name in seen:
            raise ValueError(f"{where}: two stages named {stage.name!r}")
        _check_stage(where, stage, seen)
        seen.add(stage.name)
        stages.append(stage)
    if not stages:
        raise ValueError(f"{where}: no stages")
    return Recipe(path.stem, str(raw.get("description", "")).strip(), raw.get("shipped"), tuple(stages), path)


def _check_stage(where: str, stage: Stage, earlier: set[str]) -> None:
    at = f"{where}, stage {stage.name!r}"
    if stage.kind == "train":
        unknown = set(stage.options) - TRAIN_KEYS
        if unknown or "hyperparams" not in stage.options:
            raise ValueError(f"{at}: train takes {sorted(TRAIN_KEYS)} (hyperparams required), "
                             f"got {sorted(stage.options)}")
        if stage.options.get("output", "best") not in OUTPUTS:
            raise ValueError(f"{at}: output must be one of {list(OUTPUTS)}, got {stage.options['output']!r}")
    elif stage.kind == "select":
        if set(stage.options) != SELECT_KEYS:
            raise ValueError(f"{at}: select takes exactly {sorted(SELECT_KEYS)}, got {sorted(stage.options)}")
        if stage.options["from"] not in earlier:
            raise ValueError(f"{at}: selects from {stage.options['from']!r}, which is not an earlier stage")
    elif stage.kind == "evolve":
        from baselines.evolution import EvolutionSettings

        try:
            EvolutionSettings.from_options(dict(stage.options or {}))
        except (TypeError, ValueError) as error:
            raise ValueError(f"{at}: {error}") from error
    elif stage.kind == "recipe":
        load_recipe(stage.options)
    for ref in _references(stage.options):
        if ref not in earlier:
            raise ValueError(f"{at}: {{{ref}}} is not an earlier stage")


def _references(value) -> list[str]:
    if isinstance(value, str) and value.startswith("{") and value.endswith("}"):
        return [value[1:-1]]
    if isinstance(value, dict):
        return [r for v in value.values() for r in _references(v)]
    if isinstance(value, list):
        return [r for v in value for r in _references(v)]
    return []


