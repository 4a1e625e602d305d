"""One SB3 training run of a learned leader, resumable: what ``confine train`` runs (:mod:`baselines.train_command`).

A run folder (``--run-dir``, default ``runs/<algo>_<scenario>_s<seed>``) holds everything needed
to trace and continue a result: ``config.yml`` (hyperparameters and arguments), ``command.txt``,
``checkpoints/`` (model, VecNormalize statistics, SAC replay buffer), TensorBoard logs in ``tb/``,
the model selection's pick in ``best/`` (``best_model.zip``, the best checkpoint on episodes that
neither training nor evaluation draws; ``selection.json`` names its step and score), and the final
``model.zip`` (+ ``vecnormalize.pkl``). ``--resume RUN_DIR`` continues from the last checkpoint; an interrupt
(Ctrl-C or SIGTERM) writes a checkpoint before exiting, so no finished work is lost. A PPO
checkpoint carries the run's training state (:mod:`baselines.training_state`), so a resumed run
ends with the model an uninterrupted run would have.

``confine train --recipe NAME --seed S`` runs a recipe as it is written (:mod:`baselines.recipe`:
one file per model, with its stages), and this module its train stages. Without ``--recipe`` a
run starts from the train stage of the recipe ``--base`` (default ``ppo_case1``, or
``sac_case1`` for ``--algo sac``), whose values ``--timesteps``, ``--n-envs``,
``--eval-episodes``, ``--checkpoint-every``, ``--hyperparams key=value`` and ``--env-kwargs
key=value`` override. As in rl-zoo3, ``learning_rate`` and
``clip_range`` may be ``lin_<start>``: linear from ``start`` at the first step to 0 at the last
(``--hyperparams learning_rate=lin_3e-4``). ``baselines/hyperparams/<algo>.yml`` holds the same
Case 1 runs in rl-zoo3's format, keyed by env id (tested equal to the recipes).
"""

from __future__ import annotations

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
from baselines.run_lock import run_folder_lock
from confine_env import registered_id

ENV_ID = "confine_env/Confine-v0"
# Seed ranges, disjoint: training lanes are seeded seed .. seed + n_envs - 1; model selection
# (EvalCallback) draws from SELECTION_SEED + seed onwards; `confine evaluate` uses 10_000 .. 10_199.
SELECTION_SEED = 1_000_000
HYPERPARAMS = os.path.join(os.path.dirname(__file__), "hyperparams")
_ZOO_ONLY = {"n_envs", "n_timesteps", "policy", "env_kwargs", "normalize", "env_wrapper", "frame_stack",
             "callback", "policy_kwargs", "vec_env_wrapper"}


def load_hyperparams(algo: str, env_id: str = ENV_ID) -> dict[str, Any]:
    """The entry ``env_id`` of ``hyperparams/<algo>.yml`` (rl-zoo3's file, keyed by env id)."""
    path = os.path.join(HYPERPARAMS, f"{algo}.yml")
    if not os.path.exists(path):
        raise ValueError(f"no hyperparameters for algo {algo!r} ({path})")
    with open(path) as f:
        table = yaml.safe_load(f)
    if env_id not in table:
        ids = sorted(k for k in table if "/" in k)
        raise ValueError(f"{path} has no entry for {env_id!r}; env ids: {ids}")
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


def checkpoints(run_dir: str) -> list[tuple[int, str]]:
    """A run's complete checkpoints ``(steps, path)``, oldest first (a zip that a kill cut short is left out)."""
    found = []
    for path in glob.glob(os.path.join(run_dir, "checkpoints", "model_*_steps.zip")):
        match = re.search(r"model_(\d+)_steps\.zip$", path)
        if match:
            found.append((int(match.group(1)), path))
    return [(steps, path) for steps, path in sorted(found) if _readable(path)]


def _last_checkpoint(run_dir: str) -> tuple[str, int] | None:
    """The newest complete checkpoint ``(path, steps)`` of a run, or ``None``."""
    found = checkpoints(run_dir)
    return (found[-1][1], found[-1][0]) if found else None


