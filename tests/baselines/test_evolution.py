"""The evolution strategy from scratch: the population's forward pass is the shipped model's, lanes
of one candidate never mix with another's, and a search goes on after a stop as if it had not."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.sb3 import load_sb3_policy
from baselines.evolution import EvolutionSettings, Population, _scenario, evolve, fitness, save_model
from baselines.recipe import same_weights
from baselines.recipe_schema import load_recipe

TINY = {"generations": 2, "popsize": 4, "episodes": 2, "horizon": 0.3, "select_every": 1, "selection_episodes": 2,
        "hidden": 4}


@pytest.mark.parametrize("hidden", [0, 8])
def test_the_populations_actions_are_the_saved_models(tmp_path, hidden):
    population, rng = Population(18, hidden), np.random.default_rng(0)
    params = rng.normal(0, 1.0, (3, population.size))
    path = str(tmp_path / "model.zip")
    save_model(population, params[1], EvolutionSettings(hidden=hidden), path)
    obs = rng.uniform(-1.5, 1.5, (32, 18)).astype(np.float32)
    mine = population.actions(population.unpack(params), np.ones(32, dtype=int), obs)
    theirs = load_sb3_policy(path).predict(obs, deterministic=True)[0]
    np.testing.assert_allclose(mine, theirs, atol=1e-6)
    assert np.abs(mine).max() > 0.1 and np.abs(mine - population.actions(population.unpack(params),
                                                                         np.zeros(32, dtype=int), obs)).max() > 1e-3


def test_a_candidates_fitness_does_not_depend_on_the_others_in_its_batch():
    population, rng = Population(18, 4), np.random.default_rng(1)
    params = rng.normal(0, 1.0, (5, population.size))
    scenario = _scenario(EvolutionSettings(), 2.0)
    radii, seeds = np.array([0.1, 0.25, 0.2]), np.array([3, 4, 5])
    together, _, steps = fitness(population, params, scenario, radii, seeds)
    alone, _, alone_steps = fitness(population, params[3:4], scenario, radii, seeds)
    assert together[3] == alone[0]
    assert 0 < alone_steps < steps <= 5 * 3 * scenario.max_steps
    assert len(set(np.round(together, 9))) > 1  # the candidates do differ


def test_a_stopped_search_goes_on_to_the_same_model_and_log(tmp_path):
    whole = evolve(EvolutionSettings.from_options(TINY), 3, str(tmp_path / "whole"), progress=False)
    half = str(tmp_path / "half")
    evolve(EvolutionSettings.from_options({**TINY, "generations": 1}), 3, half, progress=False)
    resumed = evolve(EvolutionSettings.from_options(TINY), 3, half, progress=False)
    assert same_weights(whole, resumed) == []
    rows = [[{k: v for k, v in json.loads(line).items() if k != "wall_s"} for line in open(f"{d}/log.jsonl")]
            for d in (tmp_path / "whole", half)]
    assert rows[0] == rows[1] and len(rows[0]) == 2
    with pytest.raises(ValueError, match="other settings \\(hidden\\)"):
        evolve(EvolutionSettings.from_options({**TINY, "hidden": 2}), 3, half, progress=False)


def test_a_search_killed_while_writing_its_outputs_writes_them_again_and_an_extended_one_goes_on(tmp_path):
    out = tmp_path / "search"
    evolve(EvolutionSettings.from_options(TINY), 3, str(out), progress=False)
    (out / "selection.json").unlink()  # as if killed after the model, before the record that commits it
    (out / "config.yml").unlink()
    evolve(EvolutionSettings.from_options(TINY), 3, str(out), progress=False)
    assert (out / "config.yml").exists() and json.loads((out / "selection.json").read_text())["generations"] == 2
    longer = evolve(EvolutionSettings.from_options({**TINY, "generations": 3}), 3, str(out), progress=False)
    assert json.loads((out / "selection.json").read_text())["generations"] == 3
    assert len((out / "log.jsonl").read_text().splitlines()) == 3
    assert longer == str(out / "model.zip")


def test_bad_settings_name_the_setting():
    with pytest.raises(ValueError, match="popsize"):
        EvolutionSettings(popsize=1)
    with pytest.raises(ValueError, match="unknown evolution settings \\['popsiz'\\]"):
        EvolutionSettings.from_options({"popsiz": 8})


def test_the_recipe_reads_as_an_evolve_stage_with_valid_settings():
    recipe = load_recipe("es_scratch")
    assert [s.kind for s in recipe.stages] == ["evolve"] and recipe.shipped == "es_scratch"
    EvolutionSettings.from_options(recipe.stages[0].options)
