"""Distil the planning leader into a plain feedforward policy, DAgger-style.

``python -m baselines.distill --save baselines/models/ppo_distilled.zip`` (the defaults are the
shipped recipe of ``docs/planning.md``: the student starts from ``baselines/models/ppo_case1.zip``)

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
Training draws come from ``numpy.random.default_rng([seed, iteration, group])``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

TEACHER_BASE = os.path.join("baselines", "models", "ppo_case1.zip")
# The planner's defaults but for the family: a pulse (+u then -u) averages out under regression.
TEACHER_OPTIONS = ["noise=constant"]


def collect(scenario, teacher, student, lanes_per_radius: int, radii: list[float], seed: int, iteration: int,
            use_teacher: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States ``(n, D)`` the acting policy visits while confined, the teacher's actions ``(n, 2)``
    and whether the teacher's action differs from its base policy's there ``(n,)``."""
    from confine_env.engine import BatchEngine

    n = lanes_per_radius * len(radii)
    engine = BatchEngine(scenario, n)
    for g, radius in enumerate(radii):
        rng = np.random.default_rng([seed, iteration, g])
        lanes = np.arange(g * lanes_per_radius, (g + 1) * lanes_per_radius)
        engine.reset(lanes, [rng] * lanes_per_radius, {"init_radius": radius})
    alive = engine.confined.copy()
    states, labels, corrected, state = [], [], [], None
    start = np.ones(n, dtype=bool)
    for _ in range(scenario.max_steps):
        obs = engine.observe()[:, 0]
        teacher.bind(engine, alive)
        label, state = teacher.predict(obs, state=state, episode_start=start)
        start[:] = False
        states.append(obs[alive])
        labels.append(np.asarray(label)[alive])
        base = teacher.rollout_base.actions(obs[alive])
        corrected.append(np.abs(labels[-1] - base).max(axis=1) > 1e-4)
        action = label if use_teacher else student.actions(obs)
        res = engine.step(action)
        alive &= engine.confined & ~res.terminated
        if not alive.any():
            break
    return np.concatenate(states), np.concatenate(labels).astype(np.float32), np.concatenate(corrected)


def fit(model, states: np.ndarray, labels: np.ndarray, weights: np.ndarray, epochs: int, lr: float, batch: int,
        seed: int) -> float:
    """Regress the policy's mean action on ``labels``, sample ``i`` weighted by ``weights[i]``;
    returns the last epoch's weighted mean loss."""
    import torch

    torch.manual_seed(seed)
    policy = model.policy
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
            features = policy.extract_features(x[idx], policy.pi_features_extractor)
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
            loss = (w[idx] * ((mean.clamp(-1.0, 1.0) - y[idx]) ** 2).sum(dim=1)).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
        loss_value = total / len(x)
    return loss_value


