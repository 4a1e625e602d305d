"""Evaluate leaders on the same seeds: ``confine evaluate`` or ``python -m baselines.evaluate``.

Policies are given as specs (the grammar of :mod:`agents.spec`):

* ``open_loop:cw`` / ``open_loop:ccw`` (the paper's leader, clockwise / counter-clockwise), with
  an optional orbit frequency: ``open_loop:cw:14`` (the env's omega too);
* ``zero`` (standing still), ``random`` or ``random:SEED`` (uniform actions);
* a path to a saved SB3 model; the env options it was trained with are read from the
  ``config.yml`` of its run folder (residual mode, for instance), while the horizon and the
  initial ball are the evaluation's;
* ``plan:BASE``, the planning leader around any of these (``--planner KEY=VALUE`` sets its
  options); a progress bar counts the finished episodes.

Every policy plays the same episodes (env seeds ``seed .. seed + episodes - 1``) over the full
horizon. Metrics per policy: R-confinement success rate over the whole horizon (the
Definition: followers within R and leader keep-out, at every control instant and on every
chord) with a Wilson 95% interval, mean and max tracking error (follower-target distance / R),
keep-out violation time, and return. Output: a markdown table on stdout and in ``table.md``,
``results.json``, ``episodes.png`` (a few episodes side by side, in the target's frame) and
``episode.gif`` (one episode of the last policy). ``--record PATH`` also writes the run's record
(:mod:`benchmarks.records`: the command, the commit and the rows), from which the README's table
is rendered.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from dataclasses import asdict, dataclass

import numpy as np

from agents.loading import policy_env_kwargs
from agents.spec import parse_policy_spec
from baselines.atomic import write_text_atomically
from baselines.rollouts import run_episodes
from benchmarks.records import provenance, write_record
from confine_env.analysis.stats import wilson_interval

SHIPPED_MODEL = os.path.join(os.path.dirname(__file__), "models", "ppo_case1.zip")
GENERALIST_MODEL = os.path.join(os.path.dirname(__file__), "models", "ppo_generalist.zip")
SCRATCH_MODEL = os.path.join(os.path.dirname(__file__), "models", "es_scratch.zip")  # no open-loop base


@dataclass
class Metrics:
    policy: str
    episodes: int
    success_rate: float
    success_ci_low: float
    success_ci_high: float
    mean_tracking_error: float
    max_tracking_error: float
    keepout_violation_time: float
    mean_return: float
    std_return: float


def _metrics(label: str, per: dict, episodes: int) -> Metrics:
    wins = int(per["success"].sum())
    lo, hi = wilson_interval(wins, episodes)
    return Metrics(label, episodes, wins / episodes, lo, hi, float(per["mean_err"].mean()),
                   float(per["max_err"].mean()), float(per["violation"].mean()), float(per["return"].mean()),
                   float(per["return"].std()))


def evaluate(specs: list[str], scenario: str = "case1", episodes: int = 200, seed: int = 10_000,
             init_radius: float | None = None, out: str | None = "results/evaluate", gif: bool = True,
             planner: dict | None = None, **overrides) -> list[Metrics]:
    """Evaluate every policy spec on the same seeds; write the table, JSON and plots to ``out``."""
    rows, recorded = [], []
    if planner and not any(parse_policy_spec(text).kind == "plan" for text in specs):
        raise ValueError(f"planner options {sorted(planner)} given, but no policy spec plans: {list(specs)}")
    n_leaders = int(overrides.get("n_leaders", 1))
    base = {"scenario": scenario, **overrides, **({} if init_radius is None else {"init_radius": init_radius})}
    for text in specs:
        spec = parse_policy_spec(text)
        env_kwargs = {**base, **policy_env_kwargs(spec)}  # e.g. the residual mode a model was trained in
        per, paths, sc = run_episodes(spec, env_kwargs, episodes, seed, record=min(3, episodes), planner=planner)
        rows.append(_metrics(spec.label if n_leaders == 1 else f"{spec.label} (M={n_leaders})", per, episodes))
        recorded.append((spec.label, paths, sc))
    if out:
        os.makedirs(out, exist_ok=True)
        write_record(os.path.join(out, "results.json"), results_json(rows, scenario, episodes, seed, init_radius))
        write_text_atomically(os.path.join(out, "table.md"), format_table(rows) + "\n")
        if recorded:
            plot_episodes(recorded, os.path.join(out, "episodes.png"))
            if gif:
                write_gif(recorded[-1], os.path.join(out, "episode.gif"))
    return rows


def results_json(rows: list[Metrics], scenario: str, episodes: int, seed: int, init_radius: float | None) -> dict:
    """The evaluation's settings and rows, as ``results.json`` and a record hold them."""
    return {"scenario": scenario, "episodes": episodes, "seed": seed, "init_radius": init_radius,
            "results": [asdict(r) for r in rows]}


def format_table(rows: list[Metrics]) -> str:
    lines = ["| policy | success (95% CI) | mean tracking error / R | max tracking error / R | keep-out violation time "
             "| return |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.policy} | {r.success_rate:.3f} [{r.success_ci_low:.3f}, {r.success_ci_high:.3f}] | "
                     f"{r.mean_tracking_error:.3f} | {r.max_tracking_error:.3f} | {r.keepout_violation_time:.3f} | "
                     f"{r.mean_return:.1f} +- {r.std_return:.1f} |")
    return "\n".join(lines)


