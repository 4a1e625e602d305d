"""CI stage: the README's training recipe, checked against the shipped model's level.

Runs the documented command ``confine train --seed 0`` (baselines/hyperparams/ppo.yml: 6M steps,
64 native envs; on 2 cores with nothing else running, about 150 s on one processor and 230-260 s
on another) into a fresh run folder, then evaluates the recipe's model, the one
model selection picked (``best/best_model.zip``: the 200k-step checkpoint with the best mean
return on its 16 selection episodes, new ones at each checkpoint, seeds no evaluation draws), with
``confine evaluate``'s machinery (:func:`baselines.evaluate.evaluate`) on 100 held-out episodes
(env seeds 10000..10099: the first half of the README's 200) over the full Case 1 horizon. It
fails unless the success fraction is at least 0.880, the lower end of the shipped model's 95%
interval in the README (``ppo_case1.zip``: 0.925 [0.880, 0.954]).

Why a floor and not the interval: PPO's run depends on the processor's floating-point results
(PyTorch picks vector kernels by CPU), so the command trains another model on another processor
(docs/research-log.md has the runs). What it must reproduce is the level, not the bits.

    python tools/training_recipe.py                      # train, then evaluate
    python tools/training_recipe.py --model PATH.zip     # evaluate an existing model only

Exit status 0 when the fraction reaches the floor, 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FLOOR = 0.880  # README.md, "Headline results": ppo_case1.zip, success 0.925 [0.880, 0.954] (95% CI)


def train(run_dir: str) -> str:
    """``confine train --seed 0`` into ``run_dir`` (removed first); returns the selected model's path."""
    if os.path.exists(run_dir):
        shutil.rmtree(run_dir)
    confine = shutil.which("confine")
    cmd = [confine] if confine else [sys.executable, "-m", "baselines.cli"]
    cmd += ["train", "--seed", "0", "--run-dir", run_dir, "--no-progress"]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)
    return os.path.join(run_dir, "best", "best_model.zip")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run-dir", default=os.path.join(ROOT, "runs", "ci_training_recipe"))
    p.add_argument("--model", default=None, help="evaluate this model instead of training one")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=10_000, help="first held-out env seed (confine evaluate's default)")
    args = p.parse_args(argv)
    sys.path.insert(0, ROOT)
    from baselines.evaluate import evaluate, format_table

    start = time.monotonic()
    model = args.model or train(args.run_dir)
    trained = time.monotonic()
    rows = evaluate([model], episodes=args.episodes, seed=args.seed, out=os.path.join(args.run_dir, "evaluate"),
                    gif=False)
    print(format_table(rows))
    row = rows[0]
    wins = round(row.success_rate * row.episodes)
    ok = row.success_rate >= FLOOR
    print(f"\ntraining {trained - start:.0f} s, evaluation {time.monotonic() - trained:.0f} s; success "
          f"{wins}/{row.episodes} = {row.success_rate:.3f}: {'at least' if ok else 'BELOW'} the shipped model's "
          f"lower 95% bound {FLOOR:.3f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