@dataclass(frozen=True)
class RunRequest:
    """A new ad-hoc training run: the train stage of the recipe ``base`` (default
    :data:`BASES`'s for ``algo``) with overrides, the seed, and the run's bookkeeping.
    ``timesteps``, ``n_envs``, ``eval_episodes`` and ``checkpoint_every`` override the base's
    ``n_timesteps``, ``n_envs``, ``eval_episodes`` and ``checkpoint_every``; ``env_kwargs`` and
    ``hyperparams`` add to its own; ``init_from`` starts from a PPO model's policy weights
    (:mod:`baselines.warm_start`). Model selection plays ``eval_episodes`` held-out episodes at
    every checkpoint, every ``checkpoint_every`` environment steps."""

    algo: str = "ppo"
    seed: int = 0
    base: str | None = None
    timesteps: int | None = None
    n_envs: int | None = None
    run_dir: str | None = None
    env_kwargs: dict = field(default_factory=dict)
    hyperparams: dict = field(default_factory=dict)
    init_from: str | None = None
    eval_episodes: int | None = None
    checkpoint_every: int | None = None


BASES = {"ppo": "ppo_case1", "sac": "sac_case1"}  # the recipe an ad-hoc run of each algo starts from
ALGOS = ("ppo", "sac")


def _algo_class(name: str):
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[name]


def train(request: RunRequest | None = None, resume: str | None = None, progress: bool = True,
          command: str | None = None) -> str:
    """Train and return the run folder: a new run for ``request``, or the run folder ``resume``
    continued from its last checkpoint with the settings it started with. See the module docstring."""
    request = request or RunRequest()
    if not resume and request.algo not in ALGOS:
        raise ValueError(f"algo must be one of {sorted(ALGOS)}, got {request.algo!r}")
    with run_folder_lock(resume or _run_dir_of(request), "train"):  # one trainer per folder
        return _train(request, resume, progress, command)


def _run_dir_of(request: RunRequest) -> str:
    base = request.base or BASES[request.algo]
    return request.run_dir or os.path.join("runs", f"{request.algo}_{base}_s{request.seed}")


def _train(request: RunRequest, resume: str | None, progress: bool, command: str | None) -> str:
    import torch

    torch.set_num_threads(1)  # about 20x faster than the default for small MLPs on 2 cores
    if resume:
        run_dir, config, resumed = *_resumed(resume), True
    else:
        run_dir, config, resumed = _new_run(request)
    with open(os.path.join(run_dir, "command.txt"), "a") as f:
        f.write((command or shlex.join(sys.argv)) + "\n")
    run = _build(run_dir, config, resumed=resumed)
    if run.done >= run.total:
        if not os.path.exists(os.path.join(run_dir, "model.zip")):  # killed after the last checkpoint, before it
            _save_final(run)
        print(f"{run_dir}: already trained for {run.done} >= {run.total} steps")
        return run_dir
    _learn(run, _callbacks(run), progress)
    record = selection_record(run_dir)
    if record:
        print(f"selected model: {os.path.join(run_dir, 'best', 'best_model.zip')} ({record['steps']} steps, "
              f"mean return {record['mean_reward']:.1f} on {run.eval_episodes} selection episodes)")
    return run_dir


def _new_run(request: RunRequest) -> tuple[str, dict, bool]:
    """The run folder and ``config.yml`` of an ad-hoc run (written), and whether the folder already
    held this run (the same command again: it resumes from its last checkpoint)."""
    from baselines.recipe_schema import load_recipe

    base_name = request.base or BASES[request.algo]  # train() has checked the algo
    base = load_recipe(base_name).train_stage()
    if base.get("algo", "ppo") != request.algo:
        raise ValueError(f"recipe {base_name!r} trains {base.get('algo', 'ppo')!r}, not {request.algo!r}")
    base.pop("output", None)
    hp = {**base["hyperparams"], **request.hyperparams}
    hp["env_kwargs"] = {**hp.get("env_kwargs", {}), **request.env_kwargs}
    if request.timesteps is not None:
        hp["n_timesteps"] = request.timesteps
    if request.n_envs is not None:
        hp["n_envs"] = request.n_envs
    config = {**base, "hyperparams": hp, "seed": request.seed, "base": base_name}
    for key in ("eval_episodes", "checkpoint_every", "init_from"):
        if getattr(request, key) is not None:
            config[key] = getattr(request, key)
    run_dir = _run_dir_of(request)
    existed = os.path.exists(os.path.join(run_dir, "config.yml"))
    return start_run(run_dir, config), _resumed(run_dir)[1], existed


