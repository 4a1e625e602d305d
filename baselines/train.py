"""Train a learned leader with stable-baselines3: ``confine train`` or ``python -m baselines.train``.

A run folder (``--run-dir``, default ``runs/<algo>_<scenario>_s<seed>``) holds everything needed
to trace and continue a result: ``config.yml`` (hyperparameters and arguments), ``command.txt``,
``checkpoints/`` (model, VecNormalize statistics, SAC replay buffer), TensorBoard logs in ``tb/``,
the model selection's pick in ``best/`` (``best_model.zip``, the best checkpoint on episodes that
neither training nor evaluation draws; ``selection.json`` names its step and score), and the final
``model.zip`` (+ ``vecnormalize.pkl``). ``--resume RUN_DIR`` continues from the last checkpoint; an interrupt
(Ctrl-C or SIGTERM) writes a checkpoint before exiting, so no finished work is lost.

Hyperparameters come from ``baselines/hyperparams/<algo>.yml`` (rl-zoo3's format, keyed by env
id); ``--timesteps`` and ``--n-envs`` override theirs, ``--env-kwargs key=value`` adds env options.
As in rl-zoo3, ``learning_rate`` and ``clip_range`` may be ``lin_<start>``: linear from ``start``
at the first step to 0 at the last (``--hyperparams learning_rate=lin_3e-4``).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import re
import shlex
import shutil
import signal
import sys
import zipfile
from dataclasses import dataclass, field
from typing import Any

import yaml

from agents.sb3 import play_options
from baselines.atomic import write_text_atomically, written_atomically
from baselines.policy_kwargs import parse_policy_kwargs
from confine_env import registered_id

ENV_ID = "confine_env/Confine-v0"
# Seed ranges, disjoint: training lanes are seeded seed .. seed + n_envs - 1; model selection
# (EvalCallback) draws from SELECTION_SEED + seed onwards; `confine evaluate` uses 10_000 .. 10_199.
SELECTION_SEED = 1_000_000
HYPERPARAMS = os.path.join(os.path.dirname(__file__), "hyperparams")
_ZOO_ONLY = {"n_envs", "n_timesteps", "policy", "env_kwargs", "normalize", "env_wrapper", "frame_stack",
             "callback", "policy_kwargs", "vec_env_wrapper"}


def load_hyperparams(algo: str, env_id: str = ENV_ID) -> dict[str, Any]:
    """The entry ``env_id`` of ``hyperparams/<algo>.yml``: an env id (rl-zoo3 reads those) or the
    name of a recipe (``generalist``: ``confine train --recipe generalist``)."""
    path = os.path.join(HYPERPARAMS, f"{algo}.yml")
    if not os.path.exists(path):
        raise ValueError(f"no hyperparameters for algo {algo!r} ({path})")
    with open(path) as f:
        table = yaml.safe_load(f)
    if env_id not in table:
        recipes = sorted(k for k in table if "/" not in k and k != "training-env")
        raise ValueError(f"{path} has no entry for {env_id!r}; recipes: {recipes}")
    return dict(table[env_id])


SCHEDULED = ("learning_rate", "clip_range")  # rl-zoo3's `lin_<start>`: linear from start to 0


def schedules(hp: dict[str, Any]) -> dict[str, Any]:
    """``hp`` with each ``lin_<start>`` value of :data:`SCHEDULED` replaced by SB3's linear
    schedule from ``start`` at the first step to 0 at the last (rl-zoo3's convention)."""
    from stable_baselines3.common.utils import LinearSchedule

    out = dict(hp)
    for key in SCHEDULED:
        value = out.get(key)
        if not isinstance(value, str):
            continue
        kind, _, start = value.partition("_")
        try:
            start_value = float(start)
        except ValueError:
            start_value = float("nan")
        if kind != "lin" or not start_value > 0:
            raise ValueError(f"{key} must be a number > 0 or 'lin_<start>' with start > 0 (linear to 0), got {value!r}")
        out[key] = LinearSchedule(start_value, 0.0, 1.0)
    return out


POLICIES = {"EgocentricPolicy": "agents.egocentric"}  # our policy classes by name -> module


def policy_class(name: str, env_kwargs: dict[str, Any], policy_kwargs: dict | None = None):
    """SB3's policy name (``MlpPolicy``, ...) as it is, or one of :data:`POLICIES` as its class."""
    if name not in POLICIES:
        return name
    if (name == "EgocentricPolicy" and env_kwargs.get("observation_encoding") == "set"
            and not (policy_kwargs or {}).get("follower_slots")):
        raise ValueError("policy EgocentricPolicy on observation_encoding 'set' needs follower_slots "
                         "(max_followers) in policy_kwargs")
    import importlib

    return getattr(importlib.import_module(POLICIES[name]), name)


_EXPONENT_FLOAT = re.compile(r"[-+]?((\d+\.?\d*|\.\d+)[eE][-+]?\d+|inf)", re.IGNORECASE)


def _parse_kv(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--env-kwargs and --hyperparams take key=value, got {item!r}")
        out[key] = _numbers(yaml.safe_load(value))
    return out


def _numbers(value):
    """YAML 1.1 (PyYAML) reads ``1e-10`` as a string, since its floats need a dot: read such
    strings (a mantissa and an exponent, or ``inf``), in lists and mappings too, as the numbers a
    user means. Anything else stays as YAML read it."""
    if isinstance(value, str) and _EXPONENT_FLOAT.fullmatch(value.strip()):
        return float(value)
    if isinstance(value, list):
        return [_numbers(v) for v in value]
    if isinstance(value, dict):
        return {k: _numbers(v) for k, v in value.items()}
    return value


def make_vec_env(env_kwargs: dict, n_envs: int, seed: int, normalize: bool | dict, stats_path: str | None = None,
                 training: bool = True):
    """The native SB3 VecEnv, with VecMonitor and (optionally) VecNormalize."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from confine_env.wrappers.sb3 import make_sb3_vec_env

    venv = VecMonitor(make_sb3_vec_env(n_envs, **env_kwargs))  # n_followers=[...]: several counts at once
    venv.seed(seed)
    if stats_path and os.path.exists(stats_path):
        venv = VecNormalize.load(stats_path, venv)
        venv.training = training
        if not training:
            venv.norm_reward = False
    elif normalize:
        kwargs = normalize if isinstance(normalize, dict) else {}
        venv = VecNormalize(venv, training=training, **kwargs)
    return venv


def _readable(path: str) -> bool:
    """A checkpoint zip that a kill interrupted mid-write is incomplete: skip it."""
    try:
        with zipfile.ZipFile(path) as z:
            return "data" in z.namelist() and z.testzip() is None
    except (zipfile.BadZipFile, OSError):
        return False


def _last_checkpoint(run_dir: str) -> tuple[str, int] | None:
    """The newest complete checkpoint ``(path, steps)`` of a run, or ``None``."""
    found = []
    for path in glob.glob(os.path.join(run_dir, "checkpoints", "model_*_steps.zip")):
        match = re.search(r"model_(\d+)_steps\.zip$", path)
        if match:
            found.append((int(match.group(1)), path))
    for steps, path in sorted(found, reverse=True):
        if _readable(path):
            return path, steps
    return None


@dataclass(frozen=True)
class RunRequest:
    """A new training run: the entry of ``hyperparams/<algo>.yml`` (``recipe``, default the env id's)
    with its overrides, the seed, and the run's bookkeeping. ``timesteps`` and ``n_envs`` override
    the entry's ``n_timesteps`` and ``n_envs``, ``env_kwargs`` and ``hyperparams`` add to its own;
    ``init_from`` starts from a PPO model's policy weights (:mod:`baselines.warm_start`). Model
    selection plays ``eval_episodes`` held-out episodes at every checkpoint, ``checkpoint_every``
    environment steps."""

    algo: str = "ppo"
    seed: int = 0
    recipe: str | None = None
    timesteps: int | None = None
    n_envs: int | None = None
    run_dir: str | None = None
    env_kwargs: dict = field(default_factory=dict)
    hyperparams: dict = field(default_factory=dict)
    init_from: str | None = None
    eval_episodes: int = 16
    checkpoint_every: int = 200_000


ALGOS = ("ppo", "sac")


def _algo_class(name: str):
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[name]


def train(request: RunRequest | None = None, resume: str | None = None, progress: bool = True,
          command: str | None = None) -> str:
    """Train and return the run folder: a new run for ``request``, or the run folder ``resume``
    continued from its last checkpoint with the settings it started with. See the module docstring."""
    import torch

    torch.set_num_threads(1)  # about 20x faster than the default for small MLPs on 2 cores
    run_dir, config = _resumed(resume) if resume else _new_run(request or RunRequest())
    with open(os.path.join(run_dir, "command.txt"), "a") as f:
        f.write((command or shlex.join(sys.argv)) + "\n")
    run = _build(run_dir, config, resumed=resume is not None)
    if run.done >= run.total:
        print(f"{run_dir}: already trained for {run.done} >= {run.total} steps")
        return run_dir
    _learn(run, _callbacks(run), progress)
    record = selection_record(run_dir)
    if record:
        print(f"selected model: {os.path.join(run_dir, 'best', 'best_model.zip')} ({record['steps']} steps, "
              f"mean return {record['mean_reward']:.1f} on {run.eval_episodes} selection episodes)")
    return run_dir


def _new_run(request: RunRequest) -> tuple[str, dict]:
    """The run folder and ``config.yml`` of a new run (written)."""
    if request.algo not in ALGOS:
        raise ValueError(f"algo must be one of {sorted(ALGOS)}, got {request.algo!r}")
    hp = {**load_hyperparams(request.algo, request.recipe or ENV_ID), **request.hyperparams}
    hp["env_kwargs"] = {**hp.get("env_kwargs", {}), **request.env_kwargs}
    if request.timesteps is not None:
        hp["n_timesteps"] = request.timesteps
    if request.n_envs is not None:
        hp["n_envs"] = request.n_envs
    scenario = hp["env_kwargs"].get("scenario", "case1")
    run_dir = request.run_dir or os.path.join("runs", f"{request.algo}_{request.recipe or scenario}_s{request.seed}")
    # the id the model is played on (its fixed options are the ones it was trained with)
    config = {"algo": request.algo, "seed": request.seed, "env_id": registered_id(play_options(hp["env_kwargs"])),
              "recipe": request.recipe,
              "hyperparams": hp, "eval_episodes": request.eval_episodes,
              "checkpoint_every": request.checkpoint_every, "init_from": request.init_from}
    os.makedirs(run_dir, exist_ok=True)
    write_text_atomically(os.path.join(run_dir, "config.yml"), yaml.safe_dump(config, sort_keys=False))
    return run_dir, config


def _resumed(run_dir: str) -> tuple[str, dict]:
    """A run folder's own ``config.yml``: a resumed run goes on as it started, so that its
    selection scores stay comparable with the record's (older folders lack the last two keys)."""
    with open(os.path.join(run_dir, "config.yml")) as f:
        config = yaml.safe_load(f)
    config.setdefault("eval_episodes", RunRequest.eval_episodes)
    config.setdefault("checkpoint_every", RunRequest.checkpoint_every)
    return run_dir, config


@dataclass
class _Run:
    """A run ready to learn: its folder, model, environments and step counts."""

    run_dir: str
    model: Any
    eval_env: Any
    n_envs: int
    total: int  # the run's environment steps
    done: int  # of which already trained (a resumed run)
    resumed_from: tuple[str, int] | None
    eval_episodes: int
    checkpoint_every: int

    @property
    def checkpoints(self) -> str:
        return os.path.join(self.run_dir, "checkpoints")

    @property
    def has_replay_buffer(self) -> bool:
        return self.model.__class__.__name__ == "SAC"


def _build(run_dir: str, config: dict, resumed: bool) -> _Run:
    """The config's environments and model: from the last complete checkpoint when resuming."""
    hp = dict(config["hyperparams"])
    total = int(float(hp.pop("n_timesteps")))
    n = int(hp.pop("n_envs", 1))
    env_kw = hp.pop("env_kwargs", {})
    normalize = hp.pop("normalize", False)
    policy_kwargs = parse_policy_kwargs(hp.pop("policy_kwargs", None))
    policy = policy_class(hp.pop("policy", "MlpPolicy"), env_kw, policy_kwargs)
    eval_env_kwargs = hp.pop("eval_env_kwargs", None) or {}
    for key in _ZOO_ONLY:
        hp.pop(key, None)
    hp = schedules(hp)
    cls = _algo_class(config["algo"])
    seed = config["seed"]
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    last = _last_checkpoint(run_dir) if resumed else None
    stats = None if last is None else os.path.join(ckpt_dir, f"model_vecnormalize_{last[1]}_steps.pkl")
    venv = make_vec_env(env_kw, n, seed, normalize, stats)
    # model selection: held-out seeds that neither training nor `confine evaluate` draws, over the
    # full horizon (the training horizon may be shorter); a keep-out violation ends the episode as
    # the Definition says, even where training only penalises it
    eval_kw = {k: v for k, v in env_kw.items() if k not in ("horizon", "terminate_on_keepout")}
    eval_kw.update(eval_env_kwargs)  # a recipe's changes for selection (randomised: redraw after the horizon)
    eval_episodes = config["eval_episodes"]
    eval_env = make_vec_env(eval_kw, min(n, eval_episodes), SELECTION_SEED + seed, normalize, stats, training=False)
    if last is not None:
        # checkpoints from before the float64 action space resume in today's (the same values)
        model = cls.load(last[0], env=venv, device="cpu", custom_objects={"action_space": venv.action_space})
        buffer = os.path.join(ckpt_dir, f"model_replay_buffer_{last[1]}_steps.pkl")
        if cls.__name__ == "SAC" and os.path.exists(buffer):
            model.load_replay_buffer(buffer)
    else:
        model = cls(policy, venv, seed=seed, device="cpu", verbose=0, policy_kwargs=policy_kwargs,
                    tensorboard_log=os.path.join(run_dir, "tb"), **hp)
        if config.get("init_from"):
            if cls.__name__ != "PPO":
                raise ValueError("init_from works with algo='ppo' only")
            from baselines.warm_start import load_policy_weights

            sc = venv.get_attr("scenario")[0]
            load_policy_weights(model.policy, config["init_from"], sc.leader.count, sc.n_followers)
    return _Run(run_dir, model, eval_env, n, total, 0 if last is None else last[1], last, eval_episodes,
                config["checkpoint_every"])


def _callbacks(run: _Run):
    """Checkpoints (model, VecNormalize statistics, SAC's replay buffer) and model selection,
    both every ``checkpoint_every`` environment steps, every file written atomically
    (:mod:`baselines.atomic`)."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback

    class AtomicCheckpoint(CheckpointCallback):
        """CheckpointCallback's files and names, each written whole: the model last, so that a
        checkpoint that ``--resume`` finds has its companions."""

        def _on_step(self) -> bool:
            if self.n_calls % self.save_freq == 0:
                _save_checkpoint(run, None)
            return True

    save_freq = max(1, run.checkpoint_every // run.n_envs)
    checkpoint = AtomicCheckpoint(save_freq, run.checkpoints, name_prefix="model")
    # the best model is saved by the selection recorder (atomically, before its record), not by EvalCallback
    evaluation = EvalCallback(run.eval_env, n_eval_episodes=run.eval_episodes, eval_freq=save_freq,
                              best_model_save_path=None, deterministic=True, verbose=0,
                              callback_on_new_best=_selection_recorder(run.run_dir))
    if run.resumed_from is not None:  # a resumed run keeps the best so far unless a later model beats it
        evaluation.best_mean_reward = selection_record(run.run_dir).get("mean_reward", -float("inf"))
    return CallbackList([checkpoint, evaluation])


def _save_checkpoint(run: _Run, tag: str | None) -> None:
    """A checkpoint now, under CheckpointCallback's names, each file written whole and the model
    last (``--resume`` looks for the model); ``tag`` says why on stdout."""
    model, ckpt_dir = run.model, run.checkpoints
    steps = model.num_timesteps
    if model.get_vec_normalize_env() is not None:
        with written_atomically(os.path.join(ckpt_dir, f"model_vecnormalize_{steps}_steps.pkl")) as tmp:
            model.get_vec_normalize_env().save(tmp)
    if run.has_replay_buffer:
        with written_atomically(os.path.join(ckpt_dir, f"model_replay_buffer_{steps}_steps.pkl")) as tmp:
            model.save_replay_buffer(tmp)
    with written_atomically(os.path.join(ckpt_dir, f"model_{steps}_steps.zip")) as tmp:
        model.save(tmp)
    if tag is not None:
        print(f"\n{tag}: checkpoint at {steps} steps in {ckpt_dir}; continue with --resume {run.run_dir}")


def _learn(run: _Run, callbacks, progress: bool) -> None:
    """The checkpointed loop: an interrupt (Ctrl-C, SIGTERM) writes a checkpoint before it ends
    the run; a finished run writes ``model.zip`` (+ ``vecnormalize.pkl``) and a last checkpoint."""
    model = run.model
    previous = signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        model.learn(total_timesteps=run.total - run.done, callback=callbacks,
                    reset_num_timesteps=run.resumed_from is None, progress_bar=progress, tb_log_name="run")
    except KeyboardInterrupt:
        _save_checkpoint(run, "interrupted")
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    if model.get_vec_normalize_env() is not None:
        with written_atomically(os.path.join(run.run_dir, "vecnormalize.pkl")) as tmp:
            model.get_vec_normalize_env().save(tmp)
    with written_atomically(os.path.join(run.run_dir, "model.zip")) as tmp:
        model.save(tmp)
    _save_checkpoint(run, "finished")


def selection_record(run_dir: str) -> dict[str, Any]:
    """``best/selection.json`` of a run: the selected model's ``steps`` and ``mean_reward``, or ``{}``
    (a selection that a kill interrupted is finished first, or dropped if it was incomplete)."""
    best = os.path.join(run_dir, "best")
    _finish_selection(best)
    path = os.path.join(best, "selection.json")
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


_SELECTION_FILES = ("vecnormalize.pkl", "best_model.zip", "selection.json")  # the record last: it commits


def _finish_selection(best: str) -> None:
    """Move a complete pending selection (``best/pending/``, whose record is written last) into
    ``best/``, the record last; remove an incomplete one."""
    pending = os.path.join(best, "pending")
    if not os.path.isdir(pending):
        return
    if os.path.exists(os.path.join(pending, "selection.json")):
        for name in _SELECTION_FILES:
            if os.path.exists(os.path.join(pending, name)):
                os.replace(os.path.join(pending, name), os.path.join(best, name))
    shutil.rmtree(pending)


def _selection_recorder(run_dir: str):
    """EvalCallback's ``callback_on_new_best``: saves the new best model with ``best/selection.json``,
    so that ``--resume`` knows the score to beat and the run folder says which checkpoint won. The
    three files are written into ``best/pending/``, the record last, then moved into ``best/``: a
    kill at any moment leaves the old selection or the new one whole."""
    from stable_baselines3.common.callbacks import BaseCallback  # SB3 loads only when training

    class RecordSelection(BaseCallback):
        def _on_step(self) -> bool:
            best = os.path.join(run_dir, "best")
            pending = os.path.join(best, "pending")
            shutil.rmtree(pending, ignore_errors=True)  # an incomplete one from before a kill
            os.makedirs(pending)
            vec_normalize = self.model.get_vec_normalize_env()
            if vec_normalize is not None:  # the statistics the selected model ran with, beside it for its loader
                vec_normalize.save(os.path.join(pending, "vecnormalize.pkl"))
            self.model.save(os.path.join(pending, "best_model.zip"))
            record = {"steps": int(self.parent.num_timesteps), "mean_reward": float(self.parent.best_mean_reward)}
            write_text_atomically(os.path.join(pending, "selection.json"), json.dumps(record))
            _finish_selection(best)
            return True

    return RecordSelection()


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = parser or argparse.ArgumentParser(prog="confine train", description=__doc__.splitlines()[0])
    p.add_argument("--algo", default="ppo", choices=["ppo", "sac"])
    p.add_argument("--recipe", default=None, help="a named entry of hyperparams/<algo>.yml (generalist)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--timesteps", type=float, default=None, help="override n_timesteps")
    p.add_argument("--n-envs", type=int, default=None)
    p.add_argument("--run-dir", default=None)
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE", help="override the yml's values")
    p.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue a run from its last checkpoint")
    p.add_argument("--init-from", default=None, metavar="MODEL",
                   help="start from a PPO model's policy weights (one with fewer leaders too: baselines.warm_start)")
    p.add_argument("--eval-episodes", type=int, default=16)
    p.add_argument("--checkpoint-every", type=int, default=200_000, help="environment steps between checkpoints")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        request = RunRequest(args.algo, args.seed, args.recipe, None if args.timesteps is None else int(args.timesteps),
                             args.n_envs, args.run_dir, _parse_kv(args.env_kwargs), _parse_kv(args.hyperparams),
                             args.init_from, args.eval_episodes, args.checkpoint_every)
        run_dir = train(request, args.resume, not args.no_progress,
                        command=shlex.join(["confine", "train", *(sys.argv[1:] if argv is None else argv)]))
    except KeyboardInterrupt:
        return 130
    print(f"run folder: {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
