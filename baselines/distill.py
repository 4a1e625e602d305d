"""Distil the planning leader into a feedforward SB3 policy (MlpPolicy or EgocentricPolicy), DAgger-style.

``python -m baselines.distill --save model.zip`` (the defaults are the distill stage of the recipe
``baselines/recipes/ppo_distilled.yml``, the student the shipped ``baselines/models/ppo_case1.zip``;
``confine train --recipe ppo_distilled`` runs the whole recipe, the student trained first)

Each iteration plays a batch of episodes of the student's env (the teacher plays iteration 0),
from initial balls spread over ``--radii``, and asks the teacher for its action in every state the
student visits while the episode is still confined (DAgger: the states come from the learner, the
labels from the expert). The teacher is the planner (with a ``constant`` perturbation) around the
current student (expert iteration), or with ``--teacher base`` around the fixed
``--teacher-base``. The student's deterministic action (the Gaussian mean, which SB3's
``predict(..., deterministic=True)`` returns after clipping) is regressed on the labels of the
last ``--window`` iterations with a mean squared error. After each iteration the student is
scored on selection draws (seed ``--selection-seed``, disjoint from training and from the
evaluation seed 2,000,000) and the best one is kept.

Interrupt-safe: each iteration's data, student and score are written to ``--out`` before the
next begins, and a rerun with the same ``--out`` resumes after the last finished iteration.
A student with several leaders (a shared policy such as ``ppo_m3``) works the same way: the
teacher plans every leader of a lane together, and each (lane, leader) is one row of the data.
Each radius group's draws and its teacher's perturbations come from ``[seed, iteration, group]``
alone, so ``--workers`` processes, which collect the groups side by side, change the wall time and
nothing else.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import NamedTuple  # noqa: E402

import numpy as np  # noqa: E402

from baselines.atomic import append_jsonl, read_jsonl, write_text_atomically, written_atomically  # noqa: E402
from baselines.run_lock import run_folder_lock  # noqa: E402

TEACHER_BASE = os.path.join("baselines", "models", "ppo_case1.zip")
# The planner's defaults but for the family: a pulse (+u then -u) averages out under regression.
TEACHER_OPTIONS = ["noise=constant"]


def collect(scenario, teacher, student, lanes: int, radius: float, rng: np.random.Generator,
            use_teacher: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One group of ``lanes`` episodes from the ball of ``radius``, drawn from ``rng``: the states
    ``(n, D)`` the acting policy (the student, or the teacher if ``use_teacher``) visits while
    confined, the teacher's actions ``(n, 2)`` and whether the teacher's action differs from its
    base policy's there ``(n,)``. With M leaders each (lane, leader) is a row, as the shared
    policy sees it: the teacher plans all M leaders of a lane together."""
    from confine_env.core.engine import BatchEngine
    from confine_env.core.policy import leader_actions

    engine = BatchEngine(scenario, lanes)
    engine.reset(np.arange(lanes), [rng] * lanes, {"init_radius": radius})
    alive = engine.confined.copy()
    states, labels, corrected, state = [], [], [], None
    start = np.ones(lanes, dtype=bool)
    for _ in range(scenario.max_steps):
        obs = engine.observe()  # (B, M, D)
        label, state = leader_actions(teacher, obs, state, start, engine, alive)  # (B, M, 2)
        start[:] = False
        states.append(obs[alive].reshape(-1, obs.shape[-1]))
        labels.append(label[alive].reshape(-1, 2))
        base = _deterministic_actions(teacher.rollout_base, states[-1])
        corrected.append(np.abs(labels[-1] - base).max(axis=1) > 1e-4)
        action = label if use_teacher else leader_actions(student, obs, None, start)[0]
        res = engine.step(action)
        alive &= engine.confined & ~res.terminated
        if not alive.any():
            break
    return np.concatenate(states), np.concatenate(labels).astype(np.float32), np.concatenate(corrected)


def _deterministic_actions(policy, rows: np.ndarray) -> np.ndarray:
    """A policy's deterministic actions ``(n, 2)`` for observation rows ``(n, D)``: through its
    numpy copy where it has one, else through ``predict``."""
    if hasattr(policy, "actions"):
        return policy.actions(rows)
    return np.asarray(policy.predict(rows, deterministic=True)[0], dtype=np.float64)


