"""A Ray-parallel region-of-attraction and parameter sweep (the ``distributed`` extra).

Every combination of orbit frequency ``omega``, repulsion exponent ``alpha``, number of leaders
``M`` and initial-ball radius is one Ray task running :func:`confine_env.analysis.roa.confinement_probability`
(the phased open-loop leaders of the multi-leader env; M = 1 is the paper's leader). Rows are
appended to a CSV as soon as their task finishes, so an interrupted sweep keeps what it finished,
and ``--resume`` skips rows already there.

Locally: ``python -m baselines.ray_sweep --omega 8 10 --alpha 10 --leaders 1 2 --radius 0.1 0.2``.
On a cluster: start it (``ray start --head`` on one machine, ``ray start --address HEAD:6379`` on
the others), then run the same command with ``RAY_ADDRESS=HEAD:6379`` or ``--address HEAD:6379``.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import os
import sys
from dataclasses import dataclass, field

FIELDS = ["scenario", "direction", "omega", "alpha", "n_leaders", "radius", "samples", "successes", "fraction",
          "ci_low", "ci_high"]


def roa_row(params: dict) -> dict:
    """One sweep point (runs inside a Ray worker, or directly)."""
    from agents.open_loop import PhasedOpenLoopLeaders
    from confine_env.analysis.roa import confinement_probability
    from confine_env.core.scenarios import make_scenario

    sc = make_scenario(params["scenario"], omega=params["omega"], alpha=params["alpha"], n_leaders=params["n_leaders"])
    policy = PhasedOpenLoopLeaders(sc, direction=params["direction"])
    res = confinement_probability(sc, policy, params["radius"], params["samples"], params["seed"])
    return {**{k: params[k] for k in FIELDS[:6]}, "samples": res.samples, "successes": res.successes,
            "fraction": res.fraction, "ci_low": res.ci_low, "ci_high": res.ci_high}


def roa_chunk(params: dict) -> dict:
    """Draws ``offset .. offset + samples - 1`` of one radius under a policy spec (a Ray task, or direct)."""
    from agents.loading import load_policy
    from agents.spec import parse_policy_spec
    from confine_env.analysis.roa import Execution, confinement_probability
    from confine_env.core.scenarios import make_scenario

    sc = make_scenario(params["scenario"], **params["overrides"])
    spec = parse_policy_spec(params["policy"]).with_defaults(**params.get("defaults", {}))
    policy = load_policy(spec, sc, params.get("planner"))
    res = confinement_probability(sc, policy, params["radius"], params["samples"], params["seed"],
                                  Execution(draw_offset=params["offset"]))
    return {"radius": params["radius"], "samples": res.samples, "successes": res.successes}


@dataclass(frozen=True)
class RoaPlay:
    """What every task of a distributed ROA estimate plays: the scenario preset with its
    overrides, and the policy spec with its planner options and the defaults that fill what the
    spec leaves open (``PolicySpec.with_defaults``)."""

    scenario: str
    overrides: dict
    policy: str
    planner: dict | None = None
    defaults: dict = field(default_factory=dict)


def distributed_roa(play: RoaPlay, radii: list[float], samples: int, seed: int, chunks: int,
                    address: str | None = None, progress: bool = True):
    """``confine roa --ray CHUNKS``: each radius's draws split into ``chunks`` Ray tasks (the same
    draws as one process: :func:`confine_env.analysis.roa.confinement_probability`'s ``draw_offset``), for
    planning leaders, whose episodes are slow and independent. Returns one ``RoaResult`` per radius."""
    import ray

    from confine_env.analysis.roa import RoaResult
    from confine_env.analysis.stats import wilson_interval

    ray.init(address=address or os.environ.get("RAY_ADDRESS"), ignore_reinit_error=True,
             include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1)(roa_chunk)
    bounds = [round(samples * c / chunks) for c in range(chunks + 1)]
    pending = [task.remote({"scenario": play.scenario, "overrides": play.overrides, "policy": play.policy,
                            "planner": play.planner, "defaults": play.defaults, "radius": r, "seed": seed,
                            "offset": lo, "samples": hi - lo})
               for r in radii for lo, hi in zip(bounds, bounds[1:]) if hi > lo]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(radii) * samples, unit="episode", desc="roa (ray)", leave=False)
    wins = {r: 0 for r in radii}
    while pending:
        finished, pending = ray.wait(pending, num_returns=1)
        row = ray.get(finished[0])
        wins[row["radius"]] += row["successes"]
        if bar is not None:
            bar.update(row["samples"])
    if bar is not None:
        bar.close()
    return [RoaResult(float(r), samples, wins[r], wins[r] / samples, *wilson_interval(wins[r], samples)) for r in radii]


def sweep(grid: list[dict], out: str, address: str | None = None, resume: bool = False) -> list[dict]:
    """Run ``grid`` as Ray tasks and append each finished row to ``out`` (CSV)."""
    import ray

    done = set()
    if resume and os.path.exists(out):
        with open(out) as f:
            done = {tuple(str(row[k]) for k in FIELDS[:6]) for row in csv.DictReader(f)}
    todo = [p for p in grid if tuple(str(p[k]) for k in FIELDS[:6]) not in done]
    ray.init(address=address or os.environ.get("RAY_ADDRESS"), ignore_reinit_error=True,
             include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1)(roa_row)
    pending = [task.remote(p) for p in todo]
    rows = []
    new_file = not (resume and os.path.exists(out))
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    with open(out, "w" if new_file else "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        if new_file:
            writer.writeheader()
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            row = ray.get(finished[0])
            writer.writerow(row)
            f.flush()  # a finished row is never lost
            rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="case1")
    p.add_argument("--direction", type=int, default=-1)
    p.add_argument("--omega", type=float, nargs="+", default=[10.0])
    p.add_argument("--alpha", type=float, nargs="+", default=[10.0])
    p.add_argument("--leaders", type=int, nargs="+", default=[1])
    p.add_argument("--radius", type=float, nargs="+", default=[0.1, 0.2])
    p.add_argument("--samples", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results/ray_sweep.csv")
    p.add_argument("--address", default=None, help="Ray cluster address (default: RAY_ADDRESS or local)")
    p.add_argument("--resume", action="store_true")
    args = p.parse_args(argv)
    grid = [{"scenario": args.scenario, "direction": args.direction, "omega": w, "alpha": a, "n_leaders": m,
             "radius": r, "samples": args.samples, "seed": args.seed}
            for w, a, m, r in itertools.product(args.omega, args.alpha, args.leaders, args.radius)]
    rows = sweep(grid, args.out, args.address, args.resume)
    print(f"{len(rows)} rows appended to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
