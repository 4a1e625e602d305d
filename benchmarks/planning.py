"""Time of one full-horizon Case 1 episode under the planning leader, on one core, by part.

``python -m benchmarks.planning [--policy plan:baselines/models/ppo_case1.zip] [--seed 2000000]``

It plays one episode of the single env from the paper's 0.125 ball (6284 control steps) and
reports the wall time and how it splits: the rollouts' engine steps, the rollouts' policy
network (the numpy copy of the model), the real step's own policy call (the SB3 model) and
engine step, and the overhead (snapshots, perturbations, cost, bookkeeping, Python).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy loads
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

DEFAULT_POLICY = "plan:" + os.path.join("baselines", "models", "ppo_case1.zip")


def time_episode(spec: str, seed: int, init_radius: float = 0.125, planner: dict | None = None) -> dict:
    import gymnasium as gym

    import confine_env  # noqa: F401
    from agents.loading import load_policy, policy_env_kwargs
    from confine_env.core.scenarios import make_scenario

    kwargs = {**policy_env_kwargs(spec), "init_radius": init_radius}
    env = gym.make("confine_env/Confine-v0", **kwargs)
    policy = load_policy(spec, make_scenario("case1", **kwargs), planner)
    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "bind"):
        policy.bind(env.unwrapped.engine)
    act_s = step_s = 0.0
    state, start, steps, confined = None, True, 0, True
    clock = time.perf_counter
    begin = clock()
    while True:
        t0 = clock()
        action, state = policy.predict(obs, state=state, episode_start=np.array([start]), deterministic=True)
        t1 = clock()
        obs, _, terminated, truncated, info = env.step(action)
        step_s += clock() - t1
        act_s += t1 - t0
        start, steps, confined = False, steps + 1, info["confined"]
        if terminated or truncated:
            break
    wall = clock() - begin
    out = {"policy": spec, "seed": seed, "steps": steps, "confined": bool(confined), "wall_s": wall,
           "real_step_engine_s": step_s}
    seconds = getattr(policy, "seconds", None)
    if seconds is not None:
        out.update(rollout_engine_s=seconds["engine"], rollout_policy_s=seconds["policy"],
                   real_step_policy_s=seconds["base"],
                   overhead_s=act_s - seconds["base"] - seconds["engine"] - seconds["policy"],
                   replans=policy.replans, searches=policy.searches)
    else:
        out["real_step_policy_s"] = act_s
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.planning", description=__doc__.splitlines()[0])
    p.add_argument("--policy", action="append", help=f"policy spec, repeatable (default {DEFAULT_POLICY})")
    p.add_argument("--seed", type=int, default=2_000_000)
    p.add_argument("--init-radius", type=float, default=0.125)
    p.add_argument("--json", default=None, help="also write the rows to this file")
    args = p.parse_args(argv)
    rows = [time_episode(spec, args.seed, args.init_radius) for spec in args.policy or [DEFAULT_POLICY]]
    for row in rows:
        print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in row.items()}))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
