"""The benchmark protocol: ``confine benchmark SPEC [SPEC ...]`` plays policies on every task and
prints one scorecard row each.

Tasks (:data:`TASKS`) are Case 1 of the paper with one, two and three leaders, and Case 2. On
each a policy is scored on the held-out protocol of :data:`PROTOCOL` (the one every headline
table uses):

* **success**: the share of 200 episodes from the scenario's ball (the paper's: 0.125 in Case 1,
  0.5 in Case 2; env seeds 10000..10199, those of ``confine evaluate``) in which the Definition
  of R-confinement holds over the whole horizon, with its Wilson 95% interval;
* **r50** (Case 1): the radius of the ball of initial states from which half of 1000 draws
  (seed 2,000,000) stay confined, interpolated on the sweep over :data:`RADII`; 0 where even
  the smallest radius confines fewer than half (a lower bound), ``None`` beyond the largest.
  Case 2 has none: its episodes are four times as long (T = 80 pi at dt = 0.01).

A policy plays the tasks it can act in: the open loop all of them (M phased copies with several
leaders), an SB3 model those with the leaders its card names (its ``n_leaders``). ``--record PATH`` writes
the record (:mod:`benchmarks.records`) from which the leaderboard on the docs' Benchmark page
is rendered. Any object with SB3's ``predict`` can be scored from Python with
:func:`score_policy`.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from dataclasses import asdict, dataclass

from benchmarks.records import provenance, write_record

__all__ = ["PROTOCOL", "RADII", "TASKS", "Protocol", "Task", "score", "score_policy", "scorecard", "main"]

RADII = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6, 0.7, 0.8)
MODELS = os.path.join(os.path.dirname(__file__), "models")


@dataclass(frozen=True)
class Protocol:
    """The held-out evaluation every leader, seed and baseline is scored on."""

    episodes: int = 200
    episode_seed: int = 10_000
    roa_samples: int = 1000
    roa_seed: int = 2_000_000
    radii: tuple[float, ...] = RADII


@dataclass(frozen=True)
class Task:
    """One task of the benchmark: a scenario and its number of leaders."""

    name: str
    label: str
    scenario: str
    n_leaders: int
    r50: bool = True  # whether the task's score includes the region of attraction


PROTOCOL = Protocol()
TASKS = (Task("case1", "Case 1", "case1", 1), Task("case1_m2", "Case 1, 2 leaders", "case1", 2),
         Task("case1_m3", "Case 1, 3 leaders", "case1", 3), Task("case2", "Case 2", "case2", 1, r50=False))
DEFAULT_SPECS = ("open_loop:cw", *(os.path.join(MODELS, f"{name}.zip") for name in
                                   ("ppo_case1", "ppo_generalist", "ppo_distilled", "es_scratch", "ppo_m2", "ppo_m3")))


def score_policy(policy, scenario, protocol: Protocol = PROTOCOL, roa: bool = True) -> dict:
    """Success and (with ``roa``) r50 of ``policy`` (anything with SB3's ``predict``) on ``scenario``."""
    from baselines.evaluate import _metrics
    from baselines.rollouts import run_episodes
    from confine_env.analysis.roa import r50, sweep

    per, _, _ = run_episodes(policy, {"scenario": scenario}, protocol.episodes, protocol.episode_seed)
    row = _metrics("", per, protocol.episodes)
    scored = {"success": row.success_rate, "success_ci": [row.success_ci_low, row.success_ci_high]}
    if not roa:
        return scored
    fractions = [r.fraction for r in sweep(scenario, policy, protocol.radii, protocol.roa_samples, protocol.roa_seed)]
    return {**scored, "r50": r50(protocol.radii, fractions), "roa_fractions": fractions}


def score(spec: str, n_leaders: int = 1, protocol: Protocol = PROTOCOL, scenario: str = "case1",
          roa: bool = True) -> dict:
    """:func:`score_policy` for a policy spec (:mod:`agents.spec`) on ``scenario`` with
    ``n_leaders`` leaders, in the env options the spec's model was trained with."""
    from agents.loading import load_policy, policy_env_kwargs
    from agents.spec import parse_policy_spec
    from confine_env.core.scenarios import make_scenario

    parsed = parse_policy_spec(spec).with_defaults(direction=-1, omega=None)
    options = {**policy_env_kwargs(parsed), "n_leaders": n_leaders}
    built = make_scenario(scenario, **options)
    return {"spec": spec, **score_policy(load_policy(parsed, built), built, protocol, roa)}


def tasks_for(spec: str) -> list[Task]:
    """The tasks a spec can act in: with a model in it (``plan:MODEL`` too), those with the leaders
    on the model's card; every task otherwise."""
    from agents.loading import policy_env_kwargs
    from agents.spec import parse_policy_spec

    parsed = parse_policy_spec(spec)
    node = parsed
    while node.kind != "model" and node.base is not None:
        node = node.base
    if node.kind != "model":
        return list(TASKS)
    m = int(policy_env_kwargs(parsed).get("n_leaders", 1))
    return [task for task in TASKS if task.n_leaders == m]


def scorecard(spec: str, protocol: Protocol = PROTOCOL) -> dict:
    """One row: the spec's label and its numbers on every task it acts in."""
    from agents.spec import parse_policy_spec

    return {"spec": spec, "label": parse_policy_spec(spec).label,
            "tasks": {task.name: score(spec, task.n_leaders, protocol, task.scenario, task.r50)
                      for task in tasks_for(spec)}}


def format_scorecard(rows: list[dict]) -> str:
    """The scorecard as a markdown table: success (95% CI) and r50 per task, n/a where not played."""
    head = ["leader"] + [f"{t.label}: {m}" for t in TASKS for m in ("success (95% CI)", "r50")[: 1 + t.r50]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        cells = [f"`{row['label']}`"]
        for task in TASKS:
            s = row["tasks"].get(task.name)
            success = "n/a" if s is None else f"{s['success']:.3f} [{s['success_ci'][0]:.3f}, {s['success_ci'][1]:.3f}]"
            cells.append(success)
            if task.r50:
                cells.append("n/a" if s is None or s["r50"] is None else f"{s['r50']:.3f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="confine benchmark", description=__doc__.splitlines()[0])
    p.add_argument("specs", nargs="*", help="policy specs (default: the open loop and every shipped model)")
    p.add_argument("--record", default=None, metavar="PATH",
                   help="write the record (results/records/leaderboard.json renders the docs' leaderboard)")
    p.add_argument("--update", action="store_true",
                   help="score only the given specs and replace or add their rows in the record at --record; "
                        "the other rows keep theirs, and the record says which run gave which row")
    p.add_argument("--quick", action="store_true",
                   help="a smoke run: 8 episodes and 32 draws at radii 0.1 and 0.3 (not the protocol)")
    args = p.parse_args(argv)
    if args.update and not (args.record and args.specs):
        p.error("--update needs --record PATH and the specs to score")
    protocol = Protocol(episodes=8, roa_samples=32, radii=(0.1, 0.3)) if args.quick else PROTOCOL
    if args.update:
        _recorded_on(args.record, protocol)  # before the scoring, which may take long
    command = "confine benchmark " + shlex.join(sys.argv[1:] if argv is None else argv)
    started = provenance(command.strip())  # the code that ran is the one at the start
    rows = []
    for spec in args.specs or DEFAULT_SPECS:
        rows.append(scorecard(spec, protocol))
        print(format_scorecard(rows[-1:]).splitlines()[-1], flush=True)
    print("\n" + format_scorecard(rows))
    if args.record and args.update:
        _update_record(args.record, rows, started, protocol)
    elif args.record:
        write_record(args.record, {**started, "protocol": asdict(protocol),
                                   "tasks": [asdict(t) for t in TASKS], "rows": rows})
    return 0


def _recorded_on(path: str, protocol: Protocol) -> dict:
    """The record at ``path``, which must have been scored on ``protocol``."""
    import json

    with open(path) as f:
        record = json.load(f)
    if record["protocol"] != json.loads(json.dumps(asdict(protocol))):
        raise ValueError(f"{path} was scored on another protocol ({record['protocol']}); rows of two protocols "
                         "cannot share a leaderboard")
    return record


def _same_spec(spec: str) -> str:
    """A spec as a key: a model file by its real path, so that an absolute and a relative path match."""
    return os.path.realpath(spec) if os.path.exists(spec) else spec


def _update_record(path: str, rows: list[dict], started: dict, protocol: Protocol) -> None:
    """Replace (same spec) or append ``rows`` in the record at ``path``, which must have been
    scored on the same protocol, noting the run that gave them under ``updates``."""
    record = _recorded_on(path, protocol)
    new = {_same_spec(row["spec"]): row for row in rows}
    record["rows"] = [new.pop(_same_spec(row["spec"]), row) for row in record["rows"]] + list(new.values())
    scored = {_same_spec(row["spec"]) for row in rows}
    earlier = [{**u, "specs": [x for x in u["specs"] if _same_spec(x) not in scored]}
               for u in record.get("updates", [])]
    record["updates"] = [u for u in earlier if u["specs"]] + [{**started, "specs": [row["spec"] for row in rows]}]
    write_record(path, record)


if __name__ == "__main__":
    sys.exit(main())
