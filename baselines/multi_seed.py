"""A learned leader over several training seeds, aggregated as the field reports RL results.

``python -m baselines.multi_seed --model ppo_case1 [--seeds 0 1 2 3 4] [--parallel 2]``

For a shipped model's recipe (:data:`MODELS`, :mod:`baselines.recipe`), each seed runs ``confine
train --recipe MODEL --seed S`` into ``<out>/seed_<S>``, which resumes a stopped run and finds a
finished one, so a stop loses nothing. Each seed's model is the one its recipe builds
(``<out>/seed_<S>/model.zip``: its own selection rule, on episodes that evaluation never draws).
Every seed's model and the open loop with as many leaders are then evaluated on the same held-out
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

The shipped model is chosen by a rule fixed before these runs: it is the recipe's seed 0 (the
shipped file, trained before), whose own numbers stand beside the aggregate.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from baselines.benchmark import PROTOCOL, score
from baselines.recipe_schema import MODELS as MODELS_DIR
from baselines.recipe_schema import load_recipe
from baselines.worker_pool import process_pool
from benchmarks.records import provenance, write_record

ROOT = Path(__file__).resolve().parents[1]
BOOTSTRAP_SEED = 0  # the bootstrap's draws: fixed, so that a record's intervals can be recomputed exactly


MODELS = ("ppo_case1", "ppo_generalist", "ppo_m2", "ppo_m3", "ppo_distilled", "es_scratch")  # recipes of shipped models
BASELINE = "open_loop:cw"  # with the model's number of leaders: the paper's leader, or the phased open loop


def run_dir(out: str, seed: int) -> str:
    return os.path.join(out, f"seed_{seed}")


def train_seed(model: str, out: str, seed: int) -> dict:
    """Run (or resume, or find finished) the recipe ``model`` for one seed; returns its training
    wall time and its model."""
    path = run_dir(out, seed)
    cmd = ["confine", "train", "--recipe", model, "--seed", str(seed), "--run-dir", path, "--no-progress"]
    os.makedirs(path, exist_ok=True)
    log_path = os.path.join(path, "multi_seed.log")
    with open(log_path, "a") as log:
        code = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT).returncode
    if code != 0:  # the child's own words, not only its exit status
        with open(log_path) as f:
            tail = "".join(f.readlines()[-5:])
        raise RuntimeError(f"seed {seed}: {' '.join(cmd)} exited with {code}; the end of {log_path}:\n{tail}")
    # from the stages' logs, not this command's clock: a run found finished took no time here
    return {"seed": seed, "command": " ".join(cmd), "wall_s": recipe_wall_s(model, path),
            "model": os.path.join(path, "model.zip")}


def recipe_wall_s(recipe: str, folder: str) -> float | None:
    """The seconds a recipe's run trained, from its stages' own logs: training (TensorBoard),
    evolution and distillation (their iterations' times), summed over every start or resume, and
    through the recipes it runs as stages; a checkpoint selection is not counted. ``None`` when a
    stage's log is missing (a run kept as its model and card only)."""
    walls = []
    for stage in load_recipe(recipe).stages:
        stage_folder = os.path.join(folder, stage.name)
        if stage.kind == "train":
            walls.append(training_wall_s(stage_folder))
        elif stage.kind == "evolve":
            walls.append(search_wall_s(stage_folder))
        elif stage.kind == "distill":
            walls.append(distill_wall_s(stage_folder))
        elif stage.kind == "recipe":
            walls.append(recipe_wall_s(stage.options, stage_folder))
    return None if None in walls or not walls else sum(walls)


def cores_per_run(recipe: str) -> int:
    """The cores one run of ``recipe`` keeps busy at once: a distillation's worker processes or its
    fit's torch threads (the distillation defaults where a stage leaves them out), through the
    recipes it runs as stages; 1 for PPO and evolution, which run in one process."""
    from baselines import distill

    defaults = load_recipe(distill.DEFAULTS_RECIPE).stage("distill").options
    cores = 1
    for stage in load_recipe(recipe).stages:
        if stage.kind == "distill":
            options = {**defaults, **stage.options}
            cores = max(cores, int(options["workers"]), int(options["fit_threads"]))
        elif stage.kind == "recipe":
            cores = max(cores, cores_per_run(stage.options))
    return cores


def trainings_side_by_side(recipe: str, cores: int) -> int:
    """How many seeds of ``recipe`` train at once on ``cores`` cores: as many as fit. Runs that
    together ask for more cores than there are slow each other down far more than in proportion
    (torch's fit threads wait on each other; the research log has the numbers), so a run that
    fills the cores runs alone."""
    return max(1, cores // cores_per_run(recipe))


def n_leaders(model: str) -> int:
    """The leaders of the shipped model's card."""
    from agents.sb3 import model_env_kwargs

    return int(model_env_kwargs(str(MODELS_DIR / f"{load_recipe(model).shipped}.zip")).get("n_leaders", 1))


def training_wall_s(run_dir: str) -> float | None:
    """The seconds a run trained, from its TensorBoard events (first to last, summed over the
    event files, one per start or resume), so that a finished run found again keeps its training
    time; ``None`` without events."""
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

    total = 0.0
    files = sorted(Path(run_dir, "tb").rglob("events.out.tfevents.*"))
    for path in files:
        times = [event.wall_time for event in EventFileLoader(str(path)).Load()]
        if times:
            total += max(times) - min(times)
    return total if files else None


def search_wall_s(run_dir: str) -> float | None:
    """The seconds an evolution search ran, summed over its generations' log lines (so over every
    start or resume); ``None`` without a log."""
    from baselines.atomic import read_jsonl

    log = Path(run_dir, "log.jsonl")
    return sum(row["wall_s"] for row in read_jsonl(log)) if log.exists() else None


def distill_wall_s(run_dir: str) -> float | None:
    """The seconds a distillation's iterations took (collection, fit and selection), summed over its
    log; ``None`` without a log."""
    from baselines.atomic import read_jsonl

    log = Path(run_dir, "log.jsonl")
    if not log.exists():
        return None
    return sum(row["collect_s"] + row["fit_s"] + row["select_s"] for row in read_jsonl(log))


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
    p.add_argument("--model", required=True, choices=MODELS, help="a shipped model's recipe")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--parallel", type=int, default=2,
                   help="cores: trainings side by side (as many as fit in them), then scorings")
    p.add_argument("--out", default=None, help="run folders (default results/seeds/<model>)")
    p.add_argument("--record", default=None, help="the record (default results/records/seeds_<model>.json)")
    p.add_argument("--aggregate-only", action="store_true",
                   help="recompute the aggregates and the figure of an existing record from its per-seed numbers")
    p.add_argument("--figure", default=None,
                   help="the performance profile (default docs/images/seeds_<model>_profile.png)")
    args = p.parse_args(argv)
    model = args.model
    out = args.out or os.path.join("results", "seeds", model)
    record_path = args.record or os.path.join("results", "records", f"seeds_{model}.json")
    figure = args.figure or os.path.join("docs", "images", f"seeds_{model}_profile.png")
    command = "python -m baselines.multi_seed " + " ".join(argv)
    started = provenance(command)  # the code that ran is the one at the start
    if args.aggregate_only:
        with open(record_path) as f:
            record = json.load(f)
        for run in record["per_seed"]:
            wall = recipe_wall_s(model, run_dir(out, run["seed"]))
            if wall is not None:
                run["train_wall_s"] = wall
        record["aggregate"] = aggregate(record["per_seed"], record["baseline"], figure)
        record["aggregate_provenance"] = started
        write_record(record_path, record)
        print(f"re-aggregated {record_path}; wrote {figure}")
        return 0
    side_by_side = trainings_side_by_side(model, max(1, args.parallel))
    if side_by_side < args.parallel:
        print(f"{model}: one run keeps {cores_per_run(model)} cores busy, so {side_by_side} seed(s) train at once",
              flush=True)
    with ThreadPoolExecutor(max_workers=side_by_side) as pool:
        trained = list(pool.map(lambda s: train_seed(model, out, s), args.seeds))
    for t in trained:
        wall = "its stages' logs are not in its folder" if t["wall_s"] is None else f"{t['wall_s']:.0f} s"
        print(f"seed {t['seed']}: {t['model']} ({wall})", flush=True)
    m = n_leaders(model)
    specs = [t["model"] for t in trained] + [BASELINE, str(MODELS_DIR / f"{load_recipe(model).shipped}.zip")]
    with process_pool(max(1, args.parallel)) as pool:  # spawned: no forked torch or numba state
        scored = list(pool.map(score, specs, [m] * len(specs)))
    per_seed = [{**s, "seed": t["seed"], "train_wall_s": t["wall_s"]} for s, t in zip(scored, trained)]
    baseline, shipped = scored[-2:]
    os.makedirs(os.path.dirname(record_path) or ".", exist_ok=True)
    protocol = PROTOCOL.__dict__ | {"radii": list(PROTOCOL.radii)}
    record = {**started, "model": model, "n_leaders": m, "protocol": protocol,
              "seeds": args.seeds, "per_seed": per_seed, "baseline": baseline, "shipped": shipped,
              "aggregate": aggregate(per_seed, baseline, figure)}
    write_record(record_path, record)
    print(json.dumps(record["aggregate"], indent=1))
    print(f"wrote {record_path} and {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
