"""Throughput benchmark: ``python -m benchmarks.throughput`` or ``confine bench``.

Everything is measured in one run, on one machine, as medians of repeats, and reported as
ratios to yardsticks measured in the same run (these machines are noisy):

* ``ConfineVectorEnv.step``: env-steps/s and follower-substeps/s for num_envs x N;
* the single env, unwrapped and through ``gym.make`` (wrapped), against ``Pendulum-v1`` unwrapped;
* Gymnasium's ``CartPoleVectorEnv`` at the same num_envs;
* PPO rollout collection through ``ConfineSB3VecEnv`` against ``SubprocVecEnv`` of single envs.

Results go to ``--out`` (JSON) and a markdown table on stdout. Single-threaded (the numba kernels
run on one core; torch is set to one thread).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

import confine_env  # noqa: F401
from agents.open_loop import OpenLoopLeader
from confine_env.vector_env import ConfineVectorEnv

ENV_ID = "confine_env/Confine-v0"
WARMUP = 200  # control steps before timing: past the start-up transient of the step-size controller


def _warm_up(step, max_seconds: float = 2.0) -> None:
    start = time.perf_counter()
    for _ in range(WARMUP):
        step()
        if time.perf_counter() - start > max_seconds:
            break


def _median_rate(fn, units_per_call: float, repeats: int, min_time: float) -> float:
    """Median over ``repeats`` of (units per second), each repeat running ``fn`` for >= min_time."""
    rates = []
    for _ in range(repeats):
        calls, start = 0, time.perf_counter()
        while True:
            fn()
            calls += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_time:
                break
        rates.append(calls * units_per_call / elapsed)
    return statistics.median(rates)


def bench_vector(num_envs: int, n_followers: int, repeats: int, min_time: float, threads: int = 1) -> dict:
    """Case 1 under the paper's (clockwise) open-loop leader, from the 0.05 ball (which it always
    confines), after a 200-step warm-up: the motion a training or ROA run spends its time in."""
    venv = ConfineVectorEnv(num_envs=num_envs, n_followers=n_followers, init_radius=0.05, num_threads=threads)
    venv.reset(seed=0)
    leader = OpenLoopLeader(venv.scenario, direction=-1)
    state = {"k": 0, "substeps": 0}

    def step():  # all lanes share one step count (same horizon, reset together)
        venv.step(np.broadcast_to(leader.action(int(venv.engine.steps[0])), (num_envs, 2)))
        state["k"] += 1
        state["substeps"] += int(venv.engine.substeps.sum())

    _warm_up(step)
    state.update(substeps=0, k0=state["k"])
    steps_rate = _median_rate(step, num_envs, repeats, min_time)
    substeps_per_env_step = state["substeps"] / max(1, (state["k"] - state["k0"]) * num_envs)
    return {"num_envs": num_envs, "n_followers": n_followers, "threads": threads, "env_steps_per_s": steps_rate,
            "substeps_per_env_step": substeps_per_env_step,
            "follower_substeps_per_s": steps_rate * substeps_per_env_step * n_followers}


def _single_stepper(wrapped: bool):
    env = gym.make(ENV_ID, init_radius=0.05) if wrapped else gym.make(ENV_ID, init_radius=0.05).unwrapped
    env.reset(seed=0)
    leader = OpenLoopLeader(env.unwrapped.scenario, direction=-1)
    k = [0]

    def step():
        _, _, term, trunc, _ = env.step(leader.action(k[0]))
        k[0] += 1
        if term or trunc:
            env.reset()
            k[0] = 0

    _warm_up(step)
    return step


def _pendulum_stepper():
    env = gym.make("Pendulum-v1").unwrapped
    env.reset(seed=0)
    action = np.array([0.1], dtype=np.float32)
    return lambda: env.step(action)


def bench_single_vs_pendulum(repeats: int, min_time: float) -> dict:
    """Pendulum, ConfineEnv unwrapped and wrapped, measured in alternation; each ratio is the
    median of per-round ratios, so a slow spell of the machine hits both sides of a ratio."""
    steppers = {"pendulum": _pendulum_stepper(), "unwrapped": _single_stepper(False), "wrapped": _single_stepper(True)}
    rounds = {name: [] for name in steppers}
    for _ in range(repeats):
        for name, fn in steppers.items():
            rounds[name].append(_median_rate(fn, 1, 1, min_time))
    out = {f"{name}_steps_per_s": statistics.median(r) for name, r in rounds.items()}
    for name in ("unwrapped", "wrapped"):
        out[f"{name}_over_pendulum"] = statistics.median(
            [a / b for a, b in zip(rounds[name], rounds["pendulum"])])
    return out


def bench_cartpole_vector(num_envs: int, repeats: int, min_time: float) -> float:
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    venv = CartPoleVectorEnv(num_envs=num_envs)
    venv.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 2, (16, num_envs))
    k = [0]

    def step():
        venv.step(actions[k[0] % 16])
        k[0] += 1

    return _median_rate(step, num_envs, repeats, min_time)


def _make_single():

    return gym.make(ENV_ID)


def bench_ppo_rollout(num_envs: int, n_steps: int, repeats: int) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from confine_env.sb3_vec_env import ConfineSB3VecEnv

    torch.set_num_threads(1)

    class NoOp(BaseCallback):
        def _on_step(self) -> bool:
            return True

    def rollout_rate(venv) -> float:
        model = PPO("MlpPolicy", venv, n_steps=n_steps, seed=0, device="cpu")
        _, callback = model._setup_learn(total_timesteps=10**9, callback=NoOp())
        rates = []
        for _ in range(repeats):
            start = time.perf_counter()
            model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=n_steps)
            rates.append(n_steps * num_envs / (time.perf_counter() - start))
        venv.close()
        return statistics.median(rates)

    native = rollout_rate(ConfineSB3VecEnv(num_envs=num_envs))
    subproc = rollout_rate(SubprocVecEnv([_make_single] * num_envs, start_method="fork"))
    return {"num_envs": num_envs, "n_steps": n_steps, "adapter_steps_per_s": native,
            "subproc_steps_per_s": subproc, "ratio": native / subproc}


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def run(quick: bool = False) -> dict:
    repeats, min_time = (3, 0.1) if quick else (5, 0.3)
    num_envs_list = [1, 64, 1024, 4096]
    followers_list = [1, 3, 10] if quick else [1, 3, 10, 100]
    results: dict = {"cpu": cpu_name(), "cores": os.cpu_count(), "python": sys.version.split()[0],
                     "numpy": np.__version__, "gymnasium": gym.__version__, "quick": quick}
    results["single"] = bench_single_vs_pendulum(2 * repeats + 1, min_time)
    results["vector"] = []
    for n in followers_list:
        for b in num_envs_list:
            if quick and n * b > 4096 * 10:
                continue
            results["vector"].append(bench_vector(b, n, repeats, min_time))
    results["vector"].append(bench_vector(4096, 3, repeats, min_time, threads=os.cpu_count() or 1))
    results["cartpole_vector"] = {b: bench_cartpole_vector(b, repeats, min_time) for b in num_envs_list}
    results["ppo_rollout"] = bench_ppo_rollout(8, 64 if quick else 256, 2 if quick else 3)
    return results


def table(res: dict) -> str:
    one = res["single"]
    lines = [f"CPU: {res['cpu']} ({res['cores']} cores), one thread; medians of repeats.", "",
             "| what | env-steps/s | ratio (median of alternating rounds) |", "|---|---|---|",
             f"| Pendulum-v1, unwrapped (yardstick) | {one['pendulum_steps_per_s']:,.0f} | 1.00 |",
             f"| ConfineEnv, unwrapped | {one['unwrapped_steps_per_s']:,.0f} | "
             f"{one['unwrapped_over_pendulum']:.2f} x Pendulum |",
             f"| ConfineEnv, gym.make (wrapped) | {one['wrapped_steps_per_s']:,.0f} | "
             f"{one['wrapped_over_pendulum']:.2f} x Pendulum |", "",
             "| num_envs | N | env-steps/s | substeps per env-step | follower-substeps/s "
             "| CartPoleVectorEnv env-steps/s |",
             "|---|---|---|---|---|---|"]
    for row in res["vector"]:
        cart = res["cartpole_vector"][row["num_envs"]]
        threads = "" if row["threads"] == 1 else f" ({row['threads']} threads)"
        lines.append(f"| {row['num_envs']}{threads} | {row['n_followers']} | {row['env_steps_per_s']:,.0f} | "
                     f"{row['substeps_per_env_step']:.2f} | {row['follower_substeps_per_s'] / 1e6:,.1f} M "
                     f"| {cart:,.0f} |")
    p = res["ppo_rollout"]
    lines += ["", "| PPO rollout collection | env-steps/s |", "|---|---|",
              f"| ConfineSB3VecEnv, {p['num_envs']} envs | {p['adapter_steps_per_s']:,.0f} |",
              f"| SubprocVecEnv, {p['num_envs']} envs | {p['subproc_steps_per_s']:,.0f} |",
              f"| ratio | {p['ratio']:.2f} x |"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer repeats and sizes (about a minute)")
    p.add_argument("--out", default="results/throughput.json")
    args = p.parse_args(argv)
    res = run(args.quick)
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(res, f, indent=2, default=str)
    print(table(res))
    print(f"\nJSON: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
