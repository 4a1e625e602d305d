"""The generalisation suite: ``confine evaluate --suite generalization [POLICY ...]``.

A fixed list of held-out variants of Case 1 (:data:`SUITE`), each played by the paper's open
loop of the same scenario (clockwise, omega = 10) and by every given policy, on the same
episodes: env seeds ``seed .. seed + episodes - 1`` (default 10000 .. 10199, which no training
run or model selection draws; see ``docs/learned-leaders.md``), over the full horizon, with the
Definition as the success criterion and a Wilson 95% interval.

A policy whose observation does not fit a variant (a plain-encoded model trained on N = 3, on a
variant with another N) is reported as not applicable rather than run. Each finished (variant,
policy) pair is appended to ``results.jsonl`` at once, so an interrupted suite resumes where it
stopped; a recorded pair counts only for the same episodes, env seeds and model files (their
SHA-256), so a rerun with another seed or a model trained again plays it anew. ``table.md`` and
``suite.png`` are written from all recorded pairs.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field

from baselines.atomic import append_jsonl, read_jsonl, write_text_atomically
from confine_env.core.trajectories import Line, Waypoints

__all__ = ["Variant", "SUITE", "SuiteRow", "run_suite", "format_suite_table", "plot_suite", "policy_digest"]

_CASE1_T = 40.0 * math.pi
_LINE = Line((2.0, 0.0), (2.0 + 4.0 * math.pi, 0.0))  # as long as Case 1's circle, from its start
# a spline through fixed waypoints, about as long as Case 1's circle (4 pi), with turns both ways
_SPLINE = Waypoints(points=((2.0, 0.0), (3.5, 2.0), (2.5, 4.5), (0.5, 4.0), (-0.5, 5.5), (-2.5, 4.0)))


@dataclass(frozen=True)
class Variant:
    """One held-out scenario: Case 1 with ``overrides`` (keywords of ``make_scenario``)."""

    name: str
    description: str
    overrides: dict = field(default_factory=dict)


SUITE: tuple[Variant, ...] = (
    Variant("case1", "Case 1 as in the paper (N = 3, r = 0.125)"),
    Variant("speed_x2", "target twice as fast (T = 20 pi)", {"T": _CASE1_T / 2}),
    Variant("speed_x4", "target four times as fast (T = 10 pi)", {"T": _CASE1_T / 4}),
    Variant("line", "straight line at Case 1's speed, 4 pi long", {"trajectory": _LINE}),
    Variant("spline", "C2 spline through six waypoints, about Case 1's length", {"trajectory": _SPLINE}),
    Variant("A_x0.5", "repulsion gain A halved", {"A": 0.5}),
    Variant("A_x2", "repulsion gain A doubled", {"A": 2.0}),
    Variant("k_x0.5", "damping k halved", {"k": 0.025}),
    Variant("k_x2", "damping k doubled", {"k": 0.1}),
    Variant("alpha_8", "repulsion exponent alpha = 8", {"alpha": 8.0}),
    Variant("alpha_12", "repulsion exponent alpha = 12", {"alpha": 12.0}),
    Variant("N1", "one follower", {"n_followers": 1}),
    Variant("N5", "five followers", {"n_followers": 5}),
    Variant("N10", "ten followers", {"n_followers": 10}),
    Variant("N10_r0.1", "ten followers from the 0.1 ball", {"n_followers": 10, "init_radius": 0.1}),
    Variant("ball_0.2", "followers from the 0.2 ball", {"init_radius": 0.2}),
)
OPEN_LOOP = "open_loop:cw"


@dataclass
class SuiteRow:
    variant: str
    policy: str
    episodes: int
    success_rate: float | None  # None: the policy's observation does not fit the variant
    success_ci_low: float | None = None
    success_ci_high: float | None = None
    seed: int | None = None  # the first env seed of the episodes
    digest: str | None = None  # the policy's files (:func:`policy_digest`); None for the open loop


def _fits(policy, scenario) -> bool:
    """Whether ``policy`` (a loaded spec) can read ``scenario``'s observation."""
    from confine_env.core.engine import BatchEngine
    from confine_env.core.policy import observation_options

    space = getattr(getattr(getattr(policy, "model", None), "observation_space", None), "shape", None)
    if space is None:  # the open loop, a planner, ...: any observation
        return True
    return tuple(space) == BatchEngine(scenario, 1, **observation_options(policy)).observation_space().shape


def _label(spec: str) -> str:
    """A spec as the table shows it: an absolute path below the working directory made relative."""
    if os.path.isabs(spec) and not os.path.relpath(spec).startswith(".."):
        return os.path.relpath(spec)
    return spec


def policy_digest(spec: str) -> str | None:
    """The SHA-256 of the files a policy spec names (a model and its card, also inside ``plan:``),
    ``None`` when it names none (the open loop)."""
    import hashlib
    import re

    digest, found = hashlib.sha256(), False
    for part in re.split(r"[:,]", spec):
        for path in (part, os.path.splitext(part)[0] + ".config.yml"):
            if part and os.path.isfile(path):
                with open(path, "rb") as f:
                    digest.update(f.read())
                found = True
    return digest.hexdigest() if found else None


