"""Soak run: many adversarial env-steps through the batched engine, checked at every step.

``python tools/soak.py --steps 1e8 --workers 2 [--record results/records/soak.json]``

The steps are split evenly over every configuration (:data:`CONFIGS`: one and three leaders,
6 and 10 followers, alpha 10 and 30, the keep-out filter on and off) and every adversarial
leader (:data:`LEADERS`), each run as a batch of lanes with same-step autoreset, for as many
steps as its share. At every step it checks that no observation, reward or state is non-finite,
that every observation is inside the observation space, and it counts the episodes that end
with ``integration_failed``. The resident memory is sampled as the run goes, to show that it
stays flat. The run fails (exit code 1) on any error, non-finite value, observation outside its
space or integration failure.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

LANES = 256  # lanes per batch: enough to keep the kernel's blocks full


@dataclass(frozen=True)
class Config:
    n_leaders: int
    n_followers: int
    alpha: float
    keepout_filter: float | None = None


CONFIGS = tuple(Config(m, n, a, f) for m, n, a, f in itertools.product((1, 3), (6, 10), (10.0, 30.0), (None, 0.1))
                if not (m == 1 and f is not None))  # the keep-out filter matters with several leaders
LEADERS = ("random", "bang_bang", "huge")  # the adversaries of the documented soak
CHASERS = ("dive", "squeeze")  # leaders that chase the followers: see the docs' reliability page


def leader_actions(kind: str, info: dict, rng: np.random.Generator, shape: tuple[int, int, int]) -> np.ndarray:
    """Adversarial actions ``(B, M, 2)``: uniform; a random corner of the box; a signed 1e30 (clipped
    to the speed bound); full speed at the nearest follower; full speed at the followers' centroid,
    which squeezes them between several leaders."""
    if kind == "random":
        return rng.uniform(-1.0, 1.0, shape)
    if kind == "bang_bang":
        return rng.choice([-1.0, 1.0], shape)
    if kind == "huge":
        return rng.choice([-1e30, 1e30], shape)
    followers = info["followers"][:, None, :, :2]  # (B, 1, N, 2)
    leaders = info["leader"].reshape(shape)[:, :, None, :]  # (B, M, 1, 2); one leader's is (B, 2)
    gap = followers - leaders  # (B, M, N, 2)
    if kind == "dive":
        nearest = np.argmin(np.linalg.norm(gap, axis=3), axis=2)  # (B, M)
        heading = np.take_along_axis(gap, nearest[:, :, None, None], axis=2)[:, :, 0]
    elif kind == "squeeze":
        heading = gap.mean(axis=2)
    else:
        raise ValueError(f"leader must be one of {LEADERS + CHASERS}, got {kind!r}")
    norm = np.maximum(np.abs(heading).max(axis=2, keepdims=True), 1e-12)
    return heading / norm


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def run_share(config: Config, kind: str, steps: int, seed: int, max_substeps: int | None = None) -> dict:
    """``steps`` lane-steps of one configuration under one leader; the counts and the memory samples."""
    from gymnasium.vector import AutoresetMode

    from confine_env.core.engine import TERMINATION_REASONS
    from confine_env.core.episodes import EpisodeBatch
    from confine_env.core.scenarios import make_scenario

    failed_code = TERMINATION_REASONS.index("integration_failed")
    scenario = make_scenario("case1", n_leaders=config.n_leaders, n_followers=config.n_followers,
                             alpha=config.alpha, keepout_filter=config.keepout_filter, leader_start_phase=None,
                             **({} if max_substeps is None else {"max_substeps": max_substeps}))
    batch = EpisodeBatch(scenario, LANES, "plain", 1, AutoresetMode.SAME_STEP)
    space = batch.engine.observation_space()
    rng = np.random.default_rng(seed)
    obs, info = batch.reset(seed=seed)
    counts = {"lane_steps": 0, "episodes": 0, "integration_failed": 0, "non_finite": 0, "outside_space": 0,
              "max_substeps": 0}
    rss, t0 = [], time.perf_counter()
    for k in range(max(1, steps // LANES)):
        out = batch.step(leader_actions(kind, info, rng, (LANES, config.n_leaders, 2)))
        info = out.infos
        ended = out.ended
        reasons = out.final_info["termination_reason"][ended] if out.final_info is not None else np.zeros(0, int)
        counts["lane_steps"] += LANES
        counts["episodes"] += int(ended.sum())
        counts["integration_failed"] += int((reasons == failed_code).sum())
        # the lanes that ended were reset in this step: their last state is in final_obs / final_info
        observations = [out.obs] if out.final_obs is None else [out.obs, out.final_obs[ended]]
        infos = [info] if out.final_info is None else [info, {k: v[ended] for k, v in out.final_info.items()}]
        values = [out.reward, *observations, *(i[key] for i in infos for key in ("followers", "leader"))]
        counts["non_finite"] += int(sum((~np.isfinite(v)).sum() for v in values))
        outside = [((o < space.low) | (o > space.high)).any(axis=2) for o in observations]
        counts["outside_space"] += int(sum(o.sum() for o in outside))
        counts["max_substeps"] = max(counts["max_substeps"], *(int(i["substeps"].max(initial=0)) for i in infos))
        if k % 500 == 0:
            rss.append(round(_rss_mb(), 1))
    run = {"config": asdict(config), "leader": kind, **counts, "seconds": time.perf_counter() - t0, "rss_mb": rss}
    print(_line(run), flush=True)
    return run


def _line(r: dict) -> str:
    return (f"{json.dumps(r['config'])} {r['leader']:9s} {r['lane_steps']:>11,} lane-steps  {r['episodes']:>7,} "
            f"episodes  failed {r['integration_failed']}  non-finite {r['non_finite']}  outside {r['outside_space']}"
            f"  max substeps {r['max_substeps']:,}  RSS {min(r['rss_mb'])}-{max(r['rss_mb'])} MB  {r['seconds']:.0f} s")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=float, default=1e6, help="lane-steps in all (1e8 for the documented soak)")
    p.add_argument("--workers", type=int, default=1, help="processes (one per core)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--record", default=None, help="write the report as a record here")
    p.add_argument("--leaders", nargs="+", default=list(LEADERS), choices=LEADERS + CHASERS)
    p.add_argument("--n-leaders", type=int, nargs="+", default=None, help="only these configurations' leader counts")
    p.add_argument("--max-substeps", type=float, default=None, help="the integrator's budget (default its own)")
    args = p.parse_args(argv)
    configs = [c for c in CONFIGS if args.n_leaders is None or c.n_leaders in args.n_leaders]
    shares = list(itertools.product(configs, args.leaders))
    command = "python tools/soak.py " + " ".join(sys.argv[1:] if argv is None else argv)
    started = None
    if args.record:  # the code that ran is the one at the start
        from benchmarks.records import provenance

        started = provenance(command.strip())
    per_share = int(args.steps) // len(shares)
    t0 = time.perf_counter()
    budget = None if args.max_substeps is None else int(args.max_substeps)
    jobs = [(config, kind, per_share, args.seed + i, budget) for i, (config, kind) in enumerate(shares)]
    if args.workers > 1:
        from baselines.worker_pool import process_pool

        with process_pool(args.workers, "fork") as pool:
            runs = list(pool.map(run_share, *zip(*jobs)))
    else:
        runs = [run_share(*job) for job in jobs]
    total = {key: sum(r[key] for r in runs) for key in ("lane_steps", "episodes", "integration_failed",
                                                          "non_finite", "outside_space")}
    total["max_substeps"] = max(r["max_substeps"] for r in runs)
    report = {"steps_requested": int(args.steps), "workers": args.workers, "seed": args.seed, "lanes": LANES,
              "wall_s": time.perf_counter() - t0, "total": total, "runs": runs}
    print(json.dumps({**total, "wall_s": round(report["wall_s"], 1)}))
    if args.record:
        from benchmarks.records import write_record

        write_record(args.record, {**started, **report})
    bad = total["integration_failed"] + total["non_finite"] + total["outside_space"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