RUN_KEYS = ("algo", "seed", "hyperparams", "eval_episodes", "checkpoint_every", "init_from")  # what decides a run


def start_run(run_dir: str, config: dict) -> str:
    """Write ``run_dir/config.yml`` for a run of ``config`` (the keys of :data:`RUN_KEYS`, and
    ``recipe`` or ``base`` naming where it comes from), with the env id it is played on; a folder
    that already holds a run is kept when that run has the same settings (it resumes), and refused
    otherwise."""
    hp = config["hyperparams"]
    full = {"algo": config.get("algo", "ppo"), "seed": int(config["seed"]),
            # the id the model is played on (its fixed options are the ones it was trained with)
            "env_id": registered_id(play_options(hp.get("env_kwargs", {}))),
            "recipe": config.get("recipe"), "base": config.get("base"), "hyperparams": hp,
            "eval_episodes": int(config.get("eval_episodes", 16)),
            "checkpoint_every": int(config.get("checkpoint_every", 200_000)), "init_from": config.get("init_from")}
    full = {k: v for k, v in full.items() if v is not None or k == "init_from"}
    path = os.path.join(run_dir, "config.yml")
    if os.path.exists(path):
        with open(path) as f:
            existing = yaml.safe_load(f)
        differ = [k for k in RUN_KEYS if existing.get(k) != full.get(k)]
        if differ:
            raise ValueError(f"{run_dir} holds a run with other settings ({', '.join(differ)}); "
                             "resume it with --resume, or choose another --run-dir")
        return run_dir
    os.makedirs(run_dir, exist_ok=True)
    write_text_atomically(path, yaml.safe_dump(full, sort_keys=False))
    return run_dir


def _resumed(run_dir: str) -> tuple[str, dict]:
    """A run folder's own ``config.yml``: a resumed run goes on as it started, so that its
    selection scores stay comparable with the record's (older folders lack the last two keys)."""
    with open(os.path.join(run_dir, "config.yml")) as f:
        config = yaml.safe_load(f)
    config.setdefault("eval_episodes", 16)  # the values those folders ran with
    config.setdefault("checkpoint_every", 200_000)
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
    # PPO: (steps, (model zip, training state)) at the start of the rollout in progress, for an interrupt
    snapshot: tuple[int, tuple[bytes, dict]] | None = None

    @property
    def checkpoints(self) -> str:
        return os.path.join(self.run_dir, "checkpoints")

    @property
    def has_replay_buffer(self) -> bool:
        return self.model.__class__.__name__ == "SAC"


def selection_env_kwargs(env_kwargs: dict, eval_env_kwargs: dict | None = None) -> dict:
    """The env options of model selection: training's, over the full horizon, with the keep-out
    ending the episode, then a recipe's ``eval_env_kwargs`` (a randomised run redraws after the
    horizon). A curriculum is training's alone: selection plays the full task, in the set encoding
    with the curriculum's follower slots, so that the policy reads it."""
    eval_kw = {k: v for k, v in env_kwargs.items() if k not in ("horizon", "terminate_on_keepout")}
    if eval_kw.get("curriculum") is not None:
        from confine_env.core.curriculum import Curriculum

        slots = Curriculum.from_options(eval_kw.pop("curriculum")).max_followers
        for key in ("randomization_groups", "redraw_every"):
            eval_kw.pop(key, None)
        eval_kw = {"observation_encoding": "set", "max_followers": slots, **eval_kw}
    eval_kw.update(eval_env_kwargs or {})
    return eval_kw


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
    state_path = None if last is None else os.path.join(ckpt_dir, f"model_state_{last[1]}_steps.pkl")
    if state_path is not None and os.path.exists(state_path):
        return _exact_resume(run_dir, config, cls, last, state_path, n, total)
    stats = None if last is None else os.path.join(ckpt_dir, f"model_vecnormalize_{last[1]}_steps.pkl")
    venv = make_vec_env(env_kw, n, seed, normalize, stats)
    # model selection: held-out seeds that neither training nor `confine evaluate` draws, over the
    # full horizon (the training horizon may be shorter); a keep-out violation ends the episode as
    # the Definition says, even where training only penalises it
    eval_kw = selection_env_kwargs(env_kw, eval_env_kwargs)
    eval_episodes = config["eval_episodes"]
    eval_env = make_vec_env(eval_kw, min(n, eval_episodes), SELECTION_SEED + seed, normalize, stats, training=False)
    if last is not None:
        print(f"{last[0]} has no training state beside it (an older checkpoint, or SAC): the run goes on "
              "from its model with its environments reset, so it will not equal an uninterrupted run")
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


