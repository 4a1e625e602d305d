"""One SB3 policy shared by all leaders of ``multi_leader_v1``, through SuperSuit.

SuperSuit turns the ParallelEnv into a vector env with one slot per (copy, agent) pair, so a
single PPO policy acts for every leader (their observations are the same function of the state,
seen from each leader). SuperSuit 3.11's ``concat_vec_envs_v1`` has no ``seed()``, and
``PPO(seed=...)`` calls it; :class:`SeededVecEnv` gives it SB3's contract (the seed is applied at
the next ``reset``) instead of dropping seeds.

``python -m baselines.shared_policy --recipe ppo_m2 --timesteps 200000 --seed 0 --out runs/shared``
trains the recipe's run (its PPO hyperparameters, env options and number of leaders; ``--timesteps``
and ``--copies`` override its ``n_timesteps`` and ``n_envs``) through SuperSuit instead of the
native vector env, and saves ``model.zip``. Requires the ``multiagent`` and ``train`` extras.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

from baselines.atomic import write_text_atomically, written_atomically

__all__ = ["SeededVecEnv", "make_shared_vec_env", "train_shared"]


class SeededVecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 wrapper with SB3's seeding contract: ``seed()`` is kept for the next reset."""

    def __init__(self, venv):
        super().__init__(venv)
        self._next_seed: int | None = None

    def seed(self, seed: int | None = None):
        self._next_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self, seed=None, options=None):
        seed = self._next_seed if seed is None else seed
        self._next_seed = None
        observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
        return observations


def make_shared_vec_env(n_copies: int = 8, **env_kwargs: Any) -> SeededVecEnv:
    """``n_copies`` multi-leader envs, each leader a slot of one SB3 VecEnv."""
    import supersuit as ss

    from confine_env import multi_leader_v1

    venv = ss.pettingzoo_env_to_vec_env_v1(multi_leader_v1.parallel_env(**env_kwargs))
    venv = ss.concat_vec_envs_v1(venv, n_copies, num_cpus=0, base_class="stable_baselines3")
    return SeededVecEnv(venv.venv)


def train_shared(n_leaders: int = 2, timesteps: int = 200_000, seed: int = 0, n_copies: int = 8,
                 out: str | None = None, recipe: str = "ppo_m2", **env_kwargs: Any):
    """PPO with one policy for all leaders, with the PPO hyperparameters of ``recipe``'s train
    stage; returns the model (saved to ``out/model.zip``)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from baselines.policy_kwargs import parse_policy_kwargs
    from baselines.recipe_schema import train_settings

    torch.set_num_threads(1)
    venv = VecMonitor(make_shared_vec_env(n_copies, n_leaders=n_leaders, **env_kwargs))
    hp, _ = train_settings(recipe)
    keep = ("n_steps", "n_epochs", "gamma", "gae_lambda", "learning_rate", "ent_coef", "clip_range")
    kwargs = {k: hp[k] for k in keep if k in hp}
    # batches that fit the slots (copies x leaders), which are fewer than the native env's lanes
    kwargs["batch_size"] = min(int(hp.get("batch_size", 64)), kwargs.get("n_steps", 2048) * venv.num_envs)
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                policy_kwargs=parse_policy_kwargs(hp.get("policy_kwargs")), **kwargs)
    model.learn(timesteps)
    if out:
        with written_atomically(os.path.join(out, "model.zip")) as tmp:
            model.save(tmp)
    return model


def main(argv: list[str] | None = None) -> int:
    from baselines.recipe_schema import train_settings

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--recipe", default="ppo_m2", help="the recipe whose train stage this trains (baselines/recipes)")
    p.add_argument("--timesteps", type=int, default=None, help="override the recipe's n_timesteps")
    p.add_argument("--copies", type=int, default=None, help="env copies (default the recipe's n_envs)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/shared")
    args = p.parse_args(argv)
    hp, env_kwargs = train_settings(args.recipe)
    n_leaders = int(env_kwargs.pop("n_leaders", 1))
    timesteps = args.timesteps or int(float(hp["n_timesteps"]))
    train_shared(n_leaders, timesteps, args.seed, args.copies or int(hp["n_envs"]), args.out, args.recipe,
                 **env_kwargs)
    import yaml

    # evaluation reads the env options a model was trained with from this file
    write_text_atomically(os.path.join(args.out, "model.config.yml"),
                          yaml.safe_dump({"recipe": args.recipe, "seed": args.seed,
                                          "hyperparams": {"env_kwargs": {**env_kwargs, "n_leaders": n_leaders}}}))
    print(f"model in {args.out}/model.zip")
    return 0


if __name__ == "__main__":
    sys.exit(main())
