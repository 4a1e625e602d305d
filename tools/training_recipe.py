"""CI stage: the Case 1 recipe, checked against the shipped model's level.

Runs ``confine train --recipe ppo_case1 --seed S`` (``baselines/recipes/ppo_case1.yml``, S the
shipped card's seed: 6M steps, 64 native envs, a few minutes on 2 cores) into a fresh run folder,
then evaluates the model it builds, the model selection's pick (the 200k-step checkpoint with the
best mean return on its 16 selection episodes, seeds no evaluation draws), with ``confine
evaluate``'s machinery (:func:`baselines.evaluate.evaluate`) on 100 held-out episodes (env seeds
10000..10099: the first half of the README's 200) over the full Case 1 horizon. It fails unless
the success fraction reaches the floor on the card (``baselines/models/ppo_case1.config.yml``,
``held_out``): the lower end of the shipped model's 95% interval, which a test keeps equal to
the evaluation record.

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
CARD = os.path.join(ROOT, "baselines", "models", "ppo_case1.config.yml")


def card() -> dict:
    import yaml

    with open(CARD) as f:
        return yaml.safe_load(f)


def floor() -> float:
    """The lower end of the shipped model's held-out 95% interval, from its card."""
    return float(card()["held_out"]["success_ci"][0])


def train(run_dir: str) -> str:
    """The card's recipe and seed into ``run_dir`` (removed first); returns the model it builds."""
    if os.path.exists(run_dir):
        shutil.rmtree(run_dir)
    confine = shutil.which("confine")
    cmd = [confine] if confine else [sys.executable, "-m", "baselines.cli"]
    cmd += ["train", "--recipe", card()["recipe"], "--seed", str(card()["seed"]), "--run-dir", run_dir, "--no-progress"]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)
    return os.path.join(run_dir, "model.zip")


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
    lowest = floor()
    ok = row.success_rate >= lowest
    print(f"\ntraining {trained - start:.0f} s, evaluation {time.monotonic() - trained:.0f} s; success "
          f"{wins}/{row.episodes} = {row.success_rate:.3f}: {'at least' if ok else 'BELOW'} the shipped model's "
          f"lower 95% bound {lowest:.3f} (its card)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
