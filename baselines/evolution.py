"""From scratch by evolution: CMA-ES over a small leader network, a whole generation in one engine.

``python -m baselines.evolution --seed S --out DIR`` (or a recipe's ``evolve`` stage) searches the
weights of a policy that outputs the leader's velocity (no open-loop base, no residual) with
CMA-ES (the ``cma`` package). The network is an ``EgocentricPolicy`` actor: the observation in
the leader's own frame (:mod:`agents.egocentric`), ``hidden`` tanh units (none: linear), and the
action mean rotated back to the world frame and clipped to the box, so that the result is an SB3
PPO model that every tool plays (``confine evaluate``, the scorecards).

A candidate's fitness is its mean time confined: each generation draws ``episodes`` initial
states (``init_radius`` uniform in the given range, from the generation's own seed), plays every
candidate from the same states (common random numbers: the ranking sees the policies, not the
draws), all of them in one :class:`~confine_env.core.engine.BatchEngine`, and scores a draw by
the fraction of the horizon before the followers first leave the ball (or the episode ends),
which is the region-of-attraction estimate's success (:mod:`confine_env.analysis.roa`) made
graded. Every ``select_every`` generations the distribution's mean plays ``selection_episodes``
fixed draws from :data:`SELECTION_SEED` onwards (seeds that evaluation never draws); the best
mean so far is the output. After every generation the search's state is written whole
(``state.pkl``), so that the same command goes on after a kill; ``selection.json`` is written
after the model and its card, and marks the search finished.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import time
from dataclasses import asdict, dataclass, fields

import numpy as np
import yaml

from baselines.atomic import append_jsonl, read_jsonl, write_text_atomically, written_atomically
from baselines.run_lock import run_folder_lock

__all__ = ["EvolutionSettings", "Population", "fitness", "evolve", "card", "save_model", "main"]

SELECTION_SEED = 1_000_000  # baselines.train's selection range; evaluation draws from 10_000 and 2_000_000


@dataclass(frozen=True)
class EvolutionSettings:
    """One evolution run (a recipe's ``evolve`` stage holds these keys)."""

    generations: int = 200  # CMA-ES generations [-]
    popsize: int = 32  # candidates per generation [-]
    sigma0: float = 0.5  # the search's initial step size, in weight units [-]
    episodes: int = 8  # initial states per generation, played by every candidate [-]
    init_radius: tuple[float, float] = (0.05, 0.3)  # range of the initial ball's radius [length]
    horizon: float = 30.0  # episode length while evolving [time]
    hidden: int = 8  # tanh units of the actor's one hidden layer; 0 is a linear actor [-]
    select_every: int = 10  # generations between plays of the mean on the selection draws [-]
    selection_episodes: int = 64  # selection draws, at the upper end of init_radius [-]
    scenario: str = "case1"

    def __post_init__(self):
        from confine_env.core.params import check_range

        check_range("generations", self.generations, 1, None, integer=True)
        check_range("popsize", self.popsize, 2, None, integer=True)
        check_range("sigma0", self.sigma0, 0.0, None, low_open=True)
        check_range("episodes", self.episodes, 1, None, integer=True)
        check_range("hidden", self.hidden, 0, None, integer=True)
        check_range("select_every", self.select_every, 1, None, integer=True)
        check_range("selection_episodes", self.selection_episodes, 1, None, integer=True)
        lo, hi = self.init_radius
        if not 0.0 <= lo <= hi:
            raise ValueError(f"init_radius must be a range (low, high) with 0 <= low <= high, got {self.init_radius}")

    @classmethod
    def from_options(cls, options: dict) -> EvolutionSettings:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(f"unknown evolution settings {unknown}; known: {sorted(known)}")
        values = dict(options)
        if "init_radius" in values:
            values["init_radius"] = tuple(float(v) for v in values["init_radius"])
        return cls(**values)


class Population:
    """Candidates' actor weights as rows of a matrix, played as one batch of lanes."""

    def __init__(self, obs_size: int, hidden: int):
        self.obs_size, self.hidden = int(obs_size), int(hidden)
        width = self.hidden or self.obs_size
        self.shapes = ([(self.obs_size, self.hidden), (self.hidden,)] if self.hidden else []) + [(width, 2), (2,)]
        self.size = int(sum(np.prod(s) for s in self.shapes))

    def unpack(self, params: np.ndarray) -> list:
        """``params (P, size)`` as per-candidate tensors ``[(P, *shape), ...]``, in :attr:`shapes` order."""
        import torch

        out, at = [], 0
        params = torch.as_tensor(np.asarray(params, dtype=np.float32))
        for shape in self.shapes:
            n = int(np.prod(shape))
            out.append(params[:, at:at + n].reshape(len(params), *shape))
            at += n
        return out

    def actions(self, weights: list, candidate: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Actions ``(B, 2)`` of lanes whose candidates are ``candidate (B,)``, from ``obs (B, D)``:
        the EgocentricPolicy forward pass, with each lane's own weights."""
        import torch

        from agents.egocentric import leader_frame, to_leader_frame, to_world_frame

        x = torch.as_tensor(obs, dtype=torch.float32)
        cos, sin = leader_frame(x)
        h = to_leader_frame(x, cos, sin).unsqueeze(1)  # (B, 1, D)
        index = torch.as_tensor(candidate)
        layers = [(weights[i][index], weights[i + 1][index]) for i in range(0, len(weights), 2)]
        for depth, (w, b) in enumerate(layers):
            h = torch.bmm(h, w) + b.unsqueeze(1)
            if depth < len(layers) - 1:
                h = torch.tanh(h)
        return torch.clamp(to_world_frame(h[:, 0], cos, sin), -1.0, 1.0).numpy().astype(np.float64)


def _scenario(settings: EvolutionSettings, horizon: float | None):
    from confine_env.core.scenarios import make_scenario

    return make_scenario(settings.scenario, caller="baselines.evolution", horizon=horizon)


def fitness(population: Population, params: np.ndarray, scenario, radii: np.ndarray, seeds: np.ndarray,
            ) -> tuple[np.ndarray, np.ndarray, int]:
    """Every candidate's mean fraction of the horizon confined and its fraction of draws confined
    throughout, over the draws ``(radii[e], seeds[e])``, each played by every candidate; and the
    env steps played (each draw's steps up to its end)."""
    from confine_env.core.engine import BatchEngine

    p, e = len(params), len(radii)
    weights = population.unpack(params)
    engine = BatchEngine(scenario, p * e)
    followers, leaders = [], []
    for radius, seed in zip(radii, seeds):
        f, m = engine.draw_initial_states([np.random.default_rng(int(seed))], {"init_radius": float(radius)})
        followers.append(f[0])
        leaders.append(m[0])
    engine.reset_lanes(np.arange(p * e), np.tile(np.stack(followers), (p, 1, 1, 1)).reshape(p * e, -1, 4),
                       np.tile(np.stack(leaders), (p, 1, 1)).reshape(p * e, -1, 2))
    lane = np.arange(p * e)  # the original lane of each engine row
    candidate = lane // e
    alive = engine.confined.copy()
    survived = np.zeros(p * e)
    obs = engine.observe()[:, 0]
    steps, played = scenario.max_steps, 0
    for k in range(steps):
        if k % 64 == 63 and not alive.all():  # drop decided draws, as the ROA estimate does
            keep = np.flatnonzero(alive)
            if keep.size == 0:
                break
            engine, obs, lane, candidate, alive = engine.take(keep), obs[keep], lane[keep], candidate[keep], alive[keep]
        played += int(alive.sum())
        result = engine.step(population.actions(weights, candidate, obs)[:, None, :])
        obs = result.obs[:, 0]
        alive &= engine.confined & ~result.terminated
        survived[lane[alive]] += 1
    survived = survived.reshape(p, e) / steps
    return survived.mean(axis=1), (survived >= 1.0).mean(axis=1), played


@dataclass
class _Search:
    """What a generation ends with, written whole after each one."""

    es: object
    generation: int
    best_selection: float
    best_mean: np.ndarray | None
    env_steps: int


def _selection_score(population: Population, settings: EvolutionSettings, mean: np.ndarray) -> float:
    n = settings.selection_episodes
    seeds = SELECTION_SEED + np.arange(n)
    radii = np.full(n, settings.init_radius[1])
    _, success, _ = fitness(population, mean[None, :], _scenario(settings, None), radii, seeds)
    return float(success[0])


def evolve(settings: EvolutionSettings, seed: int, out: str, progress: bool = True) -> str:
    """Run (or go on with) the search in ``out``; returns the selected model's path."""
    with run_folder_lock(out, "evolve"):  # one search per folder
        return _evolve(settings, seed, out, progress)


def _evolve(settings: EvolutionSettings, seed: int, out: str, progress: bool) -> str:
    import cma
    import torch

    torch.set_num_threads(1)
    os.makedirs(out, exist_ok=True)
    wanted = json.loads(json.dumps({**asdict(settings), "seed": seed}))
    settings_path = os.path.join(out, "settings.json")
    if os.path.exists(settings_path):  # going on: the same search, for as many generations or more
        with open(settings_path) as f:
            found = json.load(f)
        differ = sorted(k for k in wanted if k != "generations" and found.get(k) != wanted[k])
        if differ:
            raise ValueError(f"{out} holds a search with other settings ({', '.join(differ)}); choose another --out")
    write_text_atomically(settings_path, json.dumps(wanted, indent=1))
    train_scenario = _scenario(settings, settings.horizon)
    from confine_env.core.engine import BatchEngine

    population = Population(BatchEngine(train_scenario, 1).observe().shape[-1], settings.hidden)
    state_path, log_path = os.path.join(out, "state.pkl"), os.path.join(out, "log.jsonl")
    if os.path.exists(state_path):
        with open(state_path, "rb") as f:
            search: _Search = pickle.load(f)
    else:
        options = {"popsize": settings.popsize, "seed": seed + 1, "verbose": -9}
        search = _Search(cma.CMAEvolutionStrategy(np.zeros(population.size), settings.sigma0, options), 0,
                         -1.0, None, 0)
    # a kill between a generation's log line and its state: the state's count wins
    if os.path.exists(log_path) and len(read_jsonl(log_path)) > search.generation:
        rows = read_jsonl(log_path)[:search.generation]
        write_text_atomically(log_path, "".join(json.dumps(r) + "\n" for r in rows))
    while search.generation < settings.generations:
        t0 = time.perf_counter()
        g = search.generation
        draws = np.random.default_rng([seed, g])
        radii = draws.uniform(*settings.init_radius, settings.episodes)
        seeds = draws.integers(2**31, size=settings.episodes)
        candidates = np.asarray(search.es.ask())
        time_confined, confined, played = fitness(population, candidates, train_scenario, radii, seeds)
        search.es.tell(list(candidates), list(-time_confined))  # CMA-ES minimises
        search.env_steps += played  # the training episodes' steps (selection plays are not counted)
        row = {"generation": g + 1, "env_steps": search.env_steps, "best": float(time_confined.max()),
               "mean": float(time_confined.mean()), "confined": float(confined.max()), "sigma": float(search.es.sigma)}
        mean = np.asarray(search.es.mean)
        if (g + 1) % settings.select_every == 0 or g + 1 == settings.generations:
            score = _selection_score(population, settings, mean)
            row["selection"] = score
            if score > search.best_selection:
                search.best_selection, search.best_mean = score, mean.copy()
        search.generation = g + 1
        row["wall_s"] = round(time.perf_counter() - t0, 2)
        append_jsonl(log_path, row)  # the log first: a kill before the state leaves a row that is cut on resume
        with written_atomically(state_path) as tmp, open(tmp, "wb") as f:
            pickle.dump(search, f)
        if progress:
            print(json.dumps(row), flush=True)
    model, record = os.path.join(out, "model.zip"), os.path.join(out, "selection.json")
    if os.path.exists(record):  # the outputs of a finished search: the record is written last, and commits them
        with open(record) as f:
            if json.load(f).get("generations") == settings.generations:
                return model
    write_text_atomically(os.path.join(out, "config.yml"), yaml.safe_dump(card(settings, seed), sort_keys=False))
    save_model(population, search.best_mean, settings, model)
    write_text_atomically(record, json.dumps({"selection_success": search.best_selection,
                                              "generations": settings.generations}, indent=1))
    return model


def card(settings: EvolutionSettings, seed: int) -> dict:
    """The run's card, in a training run's ``config.yml`` form: the env it plays (Case 1's own
    options: no residual, the plain observation) and how it was made."""
    from confine_env import registered_id

    return {"algo": "cma_es", "seed": int(seed), "env_id": registered_id({}),
            "hyperparams": {"policy": "EgocentricPolicy", "env_kwargs": {}},
            "evolution": {**asdict(settings), "init_radius": list(settings.init_radius)}}


def save_model(population: Population, params: np.ndarray, settings: EvolutionSettings, path: str) -> None:
    """The weights ``params`` as an SB3 PPO model with an ``EgocentricPolicy`` actor (its critic
    untrained and unused), so that ``confine evaluate`` and the scorecards play it."""
    import torch
    from stable_baselines3 import PPO

    from agents.egocentric import EgocentricPolicy
    from confine_env.wrappers.sb3 import ConfineSB3VecEnv

    env = ConfineSB3VecEnv(1, scenario=settings.scenario)
    arch = {"pi": [settings.hidden] if settings.hidden else [], "vf": [64, 64]}
    model = PPO(EgocentricPolicy, env, device="cpu", seed=0, policy_kwargs={"net_arch": arch,
                                                                           "activation_fn": torch.nn.Tanh})
    weights = [w[0] for w in population.unpack(np.asarray(params)[None, :])]
    linears = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    linears.append(model.policy.action_net)
    with torch.no_grad():
        for layer, (w, b) in zip(linears, zip(weights[::2], weights[1::2])):
            layer.weight.copy_(w.T)
            layer.bias.copy_(b)
    with written_atomically(path) as tmp:
        model.save(tmp)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="an EvolutionSettings field (YAML value), for example --set generations=50")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    options = {}
    for item in args.set:
        key, _, value = item.partition("=")
        options[key] = yaml.safe_load(value)
    model = evolve(EvolutionSettings.from_options(options), args.seed, args.out, progress=not args.no_progress)
    print(f"model: {model}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