def plot_episodes(recorded, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_rows, n_cols = len(recorded), max(len(p) for _, p, _ in recorded)
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(3.2 * n_cols, 3.2 * n_rows), squeeze=False)
    for r, (label, paths, sc) in enumerate(recorded):
        R = sc.physics.R
        for c, episode in enumerate(paths):
            ax = axes[r][c]
            fol = np.array([e[0] for e in episode]) / R
            lead = np.array([e[1] for e in episode]).reshape(len(episode), -1, 2) / R  # (steps, M, 2)
            for j in range(lead.shape[1]):
                ax.plot(lead[:, j, 0], lead[:, j, 1], color="C0", lw=0.2, alpha=0.4)
            for i in range(fol.shape[1]):
                ax.plot(fol[:, i, 0], fol[:, i, 1], color="C3", lw=0.6)
            ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, ls="--", color="k", lw=0.8))
            ax.set_xlim(-2.2, 2.2)
            ax.set_ylim(-2.2, 2.2)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if c == 0:
                ax.set_ylabel(label, fontsize=8)
            if r == 0:
                ax.set_title(f"episode {c}", fontsize=8)
    fig.suptitle("followers (red) and leader (blue) relative to the target; dashed: R", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_gif(recorded, path: str, frames: int = 80) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    label, paths, sc = recorded
    episode = paths[0]
    R = sc.physics.R
    fol = np.array([e[0] for e in episode]) / R
    lead = np.array([e[1] for e in episode]).reshape(len(episode), -1, 2) / R  # (steps, M, 2)
    idx = np.linspace(0, len(episode) - 1, min(frames, len(episode))).astype(int)
    fig, ax = plt.subplots(figsize=(3.5, 3.5))
    ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, ls="--", color="k", lw=0.8))
    ax.set_xlim(-2.2, 2.2)
    ax.set_ylim(-2.2, 2.2)
    ax.set_aspect("equal")
    ax.set_title(label, fontsize=8)
    leader_dot, = ax.plot([], [], "o", color="C0")
    follower_dots, = ax.plot([], [], "o", color="C3", ms=4)

    def update(j):
        k = idx[j]
        leader_dot.set_data(lead[k, :, 0], lead[k, :, 1])
        follower_dots.set_data(fol[k, :, 0], fol[k, :, 1])
        return leader_dot, follower_dots

    FuncAnimation(fig, update, frames=len(idx), blit=True).save(path, writer=PillowWriter(fps=15))
    plt.close(fig)


def default_policies() -> list[str]:
    """The paper's leader in both directions, the Case 1 specialist, the generalist and the leader
    learned from scratch."""
    specs = ["open_loop:cw", "open_loop:ccw"]
    return specs + [p for p in (SHIPPED_MODEL, GENERALIST_MODEL, SCRATCH_MODEL) if os.path.exists(p)]


def suite_policies() -> list[str]:
    """The shipped learned leaders the generalisation suite compares by default."""
    return [p for p in (GENERALIST_MODEL, SHIPPED_MODEL) if os.path.exists(p)]


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = parser or argparse.ArgumentParser(prog="confine evaluate", description=__doc__.splitlines()[0])
    p.add_argument("policies", nargs="*",
                   help="policy specs (default: open_loop:cw, open_loop:ccw, ppo_case1, ppo_generalist, es_scratch)")
    p.add_argument("--scenario", default="case1")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=10_000, help="first env seed (held out from training)")
    p.add_argument("--init-radius", type=float, default=None, help="initial 4-ball radius (default: the scenario's)")
    p.add_argument("--out", default="results/evaluate")
    p.add_argument("--no-gif", action="store_true")
    p.add_argument("--n-leaders", type=int, default=1, help="evaluate on multi_leader_v1 with M leaders")
    p.add_argument("--horizon", type=float, default=None)
    p.add_argument("--planner", action="append", metavar="KEY=VALUE",
                   help="option of the plan: policies (agents.planning.PlannerOptions), repeatable")
    p.add_argument("--suite", choices=["generalization"], default=None,
                   help="run the held-out variants of baselines/generalization.py instead (open loop + POLICIES)")
    p.add_argument("--variant", action="append", default=None, help="with --suite: only this variant, repeatable")
    p.add_argument("--record", default=None, metavar="PATH",
                   help="also write the run's record here (results/records/evaluate.json renders the README's "
                        "table; with --suite, results/records/suite_generalization.json the suite's)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    command = "confine evaluate " + shlex.join(sys.argv[1:] if argv is None else argv)
    started = provenance(command.strip()) if args.record else None  # the code that ran is the one at the start
    if args.suite:
        from dataclasses import asdict

        from baselines.generalization import format_suite_table, run_suite

        out = "results/generalization" if args.out == "results/evaluate" else args.out
        rows = run_suite(args.policies or suite_policies(), args.episodes, args.seed, out, args.variant)
        if args.record:
            write_record(args.record, {**started, "suite": args.suite, "episodes": args.episodes, "seed": args.seed,
                                       "rows": [asdict(r) for r in rows]})
        print(f"\n{format_suite_table(rows)}\n\n{args.episodes} episodes per variant and policy, env seeds "
              f"{args.seed}..{args.seed + args.episodes - 1}; results in {out}/")
        return 0
    extra = {"n_leaders": args.n_leaders} if args.n_leaders > 1 else {}
    if args.horizon is not None:
        extra["horizon"] = args.horizon
    specs = args.policies or (default_policies() if args.n_leaders == 1 else ["open_loop:cw"])
    from agents.planning import parse_planner_options

    rows = evaluate(specs, args.scenario, args.episodes, args.seed, args.init_radius, args.out,
                    gif=not args.no_gif, planner=parse_planner_options(args.planner), **extra)
    if args.record:
        write_record(args.record, {**started, "overrides": extra,
                                   **results_json(rows, args.scenario, args.episodes, args.seed, args.init_radius)})
    print(format_table(rows))
    print(f"\n{args.episodes} episodes per policy, env seeds {args.seed}..{args.seed + args.episodes - 1}; "
          f"results in {args.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