@dataclass(frozen=True)
class GroupJob:
    """One radius group of an iteration's collection: everything a worker process needs."""

    scenario: object
    student: str  # the student's weights (.zip); in expert iteration the teacher plans around it too
    teacher_base: str | None  # the fixed model a base teacher plans around; None: expert iteration
    options: dict
    lanes: int
    radius: float
    seed: int
    iteration: int
    group: int
    use_teacher: bool


def run_group(job: GroupJob) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`collect` for one :class:`GroupJob`. Its draws and its teacher's perturbations come
    from ``[seed, iteration, group]`` alone, so a group's data do not depend on the other groups
    or on how many processes share them."""
    import torch
    from stable_baselines3 import PPO

    from agents.numpy_policy import NumpyMlpPolicy
    from agents.planning import PlanningLeader
    from agents.sb3 import SB3Policy, load_sb3_policy

    torch.set_num_threads(1)
    model = PPO.load(job.student, device="cpu")
    base = SB3Policy(model) if job.teacher_base is None else load_sb3_policy(job.teacher_base)
    key = [job.seed, job.iteration, job.group]
    planner_seed = int(np.random.SeedSequence(key + [1]).generate_state(1)[0])
    teacher = PlanningLeader(base, job.scenario, seed=planner_seed, **job.options)
    student = NumpyMlpPolicy.from_sb3(model) or SB3Policy(model)  # the numpy copy is faster, where there is one
    return collect(job.scenario, teacher, student, job.lanes, job.radius, np.random.default_rng(key), job.use_teacher)


class FitOptions(NamedTuple):
    """The regression's settings: Adam at learning rate ``lr`` over ``epochs`` passes in minibatches
    of ``batch`` samples, shuffled from ``seed``, on ``threads`` torch threads."""

    epochs: int = 20
    lr: float = 3e-4
    batch: int = 4096
    seed: int = 0
    threads: int = 1


def fit(model, states: np.ndarray, labels: np.ndarray, weights: np.ndarray, options: FitOptions) -> float:
    """Regress the policy's mean action on ``labels``, sample ``i`` weighted by ``weights[i]``;
    returns the last epoch's weighted mean loss."""
    import torch

    saved = torch.get_num_threads()
    torch.set_num_threads(options.threads)
    try:
        return _fit(model, states, labels, weights, options)
    finally:
        torch.set_num_threads(saved)


def _fit(model, states: np.ndarray, labels: np.ndarray, weights: np.ndarray, options: FitOptions) -> float:
    import torch

    epochs, lr, batch, seed = options.epochs, options.lr, options.batch, options.seed
    torch.manual_seed(seed)
    policy = model.policy
    # the actor only; the mean comes from the policy's own distribution, so a policy that transforms
    # its input or its action (EgocentricPolicy's leader frame) is regressed as it acts
    params = list(policy.mlp_extractor.policy_net.parameters()) + list(policy.action_net.parameters())
    optimizer = torch.optim.Adam(params, lr=lr)
    x, y = torch.as_tensor(states, dtype=torch.float32), torch.as_tensor(labels, dtype=torch.float32)
    w = torch.as_tensor(weights / weights.mean(), dtype=torch.float32)
    gen = torch.Generator().manual_seed(seed)
    loss_value = float("nan")
    for _ in range(epochs):
        order, total = torch.randperm(len(x), generator=gen), 0.0
        for i in range(0, len(x), batch):
            idx = order[i:i + batch]
            mean = policy.get_distribution(x[idx]).distribution.mean
            loss = (w[idx] * ((mean.clamp(-1.0, 1.0) - y[idx]) ** 2).sum(dim=1)).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
        loss_value = total / len(x)
    return loss_value


def select_score(scenario, model_path: str, samples: int, radius: float, seed: int) -> float:
    from agents.sb3 import load_sb3_policy
    from confine_env.analysis.roa import confinement_probability

    return confinement_probability(scenario, load_sb3_policy(model_path), radius, samples, seed).fraction


DEFAULTS_RECIPE = "ppo_distilled"  # the argument defaults are this recipe's distill stage


