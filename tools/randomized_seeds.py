"""Replay the env seeds a randomised training run gave its lanes, and check them against the
evaluation ranges.

A :class:`~confine_env.wrappers.sb3.RandomizedSB3VecEnv` seeds each group's lanes from its own
generator at every redraw, so its lane seeds are not a fixed range like a plain run's
``seed .. seed + n_envs - 1``. They follow from the run's seed alone, though, so this script
replays the draws of a run (its ``config.yml``): the training env's (at ``reset`` and at every
``redraw_every`` steps) and model selection's (one redraw per evaluation), and reports whether any
lane seed falls in ``confine evaluate``'s env seeds (10,000 .. 10,199, and the suite's) or equals
a ``confine roa`` stream seed used in the docs (0, 2,000,000, 4,000,000).

    python tools/randomized_seeds.py runs/ppo_generalist_s0/config.yml

Exit status 0 when they are disjoint, 1 otherwise.
"""

from __future__ import annotations

import argparse
import math
import sys

import yaml

EVALUATION_ENV_SEEDS = range(10_000, 10_200)
ROA_STREAMS = (0, 2_000_000, 4_000_000)
SELECTION_SEED = 1_000_000  # baselines.train.SELECTION_SEED


def lane_seeds(env_kwargs: dict, n_envs: int, seed: int, draws: int) -> set[int]:
    """Every lane seed of ``draws`` draws of a randomised env built like the training run's."""
    from confine_env.wrappers.sb3 import ConfineSB3VecEnv, make_sb3_vec_env

    seen: set[int] = set()
    original = ConfineSB3VecEnv.seed

    def recording(self, value=None):
        if value is not None:
            seen.update(range(value, value + self.num_envs))
        return original(self, value)

    ConfineSB3VecEnv.seed = recording
    try:
        venv = make_sb3_vec_env(n_envs, **env_kwargs)
        seen.clear()  # the constructor's unseeded draw is replaced at reset, before any step
        venv.seed(seed)
        for _ in range(draws):
            venv.parts = venv._draw_parts()
    finally:
        ConfineSB3VecEnv.seed = original
    return seen


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config", help="a run's config.yml")
    args = p.parse_args(argv)
    with open(args.config) as f:
        config = yaml.safe_load(f)
    hp, seed = config["hyperparams"], int(config["seed"])
    env_kwargs = dict(hp["env_kwargs"])
    n_envs, total, n_steps = int(hp["n_envs"]), int(float(hp["n_timesteps"])), int(hp["n_steps"])
    steps = math.ceil(total / (n_steps * n_envs)) * n_steps  # PPO collects whole rollouts
    redraw = int(env_kwargs.get("redraw_every", 1500))
    training = lane_seeds(env_kwargs, n_envs, seed, 1 + steps // redraw)
    eval_kwargs = {k: v for k, v in env_kwargs.items() if k not in ("horizon", "terminate_on_keepout")}
    eval_kwargs.update(hp.get("eval_env_kwargs") or {})
    lanes = min(n_envs, int(config.get("eval_episodes", 16)))
    evaluations = steps // max(1, int(config.get("checkpoint_every", 200_000)) // n_envs)
    selection = lane_seeds(eval_kwargs, lanes, SELECTION_SEED + seed, evaluations)
    clash = sorted((training | selection) & (set(EVALUATION_ENV_SEEDS) | set(ROA_STREAMS)))
    print(f"{len(training)} training lane seeds ({1 + steps // redraw} draws), {len(selection)} selection lane "
          f"seeds ({evaluations} draws); in the evaluation ranges: {clash or 'none'}")
    return 1 if clash else 0


if __name__ == "__main__":
    sys.exit(main())