def _exact_resume(run_dir: str, config: dict, cls, last: tuple[str, int], state_path: str, n: int,
                  total: int) -> _Run:
    """A run continued from a checkpoint with its training state (:mod:`baselines.training_state`):
    the environments, generators and step counts of the rollout's start, so that it goes on as
    the uninterrupted run did."""
    from baselines.training_state import read_state, restore_envs, restore_generators

    state = read_state(state_path)
    venv, eval_env = restore_envs(state)
    # no env at load (SB3 would seed it and reset the last observation), then this one as it was
    model = cls.load(last[0], env=None, device="cpu", custom_objects={"action_space": venv.action_space})
    model.set_env(venv, force_reset=False)
    restore_generators(state)  # after the load, which seeds them
    return _Run(run_dir, model, eval_env, n, total, state["num_timesteps"], last, config["eval_episodes"],
                config["checkpoint_every"])


def _callbacks(run: _Run):
    """Checkpoints (model, VecNormalize statistics, PPO's training state or SAC's replay buffer)
    and model selection, both every ``checkpoint_every`` environment steps, every file written
    atomically (:mod:`baselines.atomic`)."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback

    from baselines.training_state import capture, model_bytes, supports_exact_resume

    class AtomicCheckpoint(CheckpointCallback):
        """CheckpointCallback's files and names, each written whole: the model last, so that a
        checkpoint that ``--resume`` finds has its companions."""

        def _on_step(self) -> bool:
            if self.n_calls % self.save_freq == 0:
                _save_checkpoint(run, None)
            return True

    class RolloutCheckpoint(BaseCallback):
        """PPO's checkpoints, taken at the start of a rollout with the training state: one for each
        step of CheckpointCallback's grid (every ``save_freq`` calls) that the rollout will pass,
        under that step's name. Its weights are those CheckpointCallback would save at that step,
        since they change only between rollouts. The same snapshot is kept for an interrupt."""

        def __init__(self, every: int):
            super().__init__()
            self.every = every

        def _on_step(self) -> bool:
            return True

        def _on_rollout_start(self) -> None:
            start = self.model.num_timesteps
            snapshot = (model_bytes(self.model), capture(self.model, run.eval_env))
            run.snapshot = (start, snapshot)
            end = start + self.model.n_steps * self.model.n_envs
            for steps in range((start // self.every + 1) * self.every, end + 1, self.every):
                if steps == end and end >= run.total:
                    continue  # the run's last step: the finished checkpoint takes that name, after training
                _save_checkpoint(run, None, steps=steps, snapshot=snapshot)

    save_freq = max(1, run.checkpoint_every // run.n_envs)
    if supports_exact_resume(run.model):
        checkpoint = RolloutCheckpoint(save_freq * run.model.n_envs)
    else:
        checkpoint = AtomicCheckpoint(save_freq, run.checkpoints, name_prefix="model")
    # the best model is saved by the selection recorder (atomically, before its record), not by EvalCallback
    evaluation = EvalCallback(run.eval_env, n_eval_episodes=run.eval_episodes, eval_freq=save_freq,
                              best_model_save_path=None, deterministic=True, verbose=0,
                              callback_on_new_best=_selection_recorder(run.run_dir))
    if run.resumed_from is not None:  # a resumed run keeps the best so far unless a later model beats it
        evaluation.best_mean_reward = selection_record(run.run_dir).get("mean_reward", -float("inf"))
        evaluation.n_calls = run.done // run.model.n_envs  # so that it evaluates at the same steps
    return CallbackList([checkpoint, evaluation, *_curriculum_logger(run.model.get_env())])


def _curriculum_logger(venv) -> list:
    """With a curriculum, a callback that logs its level (``curriculum/level``) and the level's
    counts at every rollout's end, to TensorBoard; none otherwise."""
    from stable_baselines3.common.callbacks import BaseCallback

    while hasattr(venv, "venv"):  # below VecMonitor and VecNormalize
        venv = venv.venv
    progress = getattr(venv, "progress", None)
    if progress is None:
        return []

    class CurriculumLevel(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            self.logger.record("curriculum/level", progress.level)
            self.logger.record("curriculum/episodes", progress.episodes)
            self.logger.record("curriculum/confined_fraction", progress.confined / max(1, progress.episodes))

    return [CurriculumLevel()]


def _save_checkpoint(run: _Run, tag: str | None, steps: int | None = None,
                     snapshot: tuple[bytes, dict] | None = None) -> None:
    """A checkpoint under CheckpointCallback's names (``model_<steps>_steps.zip``, by default at the
    model's step count), each file written whole and the model last (``--resume`` looks for the
    model): the model as it is now, or a ``snapshot`` (its zip and training state) taken at the
    start of a rollout. PPO's carries its training state (:mod:`baselines.training_state`), SAC's
    its replay buffer. ``tag`` says why on stdout."""
    from baselines.training_state import capture, model_bytes, supports_exact_resume, write_state

    model, ckpt_dir = run.model, run.checkpoints
    steps = model.num_timesteps if steps is None else steps
    if snapshot is None and supports_exact_resume(model):
        snapshot = (model_bytes(model), capture(model, run.eval_env))
    normalize = model.get_vec_normalize_env()
    if normalize is not None:
        with written_atomically(os.path.join(ckpt_dir, f"model_vecnormalize_{steps}_steps.pkl")) as tmp:
            if snapshot is None:
                normalize.save(tmp)
            else:  # the statistics of the snapshot's moment (VecNormalize.save pickles the same way)
                with open(tmp, "wb") as f:
                    f.write(next(layer["state"] for layer in snapshot[1]["env"] if layer["kind"] == "normalize"))
    if run.has_replay_buffer:
        with written_atomically(os.path.join(ckpt_dir, f"model_replay_buffer_{steps}_steps.pkl")) as tmp:
            model.save_replay_buffer(tmp)
    if snapshot is not None:
        write_state(os.path.join(ckpt_dir, f"model_state_{steps}_steps.pkl"), snapshot[1])
    with written_atomically(os.path.join(ckpt_dir, f"model_{steps}_steps.zip")) as tmp:
        if snapshot is None:
            model.save(tmp)
        else:
            with open(tmp, "wb") as f:
                f.write(snapshot[0])
    if tag is not None:
        print(f"\n{tag}: checkpoint at {steps} steps in {ckpt_dir}; continue with --resume {run.run_dir}")


def _save_interrupted(run: _Run) -> None:
    """On an interrupt: PPO's snapshot of the rollout in progress (its start), so that the resumed
    run is exact; SAC's model as it is; nothing when a checkpoint of that name exists."""
    steps, snapshot = run.snapshot if run.snapshot is not None else (run.model.num_timesteps, None)
    if os.path.exists(os.path.join(run.checkpoints, f"model_{steps}_steps.zip")):  # never rewrite finished work
        print(f"\ninterrupted: continue with --resume {run.run_dir} (from its last checkpoint)")
        return
    _save_checkpoint(run, "interrupted", steps=steps, snapshot=snapshot)


def _learn(run: _Run, callbacks, progress: bool) -> None:
    """The checkpointed loop: an interrupt (Ctrl-C, SIGTERM) writes a checkpoint before it ends
    the run; a finished run writes ``model.zip`` (+ ``vecnormalize.pkl``) and a last checkpoint."""
    model = run.model
    previous = signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        model.learn(total_timesteps=run.total - run.done, callback=callbacks,
                    reset_num_timesteps=run.resumed_from is None, progress_bar=progress, tb_log_name="run")
    except KeyboardInterrupt:
        _save_interrupted(run)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    _save_final(run)
    _save_checkpoint(run, "finished")



def _save_final(run: _Run) -> None:
    """The final ``model.zip`` (+ ``vecnormalize.pkl``), each written whole."""
    model = run.model
    if model.get_vec_normalize_env() is not None:
        with written_atomically(os.path.join(run.run_dir, "vecnormalize.pkl")) as tmp:
            model.get_vec_normalize_env().save(tmp)
    with written_atomically(os.path.join(run.run_dir, "model.zip")) as tmp:
        model.save(tmp)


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
