"""The from-scratch methods' learning curves, every seed, in one figure and one record.

``python tools/learning_curves.py [--record results/records/curves_scratch.json] [--figure
docs/images/scratch_learning_curves.png]``

For each method of :data:`METHODS` and each of its seeds' run folders (``results/seeds/<recipe>/
seed_<S>``), the curve of the training episodes' length as a fraction of the training horizon
against the env steps played: PPO's ``rollout/ep_len_mean`` from its TensorBoard events (its
curriculum's episodes), and CMA-ES's population mean of the fraction confined from its
``log.jsonl`` (Case 1's episodes, which end when the followers first leave the ball). The second
panel is the model selection's success of the search's mean (64 full-horizon Case 1 draws from the
0.3 ball), which the search logs; PPO's selection scores a return, not a success, and is left out.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

METHODS = {"ppo_scratch": "PPO, curriculum and shaping", "es_scratch": "CMA-ES"}
POINTS = 200  # per curve in the record: enough for the figure, small enough to keep


def _thinned(xs: list, ys: list) -> tuple[list, list]:
    step = max(1, len(xs) // POINTS)
    keep = list(range(0, len(xs), step))
    if keep[-1] != len(xs) - 1:
        keep.append(len(xs) - 1)
    return [xs[i] for i in keep], [ys[i] for i in keep]


def ppo_curve(run: Path, horizon_steps: int) -> dict:
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader
    from tensorboard.util.tensor_util import make_ndarray

    points = {}
    for path in sorted(run.rglob("events.out.tfevents.*")):
        for event in EventFileLoader(str(path)).Load():
            for v in event.summary.value:
                if v.tag == "rollout/ep_len_mean":
                    value = float(make_ndarray(v.tensor)) if v.HasField("tensor") else v.simple_value
                    points[int(event.step)] = value / horizon_steps
    steps = sorted(points)
    xs, ys = _thinned(steps, [points[s] for s in steps])
    return {"env_steps": xs, "train_fraction": ys}


def es_curve(run: Path) -> dict:
    from baselines.atomic import read_jsonl

    rows = read_jsonl(run / "log.jsonl")
    xs, ys = _thinned([r["env_steps"] for r in rows], [r["mean"] for r in rows])
    selected = [(r["env_steps"], r["selection"]) for r in rows if "selection" in r]
    return {"env_steps": xs, "train_fraction": ys, "selection_env_steps": [s for s, _ in selected],
            "selection_success": [v for _, v in selected]}


def curves() -> dict:
    from baselines.recipe_schema import load_recipe
    from confine_env.core.scenarios import make_scenario

    out = {}
    for name, label in METHODS.items():
        stage = load_recipe(name).stages[0]
        seeds = {}
        for folder in sorted((ROOT / "results" / "seeds" / name).glob("seed_*")):
            run = folder / stage.name
            if stage.kind == "train":
                horizon = stage.options["hyperparams"]["env_kwargs"]["horizon"]
                steps = make_scenario("case1", horizon=horizon).max_steps
                curve = ppo_curve(run, steps) if any(run.rglob("events.out.tfevents.*")) else None
            else:
                curve = es_curve(run) if (run / "log.jsonl").exists() else None
            if curve is not None:
                seeds[folder.name.removeprefix("seed_")] = curve
        out[name] = {"label": label, "seeds": seeds}
    return out


def figure(record: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8))
    for color, method in zip(("C0", "C3"), record["methods"].values()):
        for i, (_, c) in enumerate(sorted(method["seeds"].items())):
            left.plot(c["env_steps"], c["train_fraction"], color=color, alpha=0.7, lw=1,
                      label=method["label"] if i == 0 else None)
            if "selection_success" in c:
                right.plot(c["selection_env_steps"], c["selection_success"], color=color, alpha=0.7, lw=1,
                           marker=".", label=method["label"] if i == 0 else None)
    left.set(xscale="log", xlabel="env steps (training episodes)", ylabel="training episode / horizon",
             title="Training episodes' length, every seed")
    right.set(xscale="log", xlabel="env steps (training episodes)", ylabel="selection success",
              title="Search mean: 64 Case 1 draws from the 0.3 ball", ylim=(-0.02, 1.02))
    left.legend(fontsize=8)
    right.legend(fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from benchmarks.records import provenance, write_record

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--record", default=str(ROOT / "results" / "records" / "curves_scratch.json"))
    p.add_argument("--figure", default=str(ROOT / "docs" / "images" / "scratch_learning_curves.png"))
    args = p.parse_args(argv)
    started = provenance("python tools/learning_curves.py")
    record = {**started, "methods": curves()}
    figure(record, args.figure)
    write_record(args.record, record)
    print(f"wrote {args.record} and {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
