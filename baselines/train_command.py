"""``confine train`` (or ``python -m baselines.train_command``): a recipe as written, or an ad-hoc run.

``confine train --recipe NAME --seed S`` runs every stage of a recipe (:mod:`baselines.recipe`);
without ``--recipe`` it starts one run of :mod:`baselines.train` from the train stage of the recipe
``--base``, with the overrides given. The command sits above both, so that the recipes (which run
:mod:`baselines.train`) and the single runs do not import each other.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from baselines.run_lock import RunFolderInUse
from baselines.train import ALGOS, RunRequest, _parse_kv, train


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = parser or argparse.ArgumentParser(prog="confine train", description=__doc__.splitlines()[0])
    p.add_argument("--recipe", default=None, metavar="NAME",
                   help="run a recipe as written, every stage (baselines/recipes/NAME.yml, or a .yml path)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--run-dir", default=None)
    p.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue a run from its last checkpoint")
    p.add_argument("--no-progress", action="store_true")
    adhoc = p.add_argument_group("an ad-hoc run (without --recipe): a recipe's train stage with overrides")
    adhoc.add_argument("--algo", default="ppo", choices=list(ALGOS))
    adhoc.add_argument("--base", default=None, metavar="RECIPE",
                       help="the recipe whose train stage the run starts from (default ppo_case1; sac_case1 for sac)")
    adhoc.add_argument("--timesteps", type=float, default=None, help="override n_timesteps")
    adhoc.add_argument("--n-envs", type=int, default=None)
    adhoc.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE")
    adhoc.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE", help="override the base's values")
    adhoc.add_argument("--init-from", default=None, metavar="MODEL",
                       help="start from a PPO model's policy weights (fewer leaders too: baselines.warm_start)")
    adhoc.add_argument("--eval-episodes", type=int, default=None, help="selection episodes per checkpoint")
    adhoc.add_argument("--checkpoint-every", type=int, default=None, help="environment steps between checkpoints")
    return p


_ADHOC = ("base", "timesteps", "n_envs", "env_kwargs", "hyperparams", "init_from", "eval_episodes", "checkpoint_every")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    command = shlex.join(["confine", "train", *(sys.argv[1:] if argv is None else argv)])
    try:
        if args.recipe is not None:
            changed = [k for k in _ADHOC if getattr(args, k) not in (None, [])]
            changed += ["algo"] if args.algo != "ppo" else []
            if changed or args.resume:
                raise SystemExit(f"confine train: --recipe runs the recipe as written; "
                                 f"{', '.join('--' + k.replace('_', '-') for k in changed) or '--resume'} "
                                 "cannot change it (rerun the same command to resume; copy the .yml to change it)")
            from baselines.recipe import run_recipe, shipped_check

            model = run_recipe(args.recipe, args.seed, args.run_dir, not args.no_progress)
            print(f"model: {model} (its card: {os.path.splitext(model)[0]}.config.yml)")
            check = shipped_check(args.recipe, args.seed, model)
            if check:
                print(check)
            return 0
        request = RunRequest(args.algo, args.seed, args.base, None if args.timesteps is None else int(args.timesteps),
                             args.n_envs, args.run_dir, _parse_kv(args.env_kwargs), _parse_kv(args.hyperparams),
                             args.init_from, args.eval_episodes, args.checkpoint_every)
        run_dir = train(request, args.resume, not args.no_progress, command=command)
    except KeyboardInterrupt:
        return 130
    except RunFolderInUse as e:  # not a defect of the code: a plain message, no traceback
        print(f"confine train: {e}", file=sys.stderr)
        return 1
    print(f"run folder: {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

