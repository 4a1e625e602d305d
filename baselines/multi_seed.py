"""A learned leader over several training seeds, aggregated as the field reports RL results.

``python -m baselines.multi_seed --model ppo_case1 [--seeds 0 1 2 3 4] [--parallel 2]``

For the model's recipe (:data:`MODELS`), each seed is trained with ``confine train`` into
``<out>/seed_<S>``, or resumed from its last checkpoint there, so a stopped run loses nothing and
a finished one is not trained again. Each seed's model is the one the recipe's own selection rule
picked (``best/best_model.zip``: the best checkpoint on selection episodes that evaluation never
draws). Every seed's model and the paper's open loop are then evaluated on the same held-out
protocol (:data:`baselines.benchmark.PROTOCOL`, the benchmark's):

* success over the whole Case 1 horizon on 200 episodes from the paper's 0.125 ball (env seeds
  10000..10199, those of ``confine evaluate``);
* r50, the ball radius at which half of 1000 draws stay confined (draw seed 2,000,000), from a
  sweep over :data:`baselines.benchmark.RADII`.

The aggregates come from ``rliable`` (Agarwal et al., NeurIPS 2021): the interquartile mean (IQM)
and the mean over seeds with stratified-bootstrap 95% intervals, and the probability that a
seed's model beats the open loop. A performance-profile figure goes beside the record. The record
(``--record``, JSON) holds the command, the commit, the date, the processor, every seed's numbers
and the aggregates; ``tools/render_records.py`` renders the docs' tables from it.

The shipped model is chosen by a rule fixed before these runs: it stays the shipped file (seed
0's selected checkpoint, trained before), whose own numbers stand beside the aggregate.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from baselines.benchmark import PROTOCOL, score
from benchmarks.records import provenance, write_record

ROOT = Path(__file__).resolve().parents[1]
BOOTSTRAP_SEED = 0  # the bootstrap's draws: fixed, so that a record's intervals can be recomputed exactly


@dataclass(frozen=True)
class ModelRecipe:
    """How ``confine train`` builds one shipped model: its arguments, the shipped file, its baseline."""

    name: str
    train_args: tuple[str, ...]
    shipped: str
    baseline: str = "open_loop:cw"


MODELS = {
    "ppo_case1": ModelRecipe("ppo_case1", (), "baselines/models/ppo_case1.zip"),
    "ppo_generalist": ModelRecipe("ppo_generalist", ("--recipe", "generalist"), "baselines/models/ppo_generalist.zip"),
}


def run_dir(out: str, seed: int) -> str:
    return os.path.join(out, f"seed_{seed}")


def train_seed(model: ModelRecipe, out: str, seed: int) -> dict:
    """Train (or resume, or find finished) one seed; returns its wall time and selected model."""
    path = run_dir(out, seed)
    if os.path.exists(os.path.join(path, "config.yml")):
        cmd = ["confine", "train", "--resume", path, "--no-progress"]
    else:
        cmd = ["confine", "train", *model.train_args, "--seed", str(seed), "--run-dir", path, "--no-progress"]
    os.makedirs(path, exist_ok=True)
    t0 = time.perf_counter()
    with open(os.path.join(path, "multi_seed.log"), "a") as log:
        subprocess.run(cmd, check=True, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
    selected = os.path.join(path, "best", "best_model.zip")
    if not os.path.exists(selected):
        raise RuntimeError(f"{path}: training finished without a selected model (best/best_model.zip)")
    return {"seed": seed, "command": " ".join(cmd), "wall_s": time.perf_counter() - t0, "model": selected}


def _score(scored: dict, metric: str) -> float:
    """A run's number for ``metric``. An r50 that the sweep never reached (under half confined from
    the smallest radius on) counts as 0, a lower bound; one beyond the largest radius is an error,
    since no number would be honest there."""
    value = scored[metric]
    if value is not None:
        return float(value)
    fractions = scored.get("roa_fractions") or [0.0]
    if fractions[-1] >= 0.5:
        raise ValueError(f"{scored.get('spec', 'a run')}: confines half the draws at the largest radius; widen RADII")
    return 0.0


def aggregate(per_seed: list[dict], baseline: dict, figure: str | None = None) -> dict:
    """rliable's IQM and mean with stratified-bootstrap 95% intervals, and the probability of
    improvement over ``baseline``, for each metric (one task each: rliable's median is the median
    over tasks of the mean over runs, so with one task it is the mean, reported as such)."""
    from rliable import library as rly
    from rliable import metrics

    out = {}
    for metric in ("success", "r50"):
        scores = np.array([[_score(s, metric)] for s in per_seed])  # (runs, tasks)
        point, interval = rly.get_interval_estimates(
            {"learned": scores}, lambda x: np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)]),
            reps=20_000, random_state=np.random.RandomState(BOOTSTRAP_SEED))
        base = np.array([[_score(baseline, metric)]])
        poi_point, poi_interval = rly.get_interval_estimates(
            {"learned_vs_base": (scores, base)}, metrics.probability_of_improvement, reps=2_000,
            random_state=np.random.RandomState(BOOTSTRAP_SEED))
        out[metric] = {"iqm": float(point["learned"][0]), "iqm_ci": [float(v) for v in interval["learned"][:, 0]],
                       "mean": float(point["learned"][1]),
                       "mean_ci": [float(v) for v in interval["learned"][:, 1]],
                       "probability_of_improvement": float(poi_point["learned_vs_base"]),
                       "probability_of_improvement_ci": [float(v) for v in np.ravel(poi_interval["learned_vs_base"])],
                       "baseline": baseline[metric]}
    if figure:
        _profile(per_seed, baseline, figure)
    return out


def _profile(per_seed: list[dict], baseline: dict, path: str) -> None:
    """rliable's performance profile of the held-out success: the fraction of seeds above each level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library as rly
    from rliable import plot_utils

    taus = np.linspace(0.0, 1.0, 101)
    scores = {"learned (seeds)": np.array([[s["success"]] for s in per_seed]),
              "open loop": np.array([[baseline["success"]]])}
    profiles, cis = rly.create_performance_profile(scores, taus, reps=2_000)
    from matplotlib.lines import Line2D

    colors = dict(zip(scores, ("tab:blue", "tab:orange")))
    fig, ax = plt.subplots(figsize=(5, 3.5))
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=cis, colors=colors, ax=ax,
                                         xlabel=r"held-out success $\tau$", ylabel=r"fraction of runs > $\tau$")
    ax.legend(handles=[Line2D([], [], color=c, label=name) for name, c in colors.items()], fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", required=True, choices=sorted(MODELS))
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--parallel", type=int, default=2, help="trainings side by side (2 on 2 cores)")
    p.add_argument("--out", default=None, help="run folders (default results/seeds/<model>)")
    p.add_argument("--record", default=None, help="the record (default results/records/seeds_<model>.json)")
    p.add_argument("--aggregate-only", action="store_true",
                   help="recompute the aggregates and the figure of an existing record from its per-seed numbers")
    p.add_argument("--figure", default=None,
                   help="the performance profile (default docs/images/seeds_<model>_profile.png)")
    args = p.parse_args(argv)
    model = MODELS[args.model]
    out = args.out or os.path.join("results", "seeds", model.name)
    record_path = args.record or os.path.join("results", "records", f"seeds_{model.name}.json")
    figure = args.figure or os.path.join("docs", "images", f"seeds_{model.name}_profile.png")
    command = "python -m baselines.multi_seed " + " ".join(argv)
    started = provenance(command)  # the code that ran is the one at the start
    if args.aggregate_only:
        with open(record_path) as f:
            record = json.load(f)
        record["aggregate"] = aggregate(record["per_seed"], record["baseline"], figure)
        record["aggregate_provenance"] = started
        write_record(record_path, record)
        print(f"re-aggregated {record_path}; wrote {figure}")
        return 0
    with ThreadPoolExecutor(max_workers=max(1, args.parallel)) as pool:
        trained = list(pool.map(lambda s: train_seed(model, out, s), args.seeds))
    for t in trained:
        print(f"seed {t['seed']}: {t['model']} ({t['wall_s']:.0f} s)", flush=True)
    per_seed = [{**score(t["model"]), "seed": t["seed"], "train_wall_s": t["wall_s"]} for t in trained]
    baseline = score(model.baseline)
    shipped = score(model.shipped)
    os.makedirs(os.path.dirname(record_path) or ".", exist_ok=True)
    protocol = PROTOCOL.__dict__ | {"radii": list(PROTOCOL.radii)}
    record = {**started, "model": model.name, "protocol": protocol,
              "seeds": args.seeds, "per_seed": per_seed, "baseline": baseline, "shipped": shipped,
              "aggregate": aggregate(per_seed, baseline, figure)}
    write_record(record_path, record)
    print(json.dumps(record["aggregate"], indent=1))
    print(f"wrote {record_path} and {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