def select_score(scenario, model_path: str, samples: int, radius: float, seed: int) -> float:
    from agents.sb3 import load_sb3_policy
    from confine_env.roa import confinement_probability

    return confinement_probability(scenario, load_sb3_policy(model_path), radius, samples, seed).fraction


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m baselines.distill", description=__doc__.splitlines()[0])
    p.add_argument("--teacher", choices=["student", "base"], default="student",
                   help="the planner corrects the current student (expert iteration) or the fixed --teacher-base")
    p.add_argument("--teacher-base", default=TEACHER_BASE, help="the model a --teacher base planner corrects")
    p.add_argument("--student", default=TEACHER_BASE, help="initial student weights (an SB3 PPO model)")
    p.add_argument("--iterations", type=int, default=44)
    p.add_argument("--lanes-per-radius", type=int, default=128)
    p.add_argument("--radii", type=float, nargs="+", default=[0.3, 0.4, 0.5, 0.6, 0.7, 0.8])
    p.add_argument("--horizon", type=float, default=20.0, help="episode length of the collection runs [time]")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--window", type=int, default=4,
                   help="fit on the data of the last WINDOW iterations only (0: all of them, DAgger's aggregate)")
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--batch", type=int, default=4096)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--planner", action="append", metavar="KEY=VALUE", default=None,
                   help="the teacher's planner options (default: " + " ".join(TEACHER_OPTIONS) + ")")
    p.add_argument("--correction-weight", type=float, default=0.0,
                   help="extra weight of the states where the teacher corrects its base policy")
    p.add_argument("--selection-seed", type=int, default=4_000_000)
    p.add_argument("--selection-samples", type=int, default=400)
    p.add_argument("--selection-radius", type=float, default=0.5)
    p.add_argument("--out", default="results/distill")
    p.add_argument("--save", default=None, help="copy the selected student here (a .zip)")
    args = p.parse_args(argv)

    import torch
    from stable_baselines3 import PPO

    from agents.numpy_policy import NumpyMlpPolicy
    from agents.planning import PlanningLeader, parse_planner_options
    from agents.sb3 import SB3Policy, load_sb3_policy, model_env_kwargs
    from confine_env.scenarios import make_scenario

    torch.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    env_kwargs = model_env_kwargs(args.student)
    scenario = make_scenario("case1", **env_kwargs, horizon=args.horizon)
    full = make_scenario("case1", **env_kwargs)
    options = parse_planner_options(TEACHER_OPTIONS if args.planner is None else args.planner)
    teacher = PlanningLeader(load_sb3_policy(args.teacher_base), scenario, seed=args.seed, **options)
    log_path = os.path.join(args.out, "log.jsonl")
    log = [json.loads(line) for line in open(log_path)] if os.path.exists(log_path) else []
    model = PPO.load(args.student if not log else os.path.join(args.out, f"student_{len(log) - 1}.zip"), device="cpu")
    data = [np.load(os.path.join(args.out, f"data_{i}.npz")) for i in range(len(log))]
    states, labels, corrected = [d["states"] for d in data], [d["labels"] for d in data], [d["corrected"] for d in data]
    begin = time.time() - (log[-1]["elapsed_s"] if log else 0.0)
    for it in range(len(log), args.iterations):
        t0 = time.time()
        if args.teacher == "student":  # expert iteration: the planner corrects the student it teaches
            teacher = PlanningLeader(SB3Policy(model), scenario, seed=args.seed + it, **options)
        s, a, c = collect(scenario, teacher, NumpyMlpPolicy.from_sb3(model), args.lanes_per_radius, args.radii,
                          args.seed, it, use_teacher=it == 0)
        np.savez(os.path.join(args.out, f"data_{it}.npz"), states=s, labels=a, corrected=c)
        states.append(s)
        labels.append(a)
        corrected.append(c)
        t1 = time.time()
        recent = slice(-args.window if args.window else None, None)
        weights = 1.0 + args.correction_weight * np.concatenate(corrected[recent])
        loss = fit(model, np.concatenate(states[recent]), np.concatenate(labels[recent]), weights, args.epochs,
                   args.lr, args.batch, args.seed + it)
        path = os.path.join(args.out, f"student_{it}.zip")
        model.save(path)
        t2 = time.time()
        score = select_score(full, path, args.selection_samples, args.selection_radius, args.selection_seed)
        row = {"iteration": it, "samples": int(sum(len(x) for x in states)), "corrected": float(c.mean()),
               "loss": loss, "selection": score,
               "collect_s": t1 - t0, "fit_s": t2 - t1, "select_s": time.time() - t2, "elapsed_s": time.time() - begin}
        log.append(row)
        with open(log_path, "a") as f:
            f.write(json.dumps(row) + "\n")
        print(json.dumps(row), flush=True)
    best = max(range(len(log)), key=lambda i: log[i]["selection"])
    print(f"selected iteration {best}: selection score {log[best]['selection']:.3f}")
    if args.save:
        shutil.copy(os.path.join(args.out, f"student_{best}.zip"), args.save)
        _write_config(os.path.splitext(args.save)[0] + ".config.yml", env_kwargs, args, log[best])
    return 0


def _write_config(path: str, env_kwargs: dict, args: argparse.Namespace, selected: dict) -> None:
    """The saved student's ``<model>.config.yml``: the env options it acts in (read by
    :func:`agents.sb3.model_env_kwargs`) and how it was made."""
    import yaml

    config = {"algo": "ppo", "made_by": "python -m baselines.distill", "hyperparams": {"env_kwargs": env_kwargs},
              "distill": {k: v for k, v in vars(args).items() if k not in ("out", "save")},
              "selected": selected}
    with open(path, "w") as f:
        yaml.safe_dump(config, f, sort_keys=False)


if __name__ == "__main__":
    raise SystemExit(main())
