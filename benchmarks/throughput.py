"""Throughput benchmark: ``python -m benchmarks.throughput`` or ``confine bench``.

Everything is measured in one run, on one machine, as medians of repeats, and reported next to
yardsticks measured in the same run (these machines are noisy):

* the regimes learning runs in: ``ConfineVectorEnv`` at 64 and 4096 envs x N = 3 under three
  action streams, the paper's open-loop leader, the shipped PPO policy (deterministic) and uniform
  random actions (close passes, episodes that end and reset all the time), against Gymnasium's
  ``CartPoleVectorEnv`` at the same num_envs. Only ``step`` is timed: the policy's own inference is
  reported apart;
* the single env, unwrapped, under the open loop and under random actions, and through
  ``gym.make`` (wrapped), against ``Pendulum-v1`` unwrapped, in alternating rounds;
* ``ConfineVectorEnv.step`` under the open loop for num_envs x N, and with threads;
* a full ``ConfineVectorEnv.reset`` of 4096 lanes, with and without a seed;
* PPO rollout collection through ``ConfineSB3VecEnv`` against ``SubprocVecEnv`` of single envs;
* this core's double-precision rates from tiny compiled loops (:mod:`benchmarks.peak`): with
  fused multiply-adds (its peak) and with separate multiplies and adds (the kernel's ceiling: it
  may not fuse them, which would change the results), and the fraction of each reached
  (follower-substeps/s x ``kernels.FLOPS_PER_FOLLOWER_SUBSTEP``) by the env under the open loop at
  4096 x 3, by the kernel alone and by its register step alone (:mod:`benchmarks.kernel_split`).

Results go to ``--out`` (JSON) and a markdown table on stdout. Single-threaded except the
threads row (numba kernels on one core; torch set to one thread). Timings are this thread's CPU
time, so another process on the core does not count; the threads row and the PPO rollout (whose
``SubprocVecEnv`` works in other processes) are wall-clock.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numba
import numpy as np

import confine_env  # noqa: F401
from agents.open_loop import OpenLoopLeader
from benchmarks.kernel_split import split
from benchmarks.peak import fma_flops, mul_add_flops
from benchmarks.records import cpu_name, provenance, write_record
from confine_env.core.kernels import FLOPS_PER_FOLLOWER_SUBSTEP
from confine_env.envs.vector import ConfineVectorEnv

ENV_ID = "confine_env/Confine-v0"
WARMUP = 200  # control steps before timing: past the start-up transient of the step-size controller
POLICY = Path(__file__).resolve().parents[1] / "baselines" / "models" / "ppo_case1.zip"
STREAMS = ("open_loop", "policy", "random")
# The integrator settings compared: the default, DOP853 at the same tolerance, and DOP853 at the
# tolerance that meets the default's accuracy on both of benchmarks.accuracy's measures
INTEGRATORS = (("dopri5", 1e-10), ("dop853", 1e-10), ("dop853", 1e-11))
_clock = time.thread_time  # CPU time of this thread: another process on the core does not count


def _warm_up(step, max_seconds: float = 2.0) -> None:
    start = _clock()
    for _ in range(WARMUP):
        step()
        if _clock() - start > max_seconds:
            break


def _median_rate(fn, units_per_call: float, repeats: int, min_time: float, clock=_clock) -> float:
    """Median over ``repeats`` of (units per second), each repeat running ``fn`` for >= min_time."""
    rates = []
    for _ in range(repeats):
        calls, start = 0, clock()
        while True:
            fn()
            calls += 1
            elapsed = clock() - start
            if elapsed >= min_time:
                break
        rates.append(calls * units_per_call / elapsed)
    return statistics.median(rates)


# ------------------------------------------------------------------- the three streams
def _stream_env(stream: str, num_envs: int, n_followers: int = 3):
    """The vector env and its action source for an action stream; ``act(obs)`` returns actions."""
    if stream == "open_loop":  # from the 0.05 ball, which the open loop always confines
        venv = ConfineVectorEnv(num_envs=num_envs, n_followers=n_followers, init_radius=0.05)
        leader = OpenLoopLeader(venv.scenario, direction=-1)
        return venv, lambda obs: np.broadcast_to(leader.action(int(venv.engine.steps[0])), (num_envs, 2))
    if stream == "random":  # Case 1's own start ball: dives through the followers, many episode ends
        venv = ConfineVectorEnv(num_envs=num_envs, n_followers=n_followers)
        rng = np.random.default_rng(0)
        return venv, lambda obs: rng.uniform(-1.0, 1.0, (num_envs, 2))
    import torch

    from agents.loading import load_policy, policy_env_kwargs

    torch.set_num_threads(1)
    venv = ConfineVectorEnv(num_envs=num_envs, n_followers=n_followers, **policy_env_kwargs(str(POLICY)))
    policy = load_policy(str(POLICY), venv.scenario)
    return venv, lambda obs: policy.predict(obs, deterministic=True)[0]


def bench_stream(stream: str, num_envs: int, repeats: int, min_time: float) -> dict:
    """``ConfineVectorEnv.step`` under one action stream, autoresets included (they are the env's
    work); the actions are computed outside the timed region."""
    venv, act = _stream_env(stream, num_envs)
    obs, _ = venv.reset(seed=0)
    state = {"obs": obs, "steps": 0, "substeps": 0, "ends": 0, "step_time": 0.0, "act_time": 0.0}

    def step():
        t0 = _clock()
        action = act(state["obs"])
        t1 = _clock()
        state["obs"], _, term, trunc, _ = venv.step(action)
        t2 = _clock()
        state["act_time"] += t1 - t0
        state["step_time"] += t2 - t1
        state["steps"] += 1
        state["substeps"] += int(venv.engine.substeps.sum())
        state["ends"] += int(np.count_nonzero(term | trunc))

    _warm_up(step)
    rates = []
    for _ in range(repeats):
        state.update(steps=0, substeps=0, ends=0, step_time=0.0, act_time=0.0)
        while state["step_time"] + state["act_time"] < min_time:
            step()
        rates.append((state["steps"] * num_envs / state["step_time"], state["substeps"] / state["step_time"],
                      state["ends"] / (state["steps"] * num_envs), state["act_time"] / state["steps"]))
    env_rate, substep_rate, ends, act = (statistics.median(r[i] for r in rates) for i in range(4))
    n = venv.scenario.n_followers
    venv.close()
    return {"stream": stream, "num_envs": num_envs, "n_followers": n, "env_steps_per_s": env_rate,
            "substeps_per_env_step": substep_rate / env_rate, "follower_substeps_per_s": substep_rate * n,
            "episode_ends_per_env_step": ends, "action_ms_per_step": 1e3 * act}


# -------------------------------------------------------------------------- sweeps
def bench_vector(num_envs: int, n_followers: int, repeats: int, min_time: float, threads: int = 1,
                 method: str = "dopri5", tol: float = 1e-10) -> dict:
    """Case 1 under the paper's (clockwise) open-loop leader, from the 0.05 ball (which it always
    confines), after a 200-step warm-up: the motion a training or ROA run spends its time in."""
    venv = ConfineVectorEnv(num_envs=num_envs, n_followers=n_followers, init_radius=0.05, num_threads=threads,
                            method=method, rtol=tol, atol=tol)
    venv.reset(seed=0)
    leader = OpenLoopLeader(venv.scenario, direction=-1)
    state = {"k": 0, "substeps": 0}

    def step():  # all lanes share one step count (same horizon, reset together)
        venv.step(np.broadcast_to(leader.action(int(venv.engine.steps[0])), (num_envs, 2)))
        state["k"] += 1
        state["substeps"] += int(venv.engine.substeps.sum())

    _warm_up(step)
    state.update(substeps=0, k0=state["k"])
    clock = _clock if threads == 1 else time.perf_counter  # other threads' work is not this thread's time
    steps_rate = _median_rate(step, num_envs, repeats, min_time, clock)
    substeps_per_env_step = state["substeps"] / max(1, (state["k"] - state["k0"]) * num_envs)
    return {"num_envs": num_envs, "n_followers": n_followers, "threads": threads, "method": method, "tol": tol,
            "env_steps_per_s": steps_rate,
            "substeps_per_env_step": substeps_per_env_step,
            "follower_substeps_per_s": steps_rate * substeps_per_env_step * n_followers}


def bench_reset(num_envs: int, repeats: int) -> dict:
    """A full ``ConfineVectorEnv.reset`` of every lane, microseconds per lane (median of
    ``repeats``): with a seed (every lane's generator is made again from the seed, then draws) and
    without (each lane draws from its own generator)."""
    venv = ConfineVectorEnv(num_envs=num_envs)
    venv.reset(seed=0)
    out = {"num_envs": num_envs}
    for name, kwargs in (("seeded", lambda k: {"seed": k}), ("unseeded", lambda k: {})):
        times = []
        for k in range(repeats):
            start = _clock()
            venv.reset(**kwargs(k))
            times.append(_clock() - start)
        out[f"{name}_us_per_lane"] = 1e6 * statistics.median(times) / num_envs
        out[f"{name}_us_per_lane_range"] = (1e6 * min(times) / num_envs, 1e6 * max(times) / num_envs)
    venv.close()
    return out


def _single_stepper(wrapped: bool, stream: str = "open_loop") -> Callable[[], None]:
    kw = {"init_radius": 0.05} if stream == "open_loop" else {}
    env = gym.make(ENV_ID, **kw) if wrapped else gym.make(ENV_ID, **kw).unwrapped
    env.reset(seed=0)
    leader = OpenLoopLeader(env.unwrapped.scenario, direction=-1)
    rng = np.random.default_rng(0)
    k = [0]

    def step():
        action = leader.action(k[0]) if stream == "open_loop" else rng.uniform(-1.0, 1.0, 2)
        _, _, term, trunc, _ = env.step(action)
        k[0] += 1
        if term or trunc:
            env.reset()
            k[0] = 0

    _warm_up(step)
    return step


def _pendulum_stepper() -> Callable[[], None]:
    env = gym.make("Pendulum-v1").unwrapped
    env.reset(seed=0)
    action = np.array([0.1], dtype=np.float32)
    return lambda: env.step(action)


def bench_single_vs_pendulum(repeats: int, min_time: float) -> dict:
    """Pendulum and ConfineEnv (unwrapped under the open loop and random actions, wrapped under
    the open loop) measured in alternation; each ratio is the median of per-round ratios, so a
    slow spell of the machine hits both sides of a ratio."""
    steppers = {"pendulum": _pendulum_stepper(), "unwrapped": _single_stepper(False),
                "unwrapped_random": _single_stepper(False, "random"), "wrapped": _single_stepper(True)}
    rounds = {name: [] for name in steppers}
    for _ in range(repeats):
        for name, fn in steppers.items():
            rounds[name].append(_median_rate(fn, 1, 1, min_time))
    out = {f"{name}_steps_per_s": statistics.median(r) for name, r in rounds.items()}
    for name in ("unwrapped", "unwrapped_random", "wrapped"):
        ratios = [a / b for a, b in zip(rounds[name], rounds["pendulum"])]
        out[f"{name}_over_pendulum"] = statistics.median(ratios)
        out[f"{name}_over_pendulum_range"] = (min(ratios), max(ratios))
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

    from confine_env.wrappers.sb3 import ConfineSB3VecEnv

    torch.set_num_threads(1)

    class NoOp(BaseCallback):
        def _on_step(self) -> bool:
            return True

    def rollout_rate(venv) -> float:
        model = PPO("MlpPolicy", venv, n_steps=n_steps, seed=0, device="cpu")
        _, callback = model._setup_learn(total_timesteps=10**9, callback=NoOp())
        rates = []
        for _ in range(repeats):
            start = time.perf_counter()  # wall clock: the subprocesses' time counts here
            model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=n_steps)
            rates.append(n_steps * num_envs / (time.perf_counter() - start))
        venv.close()
        return statistics.median(rates)

    native = rollout_rate(ConfineSB3VecEnv(num_envs=num_envs))
    subproc = rollout_rate(SubprocVecEnv([_make_single] * num_envs, start_method="fork"))
    return {"num_envs": num_envs, "n_steps": n_steps, "adapter_steps_per_s": native,
            "subproc_steps_per_s": subproc, "ratio": native / subproc}


def bench_roa(method: str, samples: int, tol: float = 1e-10) -> dict:
    """Wall time of the ROA estimate ``confine roa --scenario case1 --radius 0.125 --direction -1``
    with ``samples`` draws, integrated by ``method`` at rtol = atol = ``tol`` (compile excluded)."""
    from agents.loading import load_policy
    from agents.spec import parse_policy_spec
    from confine_env.analysis.roa import confinement_probability
    from confine_env.core.scenarios import make_scenario

    scenario = make_scenario("case1", method=method, rtol=tol, atol=tol)
    policy = load_policy(parse_policy_spec("open_loop").with_defaults(direction=-1, omega=None), scenario, None)
    confinement_probability(scenario, policy, 0.125, samples=8)  # compiles
    t0 = time.perf_counter()
    res = confinement_probability(scenario, policy, 0.125, samples=samples)
    return {"method": method, "tol": tol, "samples": samples, "seconds": time.perf_counter() - t0,
            "fraction": res.fraction, "ci": [res.ci_low, res.ci_high]}


def run(quick: bool = False) -> dict:
    repeats, min_time = (3, 0.1) if quick else (5, 0.3)
    num_envs_list = [1, 64, 1024, 4096]
    followers_list = [1, 3, 10] if quick else [1, 3, 10, 100]
    results: dict = {"cpu": cpu_name(), "cores": os.cpu_count(), "python": sys.version.split()[0],
                     "numpy": np.__version__, "numba": numba.__version__, "gymnasium": gym.__version__,
                     "quick": quick, "flops_per_follower_substep": FLOPS_PER_FOLLOWER_SUBSTEP}
    results["fma_flops"] = fma_flops()
    results["mul_add_flops"] = mul_add_flops()
    results["single"] = bench_single_vs_pendulum(2 * repeats + 1, min_time)
    results["streams"] = [bench_stream(s, b, repeats, min_time) for b in (64, 4096) for s in STREAMS]
    results["reset"] = bench_reset(4096, repeats)
    results["vector"] = []
    for n in followers_list:
        for b in num_envs_list:
            if quick and n * b > 4096 * 10:
                continue
            results["vector"].append(bench_vector(b, n, repeats, min_time))
    results["vector"].append(bench_vector(4096, 3, repeats, min_time, threads=os.cpu_count() or 1))
    results["methods"] = [{**bench_vector(4096, 3, repeats, min_time, method=m, tol=tol),
                           "roa": bench_roa(m, 500 if quick else 2000, tol)} for m, tol in INTEGRATORS]
    results["cartpole_vector"] = {b: bench_cartpole_vector(b, repeats, min_time) for b in num_envs_list}
    results["ppo_rollout"] = bench_ppo_rollout(8, 64 if quick else 256, 2 if quick else 3)
    by = {(r["stream"], r["num_envs"]): r for r in results["streams"]}
    results["random_over_policy_4096"] = (by[("random", 4096)]["env_steps_per_s"]
                                          / by[("policy", 4096)]["env_steps_per_s"])
    results["split"] = split(3)
    per_follower_substep = {  # seconds
        "env": 1.0 / by[("open_loop", 4096)]["follower_substeps_per_s"],
        "kernel": 1e-9 * results["split"]["kernel_ns"] / 3,
        "register_step": 1e-9 * results["split"]["register_step_ns"] / 3,
    }
    for rate in ("fma", "mul_add"):
        results[f"fraction_of_{rate}_peak"] = {name: FLOPS_PER_FOLLOWER_SUBSTEP / (t * results[f"{rate}_flops"])
                                               for name, t in per_follower_substep.items()}
    return results


def _peak_shares(res: dict, rate: str) -> str:
    share = {name: f"{100 * f:.0f}%" for name, f in res[f"fraction_of_{rate}_peak"].items()}
    return f"env step {share['env']}, kernel {share['kernel']}, register step {share['register_step']}"


def _peaks(res: dict) -> str:
    return (f"of the FMA peak ({res['fma_flops'] / 1e9:.1f} GFLOP/s): {_peak_shares(res, 'fma')}; of the rate "
            f"with separate multiplies and adds, the kernel's ceiling ({res['mul_add_flops'] / 1e9:.1f} GFLOP/s): "
            f"{_peak_shares(res, 'mul_add')}")


def summary(res: dict) -> str:
    """The README's table: the issue's measures from this run (the full tables follow it)."""
    one, reset = res["single"], res["reset"]
    by = {(r["stream"], r["num_envs"]): r for r in res["streams"]}
    cart = res["cartpole_vector"][4096]

    def single(name: str) -> str:
        lo, hi = one[f"{name}_over_pendulum_range"]
        return (f"{one[f'{name}_steps_per_s']:,.0f} env-steps/s | {one[f'{name}_over_pendulum']:.2f} x Pendulum-v1 "
                f"({lo:.2f}-{hi:.2f})")

    lines = ["| measure (one thread) | this run | against |", "|---|---|---|",
             f"| single env, unwrapped, open loop | {single('unwrapped')} |",
             f"| single env, unwrapped, random actions | {single('unwrapped_random')} |"]
    for stream in STREAMS:
        r = by[(stream, 4096)]
        against = f"CartPoleVectorEnv: {cart:,.0f} env-steps/s"
        if stream == "random":
            against = f"{res['random_over_policy_4096']:.2f} x the policy's env-steps/s"
        lines.append(f"| 4096 envs x 3 followers, {stream.replace('_', ' ')} | "
                     f"{r['env_steps_per_s']:,.0f} env-steps/s | {against} |")
    for r in res["methods"]:
        roa = r["roa"]
        lines.append(f"| integrator {r['method']} (rtol = atol = {r['tol']:g}): 4096 x 3 open loop; ROA of "
                     f"{roa['samples']} draws at r = 0.125 | {r['env_steps_per_s']:,.0f} env-steps/s; "
                     f"ROA {roa['seconds']:.1f} s | P(confined) {roa['fraction']:.3f} "
                     f"[{roa['ci'][0]:.3f}, {roa['ci'][1]:.3f}] |")
    lines += [f"| full reset of {reset['num_envs']} lanes | {reset['unseeded_us_per_lane']:.1f} us per lane; "
              f"{reset['seeded_us_per_lane']:.1f} us with a seed (every lane's generator made again) | |",
              f"| share of one core's arithmetic rate, open loop at 4096 x 3 | {_peaks(res)} | |"]
    return "\n".join(lines)


def table(res: dict, processor: bool = True) -> str:
    """The full tables; ``processor=False`` leaves the processor's name out (the pages' form: the
    record keeps it)."""
    one = res["single"]

    def ratio(name: str) -> str:
        lo, hi = one[f"{name}_over_pendulum_range"]
        return f"{one[f'{name}_over_pendulum']:.2f} x Pendulum ({lo:.2f}-{hi:.2f})"

    cpu = f"CPU: {res['cpu']} ({res['cores']} cores)" if processor else f"{res['cores']} cores"
    lines = [f"{cpu}, one thread; medians of repeats (thread CPU time).", "",
             "| what | env-steps/s | ratio (median and range of alternating rounds) |", "|---|---|---|",
             f"| Pendulum-v1, unwrapped (yardstick) | {one['pendulum_steps_per_s']:,.0f} | 1.00 |",
             f"| ConfineEnv, unwrapped, open loop | {one['unwrapped_steps_per_s']:,.0f} | {ratio('unwrapped')} |",
             f"| ConfineEnv, unwrapped, random actions | {one['unwrapped_random_steps_per_s']:,.0f} | "
             f"{ratio('unwrapped_random')} |",
             f"| ConfineEnv, gym.make (wrapped), open loop | {one['wrapped_steps_per_s']:,.0f} | {ratio('wrapped')} |",
             "", "| action stream | num_envs x N | env-steps/s | substeps per env-step | follower-substeps/s "
             "| episode ends per env-step | actions (ms/step, untimed) | CartPoleVectorEnv env-steps/s |",
             "|---|---|---|---|---|---|---|---|"]
    for r in res["streams"]:
        cart = res["cartpole_vector"][r["num_envs"]]
        lines.append(f"| {r['stream']} | {r['num_envs']} x {r['n_followers']} | {r['env_steps_per_s']:,.0f} | "
                     f"{r['substeps_per_env_step']:.2f} | {r['follower_substeps_per_s'] / 1e6:,.1f} M | "
                     f"{r['episode_ends_per_env_step']:.4f} | {r['action_ms_per_step']:.2f} | {cart:,.0f} |")
    reset = res["reset"]
    lines += ["", f"Random over shipped policy, 4096 x 3: {res['random_over_policy_4096']:.2f}. "
              f"A full reset of {reset['num_envs']} lanes: {reset['seeded_us_per_lane']:.1f} us per lane with a "
              f"seed ({reset['seeded_us_per_lane_range'][0]:.1f}-{reset['seeded_us_per_lane_range'][1]:.1f}), "
              f"{reset['unseeded_us_per_lane']:.1f} us without "
              f"({reset['unseeded_us_per_lane_range'][0]:.1f}-{reset['unseeded_us_per_lane_range'][1]:.1f}). "
              f"At {res['flops_per_follower_substep']} flops per follower-substep, open loop at 4096 x 3: "
              f"{_peaks(res)}. Per "
              f"lane-substep at N = 3 (`benchmarks.kernel_split`): register step alone "
              f"{res['split']['register_step_ns']:.1f} ns, kernel {res['split']['kernel_ns']:.1f} ns, env step "
              f"{res['split']['env_step_ns']:.1f} ns.", "",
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
    p.add_argument("--record", default=None, help="also write the run as a record (results/records/bench.json)")
    args = p.parse_args(argv)
    started = provenance("confine bench" + (" --quick" if args.quick else ""))  # the code at the start
    res = run(args.quick)
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(res, f, indent=2, default=str)
    if args.record:
        write_record(args.record, {**started, "results": json.loads(json.dumps(res, default=str))})
    print(summary(res), "", table(res), sep="\n")
    print(f"\nJSON: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