def _run_one(variant: Variant, spec: str, episodes: int, seed: int) -> SuiteRow:
    from agents.loading import load_policy, policy_env_kwargs
    from baselines.rollouts import run_episodes
    from confine_env.analysis.stats import wilson_interval
    from confine_env.core.scenarios import make_scenario

    kwargs = {**policy_env_kwargs(spec), **variant.overrides}  # the variant's scenario wins
    label = _label(spec)
    scenario = make_scenario(**kwargs)
    if not _fits(load_policy(spec, scenario), scenario):
        return SuiteRow(variant.name, label, 0, None, seed=seed, digest=policy_digest(spec))
    per, _, _ = run_episodes(spec, kwargs, episodes, seed)
    wins = int(per["success"].sum())
    lo, hi = wilson_interval(wins, episodes)
    return SuiteRow(variant.name, label, episodes, wins / episodes, lo, hi, seed, policy_digest(spec))


def run_suite(policies: list[str], episodes: int = 200, seed: int = 10_000, out: str = "results/generalization",
              variants: list[str] | None = None, progress: bool = True) -> list[SuiteRow]:
    """Play every variant (or those named in ``variants``) with the open loop and ``policies``."""
    chosen = [v for v in SUITE if variants is None or v.name in variants]
    unknown = set(variants or ()) - {v.name for v in SUITE}
    if unknown:
        raise ValueError(f"unknown suite variants {sorted(unknown)}; known: {[v.name for v in SUITE]}")
    os.makedirs(out, exist_ok=True)
    record = os.path.join(out, "results.jsonl")
    done = {}
    if os.path.exists(record):
        for line in read_jsonl(record):
            r = SuiteRow(**line)
            if r.episodes in (0, episodes) and r.seed == seed:
                done[(r.variant, r.policy, r.digest)] = r
    specs = [OPEN_LOOP, *policies]
    digests = {spec: policy_digest(spec) for spec in specs}  # once per spec, not per variant
    rows = []
    for v in chosen:
        for spec in specs:
            label = _label(spec)
            row = done.get((v.name, label, digests[spec]))
            if row is None:
                row = _run_one(v, spec, episodes, seed)
                append_jsonl(record, asdict(row))  # at once: an interrupted suite keeps every finished pair
            if progress:
                rate = "n/a" if row.success_rate is None else f"{row.success_rate:.3f}"
                print(f"{v.name:<10} {label:<28} {rate}", flush=True)
            rows.append(row)
    write_text_atomically(os.path.join(out, "table.md"), format_suite_table(rows) + "\n")
    plot_suite(rows, os.path.join(out, "suite.png"))
    return rows


def format_suite_table(rows: list[SuiteRow]) -> str:
    """One line per variant, one column per policy: success [95% CI]."""
    policies = list(dict.fromkeys(r.policy for r in rows))
    by = {(r.variant, r.policy): r for r in rows}
    described = {v.name: v.description for v in SUITE}
    lines = ["| variant | " + " | ".join(policies) + " |", "|---|" + "---|" * len(policies)]
    for name in dict.fromkeys(r.variant for r in rows):
        cells = []
        for p in policies:
            r = by.get((name, p))
            cells.append("n/a" if r is None or r.success_rate is None else
                         f"{r.success_rate:.3f} [{r.success_ci_low:.3f}, {r.success_ci_high:.3f}]")
        lines.append(f"| {name}: {described.get(name, '')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_suite(rows: list[SuiteRow], path: str) -> None:
    """Grouped bars: success per variant and policy, with the 95% interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    variants = list(dict.fromkeys(r.variant for r in rows))
    policies = list(dict.fromkeys(r.policy for r in rows))
    by = {(r.variant, r.policy): r for r in rows}
    width = 0.8 / len(policies)
    fig, ax = plt.subplots(figsize=(max(8, 0.7 * len(variants)), 4))
    x = np.arange(len(variants))
    for k, p in enumerate(policies):
        vals = [by.get((v, p)) for v in variants]
        ok = [r is not None and r.success_rate is not None for r in vals]
        rate = np.array([r.success_rate if o else np.nan for r, o in zip(vals, ok)])
        lo = np.array([r.success_rate - r.success_ci_low if o else 0 for r, o in zip(vals, ok)])
        hi = np.array([r.success_ci_high - r.success_rate if o else 0 for r, o in zip(vals, ok)])
        yerr = np.maximum(0.0, [lo, hi])  # the interval's ends round to a hair past the rate at 0 and 1
        ax.bar(x + (k - (len(policies) - 1) / 2) * width, rate, width, yerr=yerr, capsize=2, label=p)
    ax.axhline(0.85, color="k", lw=0.8, ls="--")
    ax.set_xticks(x, variants, rotation=45, ha="right")
    ax.set_ylabel("confined over the horizon")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
