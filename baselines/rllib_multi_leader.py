"""RLlib PPO on the multi-leader env (the ``distributed`` extra; Ray 2.60's new API stack).

``python -m baselines.rllib_multi_leader --recipe ppo_m2 --iterations 50 --out runs/rllib`` trains
the recipe's run (its env options, number of leaders and PPO hyperparameters, in RLlib's names:
:func:`recipe_config`; ``--iterations`` defaults to the recipe's steps), with one policy shared
by all leaders (``--policies shared``, default) or one per leader
(``--policies per-agent``), and checkpoints after every ``--checkpoint-every`` iterations
(``--resume DIR`` continues from a checkpoint). It runs locally with ``ray.init()``, or on a cluster
with ``RAY_ADDRESS`` / ``--address`` (see ``baselines/ray_sweep.py`` for starting one).
"""

from __future__ import annotations

import argparse
import os
import sys

ENV_NAME = "confine_multi_leader"


def _make_env(config: dict):
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from confine_env import multi_leader_v1

    return ParallelPettingZooEnv(multi_leader_v1.parallel_env(**config))


def build_config(n_leaders: int = 2, policies: str = "shared", env_kwargs: dict | None = None,  # noqa: PLR0913
                 train_batch_size: int = 4000, minibatch_size: int = 500, num_epochs: int = 5,
                 num_env_runners: int = 0, seed: int = 0, ppo: dict | None = None):
    """A PPOConfig for ``multi_leader_v1`` on RLlib's new API stack; ``ppo`` holds further
    arguments of ``PPOConfig.training`` (``gamma``, ``lr``, ``lambda_``, ``clip_param``)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    register_env(ENV_NAME, _make_env)
    env_config = {"n_leaders": n_leaders, **(env_kwargs or {})}
    agents = [f"leader_{j}" for j in range(n_leaders)]
    if policies == "shared":
        ids = {"shared"}

        def mapping(agent_id, episode, **kwargs):
            return "shared"
    elif policies == "per-agent":
        ids = set(agents)

        def mapping(agent_id, episode, **kwargs):
            return agent_id
    else:
        raise ValueError(f"policies must be 'shared' or 'per-agent', got {policies!r}")
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=env_config)
        .env_runners(num_env_runners=num_env_runners)
        .multi_agent(policies=ids, policy_mapping_fn=mapping)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={pid: RLModuleSpec() for pid in ids}))
        .training(train_batch_size_per_learner=train_batch_size, minibatch_size=minibatch_size,
                  num_epochs=num_epochs, **(ppo or {}))
        .debugging(seed=seed)
    )


def train(iterations: int = 50, out: str = "runs/rllib", checkpoint_every: int = 10, resume: str | None = None,
          address: str | None = None, **config_kwargs) -> str:
    """Train and checkpoint; returns the last checkpoint's path."""
    import ray

    ray.init(address=address or os.environ.get("RAY_ADDRESS"), ignore_reinit_error=True, include_dashboard=False,
             log_to_driver=False)
    algo = build_config(**config_kwargs).build_algo()
    if resume:
        algo.restore_from_path(os.path.abspath(resume))
    path = os.path.abspath(os.path.join(out, "checkpoint"))
    for i in range(iterations):
        result = algo.train()
        ret = result.get("env_runners", {}).get("episode_return_mean")
        print(f"iteration {i + 1}: episode_return_mean {ret}")
        if (i + 1) % checkpoint_every == 0 or i + 1 == iterations:
            algo.save_to_path(path)
    algo.stop()
    return path


def recipe_config(name: str, seed: int = 0) -> tuple[dict, int]:
    """:func:`build_config`'s arguments for recipe ``name``'s train stage, and its number of
    iterations: a train batch is one SB3 rollout (``n_steps`` x ``n_envs``), RLlib's minibatch
    SB3's ``batch_size``."""
    from baselines.recipe_schema import train_settings

    hp, env_kwargs = train_settings(name)
    n_leaders = int(env_kwargs.pop("n_leaders", 1))
    batch = int(hp["n_steps"]) * int(hp["n_envs"])
    kwargs = {"n_leaders": n_leaders, "env_kwargs": env_kwargs, "train_batch_size": batch,
              "minibatch_size": int(hp["batch_size"]), "num_epochs": int(hp["n_epochs"]), "seed": seed,
              "ppo": {"gamma": float(hp["gamma"]), "lr": float(hp["learning_rate"]), "lambda_": float(hp["gae_lambda"]),
                      "clip_param": float(hp["clip_range"])}}
    return kwargs, max(1, round(float(hp["n_timesteps"]) / batch))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--recipe", default="ppo_m2", help="the recipe whose train stage this trains (baselines/recipes)")
    p.add_argument("--policies", default="shared", choices=["shared", "per-agent"])
    p.add_argument("--iterations", type=int, default=None, help="default: the recipe's steps in train batches")
    p.add_argument("--checkpoint-every", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/rllib")
    p.add_argument("--resume", default=None)
    p.add_argument("--address", default=None)
    args = p.parse_args(argv)
    kwargs, iterations = recipe_config(args.recipe, args.seed)
    path = train(args.iterations or iterations, args.out, args.checkpoint_every, args.resume, args.address,
                 policies=args.policies, **kwargs)
    print(f"checkpoint: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
