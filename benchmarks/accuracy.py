"""Integrator accuracy against scipy's DOP853 (rtol=1e-12, atol=1e-14) over a whole Case 1 episode.

``python -m benchmarks.accuracy [--tol 1e-10 1e-12] [--method dopri5 dop853]`` prints, for each
method and tolerance:
the largest error over any single control interval (the reference restarted from the env's
state), the largest deviation of the whole trajectory from a reference that carries its own
state, and the substeps per control step. The clockwise open-loop leader confines this draw
(seed 1) for the whole horizon.
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym
import numpy as np

import confine_env  # noqa: F401
from agents.open_loop import OpenLoopLeader
from benchmarks.records import provenance, write_record
from benchmarks.reference import reference_interval


def measure(tol: float, seed: int = 1, method: str = "dopri5") -> dict:
    env = gym.make("confine_env/Confine-v0", rtol=tol, atol=tol, method=method)
    env.reset(seed=seed)
    u = env.unwrapped
    sc, ph = u.scenario, u.scenario.physics
    leader = OpenLoopLeader.from_env(env, direction=-1)
    carried = u.engine.fol[:, :, 0].T.copy()
    local = trajectory = 0.0
    substeps = steps = 0
    for k in range(sc.max_steps):
        action = leader.action(k)
        leader0 = u.engine.leader[:, 0, 0].copy()
        start = u.engine.fol[:, :, 0].T.copy()
        velocity = action * sc.leader.max_speed
        restarted = reference_interval(start, leader0, velocity, sc.dt, ph)
        carried = reference_interval(carried, leader0, velocity, sc.dt, ph)
        _, _, term, trunc, info = env.step(action)
        local = max(local, float(np.abs(info["followers"] - restarted).max()))
        trajectory = max(trajectory, float(np.abs(info["followers"] - carried).max()))
        substeps += info["substeps"]
        steps += 1
        if term or trunc:
            break
    return {"method": method, "tol": tol, "steps": steps, "max_interval_error": local,
            "max_trajectory_error": trajectory, "substeps_per_step": substeps / steps}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tol", type=float, nargs="*", default=[1e-10, 1e-12])
    p.add_argument("--method", nargs="*", default=["dopri5"], help="Runge-Kutta pairs (confine_env.core.tableaus)")
    p.add_argument("--record", default=None, help="write the run as a record (results/records/accuracy.json)")
    args = p.parse_args(argv)
    command = "python -m benchmarks.accuracy " + " ".join(sys.argv[1:] if argv is None else argv)
    started = provenance(command.strip())  # the code that ran is the one at the start
    rows = [measure(tol, method=method) for method in args.method for tol in args.tol]
    print(table(rows))
    if args.record:
        write_record(args.record, {**started, "rows": rows})
    return 0


def table(rows: list[dict]) -> str:
    """The measurements as a markdown table."""
    lines = ["| method | rtol = atol | steps | max error over one interval | max trajectory deviation | "
             "substeps / step |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['method']} | {r['tol']:g} | {r['steps']} | {r['max_interval_error']:.1e} | "
                     f"{r['max_trajectory_error']:.1e} | {r['substeps_per_step']:.2f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