def _defaults() -> dict:
    """The options of :data:`DEFAULTS_RECIPE`'s distill stage, the student the shipped Case 1 model
    (the recipe's is its own first stage)."""
    from baselines.recipe_schema import load_recipe

    options = dict(load_recipe(DEFAULTS_RECIPE).stage("distill").options)
    options["student"] = TEACHER_BASE
    options.setdefault("planner", None)
    return options


def argv_of(options: dict) -> list[str]:
    """The command-line arguments of ``options`` (argument names with ``_``, as in a recipe)."""
    argv = []
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        if value is None:
            continue
        if key == "planner":
            argv += [a for option in value for a in (flag, option)]
        elif isinstance(value, list):
            argv += [flag, *map(str, value)]
        else:
            argv += [flag, str(value)]
    return argv


def build_parser() -> argparse.ArgumentParser:
    d = _defaults()
    p = argparse.ArgumentParser(prog="python -m baselines.distill", description=__doc__.splitlines()[0])
    p.add_argument("--teacher", choices=["student", "base"], default=d["teacher"],
                   help="the planner corrects the current student (expert iteration) or the fixed --teacher-base")
    p.add_argument("--teacher-base", default=d["teacher_base"], help="the model a --teacher base planner corrects")
    p.add_argument("--student", default=d["student"], help="initial student weights (an SB3 PPO model)")
    p.add_argument("--iterations", type=int, default=d["iterations"])
    p.add_argument("--lanes-per-radius", type=int, default=d["lanes_per_radius"])
    p.add_argument("--radii", type=float, nargs="+", default=d["radii"])
    p.add_argument("--horizon", type=float, default=d["horizon"], help="episode length of the collection runs [time]")
    p.add_argument("--epochs", type=int, default=d["epochs"])
    p.add_argument("--window", type=int, default=d["window"],
                   help="fit on the data of the last WINDOW iterations only (0: all of them, DAgger's aggregate)")
    p.add_argument("--lr", type=float, default=d["lr"])
    p.add_argument("--batch", type=int, default=d["batch"])
    p.add_argument("--fit-threads", type=int, default=d["fit_threads"],
                   help="torch threads of the regression (docs/planning.md has their cost)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=d["workers"],
                   help="processes that collect the radius groups (the data do not depend on it)")
    p.add_argument("--planner", action="append", metavar="KEY=VALUE", default=d["planner"],
                   help="the teacher's planner options (default: " + " ".join(TEACHER_OPTIONS) + ")")
    p.add_argument("--correction-weight", type=float, default=d["correction_weight"],
                   help="extra weight of the states where the teacher corrects its base policy")
    p.add_argument("--selection-seed", type=int, default=d["selection_seed"])
    p.add_argument("--selection-samples", type=int, default=d["selection_samples"])
    p.add_argument("--selection-radius", type=float, default=d["selection_radius"])
    p.add_argument("--out", default="results/distill")
    p.add_argument("--save", default=None, help="copy the selected student here (a .zip)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with run_folder_lock(args.out, "distill"):  # one distillation per folder
        return _distill(args)


def _distill(args: argparse.Namespace) -> int:
    import torch
    from stable_baselines3 import PPO

    from agents.planning import parse_planner_options
    from agents.sb3 import model_env_kwargs
    from confine_env.core.scenarios import make_scenario

    torch.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    env_kwargs = model_env_kwargs(args.student)
    scenario = make_scenario("case1", **env_kwargs, horizon=args.horizon)
    full = make_scenario("case1", **env_kwargs)
    options = parse_planner_options(TEACHER_OPTIONS if args.planner is None else args.planner)
    log_path = os.path.join(args.out, "log.jsonl")
    log = read_jsonl(log_path) if os.path.exists(log_path) else []
    model = PPO.load(args.student if not log else os.path.join(args.out, f"student_{len(log) - 1}.zip"), device="cpu")
    saved = [np.load(os.path.join(args.out, f"data_{i}.npz")) for i in range(len(log))]
    data = _Data([d["states"] for d in saved], [d["labels"] for d in saved], [d["corrected"] for d in saved])
    run = _RunLog(log, log_path, begin=time.time() - (log[-1]["elapsed_s"] if log else 0.0))
    pool = _Pool(args.workers)
    try:
        _iterate(args, model, (scenario, full), options, data, run, pool)
    finally:
        pool.close()
    # over a longer --out log, the first --iterations only: what a run of that length would select
    best = max(range(min(len(log), args.iterations)), key=lambda i: log[i]["selection"])
    print(f"selected iteration {best}: selection score {log[best]['selection']:.3f}")
    if args.save:
        with written_atomically(args.save) as tmp:
            shutil.copy(os.path.join(args.out, f"student_{best}.zip"), tmp)
        _write_config(os.path.splitext(args.save)[0] + ".config.yml", env_kwargs, args, log[best])
    return 0


@dataclass
class _Data:
    """The collected samples, one array per iteration."""

    states: list
    labels: list
    corrected: list


@dataclass
class _RunLog:
    """The finished iterations' rows, the log file they are appended to, and the run's start time
    (the time before a resume included)."""

    rows: list
    path: str
    begin: float


def _iterate(args, model, scenarios, options, data: _Data, run: _RunLog, pool) -> None:
    """The iterations after the last finished one: collect (on ``scenarios[0]``, the collection
    horizon), fit, save, score (on ``scenarios[1]``, the full task), log."""
    scenario, full = scenarios
    states, labels, corrected = data.states, data.labels, data.corrected
    log, log_path, begin = run.rows, run.path, run.begin
    for it in range(len(log), args.iterations):
        t0 = time.time()
        current = args.student if it == 0 else os.path.join(args.out, f"student_{it - 1}.zip")
        jobs = [GroupJob(scenario, current, args.teacher_base if args.teacher == "base" else None, options,
                         args.lanes_per_radius, radius, args.seed, it, g, it == 0)
                for g, radius in enumerate(args.radii)]
        parts = pool.map(run_group, jobs)
        s, a, c = (np.concatenate([part[i] for part in parts]) for i in range(3))
        with written_atomically(os.path.join(args.out, f"data_{it}.npz")) as tmp:
            np.savez(tmp, states=s, labels=a, corrected=c)
        states.append(s)
        labels.append(a)
        corrected.append(c)
        t1 = time.time()
        recent = slice(-args.window if args.window else None, None)
        weights = 1.0 + args.correction_weight * np.concatenate(corrected[recent])
        loss = fit(model, np.concatenate(states[recent]), np.concatenate(labels[recent]), weights,
                   FitOptions(args.epochs, args.lr, args.batch, args.seed + it, args.fit_threads))
        path = os.path.join(args.out, f"student_{it}.zip")
        with written_atomically(path) as tmp:
            model.save(tmp)
        t2 = time.time()
        score = select_score(full, path, args.selection_samples, args.selection_radius, args.selection_seed)
        row = {"iteration": it, "samples": int(sum(len(x) for x in states)), "corrected": float(c.mean()),
               "loss": loss, "selection": score,
               "collect_s": t1 - t0, "fit_s": t2 - t1, "select_s": time.time() - t2, "elapsed_s": time.time() - begin}
        log.append(row)
        append_jsonl(log_path, row)  # last: an iteration counts as done once its files are whole
        print(json.dumps(row), flush=True)


class _Pool:
    """``map`` in this process (one worker) or over spawned worker processes kept for the run."""

    def __init__(self, workers: int):
        self.executor = None
        if workers > 1:
            from baselines.worker_pool import process_pool

            self.executor = process_pool(workers)

    def map(self, fn, jobs: list) -> list:
        return list(map(fn, jobs) if self.executor is None else self.executor.map(fn, jobs))

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown()


def _write_config(path: str, env_kwargs: dict, args: argparse.Namespace, selected: dict) -> None:
    """The saved student's ``<model>.config.yml``: the env options it acts in (read by
    :func:`agents.sb3.model_env_kwargs`) and how it was made."""
    import yaml

    from agents.sb3 import play_options
    from confine_env import registered_id

    config = {"algo": "ppo", "made_by": "python -m baselines.distill",
              "env_id": registered_id(play_options(env_kwargs)),
              "hyperparams": {"env_kwargs": env_kwargs},
              "distill": {k: v for k, v in vars(args).items() if k not in ("out", "save")},
              "selected": selected}
    write_text_atomically(path, yaml.safe_dump(config, sort_keys=False))


if __name__ == "__main__":
    raise SystemExit(main())
