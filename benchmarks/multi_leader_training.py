"""Training throughput for several leaders: the batched path against SuperSuit, in one run.

``python -m benchmarks.multi_leader_training`` runs the same PPO (the single-leader
hyperparameters, one thread) for the same number of agent-steps on

* the batched path: ``ConfineSB3VecEnv(num_envs=B, n_leaders=M)``, one engine call per step for
  all B x M rows;
* SuperSuit: ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1`` over ``multi_leader_v1``
  (as ``baselines.shared_policy`` trains), one Python env per copy,

and prints the agent-steps per second the learner sees (collection and updates together) and
their ratio. Rounds alternate between the two, because the machine is noisy; the medians are
reported. Requires the ``train`` and ``multiagent`` extras.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time


def _supersuit(copies: int, **kwargs):
    import supersuit as ss

    from confine_env import multi_leader_v1

    venv = ss.pettingzoo_env_to_vec_env_v1(multi_leader_v1.parallel_env(**kwargs))
    return ss.concat_vec_envs_v1(venv, copies, num_cpus=0, base_class="stable_baselines3")


def _learner_rate(make_env, steps: int) -> float:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    venv = make_env()
    # unseeded: SuperSuit's vector env has no seed() (baselines.shared_policy.SeededVecEnv adds it)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=1024, n_epochs=5, device="cpu",
                policy_kwargs={"net_arch": [64, 64], "log_std_init": -1.5})
    start = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n-leaders", type=int, default=2)
    p.add_argument("--copies", type=int, default=16, help="episodes in parallel (B), the same for both paths")
    p.add_argument("--steps", type=int, default=65_536, help="agent-steps per measurement")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--out", default=None, help="write the numbers as JSON here")
    args = p.parse_args(argv)

    from confine_env.wrappers.sb3 import ConfineSB3VecEnv

    kwargs = {"n_leaders": args.n_leaders, "residual": -1, "residual_scale": 0.5, "horizon": 30.0,
              "init_radius": 0.3, "terminate_on_violation": True, "tracking_penalty": 0.5}
    paths = {
        "batched (ConfineSB3VecEnv)": lambda: ConfineSB3VecEnv(num_envs=args.copies, **kwargs),
        "SuperSuit": lambda: _supersuit(args.copies, **kwargs),
    }
    rates: dict[str, list[float]] = {name: [] for name in paths}
    for _ in range(args.rounds):
        for name, make in paths.items():
            rates[name].append(_learner_rate(make, args.steps))
    medians = {name: statistics.median(r) for name, r in rates.items()}
    batched, supersuit = medians.values()
    print(f"PPO on M = {args.n_leaders} leaders, {args.copies} episodes in parallel, {args.steps} agent-steps, "
          f"{args.rounds} alternating rounds (medians; spread in brackets)")
    print("| path | agent-steps/s seen by the learner |\n|---|---|")
    for name, r in rates.items():
        print(f"| {name} | {medians[name]:,.0f} [{min(r):,.0f} .. {max(r):,.0f}] |")
    print(f"| ratio | {batched / supersuit:.2f} x |")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"args": vars(args), "rates": rates, "ratio": batched / supersuit}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
