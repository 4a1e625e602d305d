"""What a leader does on Case 1: its distance to the target, its angular rate about it and its
action's size, over held-out episodes.

``python tools/leader_motion.py SPEC [--episodes 16] [--after 10]``

Plays ``SPEC`` (any policy spec of ``confine evaluate``) on ``--episodes`` Case 1 episodes from the
paper's 0.125 ball (env seeds 10,000 on) and prints, over the steps after ``--after`` time units,
the leader's distance to the target (mean, min, max), its angular rate about the target (mean
and standard deviation; negative is clockwise) and the share of steps whose action is at the
box's bound in some component.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def motion(spec: str, episodes: int = 16, after: float = 10.0) -> dict:
    from agents.loading import load_policy
    from confine_env.core.engine import BatchEngine
    from confine_env.core.policy import leader_actions, observation_options
    from confine_env.core.scenarios import make_scenario

    scenario = make_scenario("case1")
    policy = load_policy(spec, scenario)
    engine = BatchEngine(scenario, episodes, **observation_options(policy))
    engine.reset(np.arange(episodes), [np.random.default_rng(10_000 + i) for i in range(episodes)],
                 {"init_radius": 0.125})
    obs, state, start = engine.observe(), None, np.ones(episodes, dtype=bool)
    angle = np.arctan2(obs[:, 0, 1], obs[:, 0, 0])
    distances, rates, at_bound = [], [], []
    for k in range(scenario.max_steps):
        action, state = leader_actions(policy, obs, state, start, engine)
        start[:] = False
        obs = engine.step(action).obs
        new = np.arctan2(obs[:, 0, 1], obs[:, 0, 0])
        if (k + 1) * scenario.dt > after:
            distances.append(np.hypot(obs[:, 0, 0], obs[:, 0, 1]))
            rates.append(np.angle(np.exp(1j * (new - angle))) / scenario.dt)
            at_bound.append(np.abs(action[:, 0]).max(axis=1) >= 1.0)
        angle = new
    d, w = np.concatenate(distances), np.concatenate(rates)
    return {"distance": (float(d.mean()), float(d.min()), float(d.max())), "rate": (float(w.mean()), float(w.std())),
            "at_bound": float(np.mean(at_bound)), "confined": float(engine.confined.mean())}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("spec")
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--after", type=float, default=10.0, help="time units left out at the start")
    args = p.parse_args(argv)
    m = motion(args.spec, args.episodes, args.after)
    print(f"distance to the target: mean {m['distance'][0]:.2f} (min {m['distance'][1]:.2f}, max "
          f"{m['distance'][2]:.2f}); angular rate: mean {m['rate'][0]:.2f} rad per time unit (sd {m['rate'][1]:.2f}); "
          f"action at the bound: {m['at_bound']:.2f} of the steps; confined at the end: {m['confined']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
