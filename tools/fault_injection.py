"""Fault injection: long commands SIGKILLed at random moments, resumed, and compared with a run
that was never stopped.

``python tools/fault_injection.py [--kills 10] [--commands train distill suite roa] [--record PATH]``

Each command of :data:`COMMANDS` (a short ``confine train``, ``baselines.distill`` with two
iterations, ``confine evaluate --suite`` on two variants, ``confine roa`` with a planner) first runs
once uninterrupted, in its own folder, and its wall time ``T`` is measured. Then the same command
runs in a fresh folder and its whole process group is SIGKILLed at a moment drawn uniformly in
``(0.1 T, T)``; it is started again, the same way, until ``--kills`` kills have landed, and a last
start runs it to the end. (A start that ends before its kill is a finished attempt: its outputs are
compared, and the next attempt begins in a fresh folder.) For every finished attempt:

* every start exited 0 once it was not killed;
* the outputs (model tensors, distillation data, tables, the region-of-attraction JSON) equal the
  uninterrupted run's, bit for bit;
* the files that were complete when a kill landed (for training: the checkpoints written before
  the first kill) are unchanged at the end and equal the uninterrupted run's.

A resumed ``confine train`` goes on from its last checkpoint with the training state saved beside
it (:mod:`baselines.training_state`: the environments, the random generators and the step counts
at the start of a rollout), so its final model and its model selection's pick must equal the
uninterrupted run's too. The exit code is 1 on any difference, on a start that failed, or when
fewer kills landed than asked.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

TINY_DISTILL = ["--workers", "1", "--fit-threads", "1", "--lanes-per-radius", "8", "--radii", "0.3", "0.5",
                "--horizon", "3.0", "--epochs", "2", "--window", "0", "--selection-samples", "16",
                "--planner", "candidates=4", "--planner", "horizon=0.4"]


def _train(folder: str) -> list[str]:
    return [sys.executable, "-m", "baselines.train_command", "--timesteps", "65536", "--n-envs", "8",
            "--run-dir", folder, "--checkpoint-every", "4096", "--eval-episodes", "2", "--no-progress", "--hyperparams",
            "n_steps=64", "batch_size=256", "n_epochs=1", "--env-kwargs", "horizon=1.0"]


def _distill(folder: str) -> list[str]:
    return [sys.executable, "-m", "baselines.distill", *TINY_DISTILL, "--iterations", "2", "--out", folder,
            "--save", os.path.join(folder, "student.zip")]


def _suite(folder: str) -> list[str]:
    return [sys.executable, "-m", "baselines.evaluate", "baselines/models/ppo_case1.zip", "--suite", "generalization",
            "--variant", "N1", "--variant", "k_x2", "--episodes", "40", "--out", folder]


def _roa(folder: str) -> list[str]:
    return [sys.executable, "-m", "baselines.cli", "roa", "--policy", "plan:open_loop", "--planner",
            "candidates=4", "--planner", "horizon=0.4", "--radius", "0.2", "--radius", "0.4", "--samples", "16",
            "--json", "--no-progress"]


COMMANDS = {"train": _train, "distill": _distill, "suite": _suite, "roa": _roa}


def _weights(path: str) -> dict[str, np.ndarray]:
    from stable_baselines3 import PPO

    return {k: v.numpy() for k, v in PPO.load(path, device="cpu").policy.state_dict().items()}


def _stable_log(path: str) -> list[dict]:
    """The distillation log without its wall times."""
    with open(path) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    return [{k: v for k, v in row.items() if not k.endswith("_s")} for row in rows]


def outputs(command: str, folder: str, stdout: str) -> dict[str, object]:
    """What a finished run of ``command`` produced, as comparable values."""
    if command == "train":
        with open(os.path.join(folder, "best", "selection.json")) as f:
            selection = json.load(f)
        return {"model.zip": _weights(os.path.join(folder, "model.zip")),
                "best/best_model.zip": _weights(os.path.join(folder, "best", "best_model.zip")),
                "best/selection.json": selection}
    if command == "distill":
        found: dict[str, object] = {"student.zip": _weights(os.path.join(folder, "student.zip")),
                                    "log.jsonl": _stable_log(os.path.join(folder, "log.jsonl"))}
        for path in sorted(glob.glob(os.path.join(folder, "data_*.npz"))):
            with np.load(path) as data:
                found[os.path.basename(path)] = {k: data[k] for k in data.files}
        return found
    if command == "suite":
        with open(os.path.join(folder, "table.md")) as f:
            table = f.read()
        with open(os.path.join(folder, "results.jsonl")) as f:
            rows = sorted(f.read().splitlines())
        return {"table.md": table, "results.jsonl": rows}
    return {"stdout": [json.loads(line) for line in stdout.splitlines() if line.startswith("{")]}


def complete_files(command: str, folder: str) -> dict[str, object]:
    """The files of a run in progress that are complete (their final names), as comparable values:
    the work that a kill must not lose or alter."""
    if command == "train":
        from baselines.train import checkpoints

        return {os.path.basename(p): _weights(p) for _, p in checkpoints(folder)}
    if command == "distill":
        found: dict[str, object] = {}
        paths = glob.glob(os.path.join(folder, "data_*.npz")) + glob.glob(os.path.join(folder, "student_*.zip"))
        for path in sorted(paths):
            if path.endswith(".npz"):
                with np.load(path) as data:
                    found[os.path.basename(path)] = {k: data[k] for k in data.files}
            else:
                found[os.path.basename(path)] = _weights(path)
        return found
    if command == "suite" and os.path.exists(os.path.join(folder, "results.jsonl")):
        from baselines.atomic import read_jsonl

        return {f"row {i}": row for i, row in enumerate(read_jsonl(os.path.join(folder, "results.jsonl")))}
    return {}


def differences(a: dict, b: dict, prefix: str = "") -> list[str]:
    """The keys in which two nested values differ (arrays compared bit for bit)."""
    out = []
    for key in sorted(set(a) | set(b)):
        name = f"{prefix}{key}"
        if key not in a or key not in b:
            out.append(f"{name} (only in one)")
        elif isinstance(a[key], dict) and isinstance(b[key], dict):
            out += differences(a[key], b[key], name + "/")
        elif isinstance(a[key], np.ndarray) or isinstance(b[key], np.ndarray):
            x, y = np.asarray(a[key]), np.asarray(b[key])
            if x.shape != y.shape or x.tobytes() != y.tobytes():
                out.append(name)
        elif a[key] != b[key]:
            out.append(name)
    return out


@dataclass
class Attempt:
    """One faulted run of a command, from a fresh folder to its end."""

    kill_moments_s: list[float] = field(default_factory=list)
    complete_at_kill: list[int] = field(default_factory=list)  # complete output files when each kill landed
    starts: int = 0
    failed_starts: list[str] = field(default_factory=list)
    differences: list[str] = field(default_factory=list)
    lost_or_altered: list[str] = field(default_factory=list)
    leftover_temporary_files: int = 0


def _start(argv: list[str], env: dict) -> subprocess.Popen:
    # a process group of its own, so that the kill takes the command's worker processes with it
    return subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=os.setpgrp)


def inject(command: str, out: str, kills: int, rng: np.random.Generator) -> dict:
    """The reference run, then faulted attempts until ``kills`` kills have landed."""
    env = {**os.environ, "PYTHONPATH": ROOT}
    build = COMMANDS[command]
    reference_dir = os.path.join(out, command, "reference")
    shutil.rmtree(os.path.join(out, command), ignore_errors=True)
    os.makedirs(reference_dir)
    t0 = time.perf_counter()
    done = subprocess.run(build(reference_dir), cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"{command}: the uninterrupted run failed:\n{done.stderr[-3000:]}")
    reference = outputs(command, reference_dir, done.stdout)
    reference_files = complete_files(command, reference_dir)

    attempts: list[Attempt] = []
    landed = 0
    while landed < kills:
        folder = os.path.join(out, command, f"faulted_{len(attempts)}")
        os.makedirs(folder)
        attempt, first_kill_files, stdout = Attempt(), None, ""
        while True:
            proc = _start(build(folder), env)
            attempt.starts += 1
            moment = float(rng.uniform(0.1, 1.0) * wall) if landed < kills else None
            try:
                stdout, stderr = proc.communicate(timeout=moment)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.communicate()
                landed += 1
                files = complete_files(command, folder)
                attempt.kill_moments_s.append(round(moment, 2))
                attempt.complete_at_kill.append(len(files))
                if first_kill_files is None:
                    first_kill_files = files
                continue
            if proc.returncode != 0:
                attempt.failed_starts.append(stderr[-2000:])
                break
            break
        if not attempt.failed_starts:
            attempt.differences = differences(reference, outputs(command, folder, stdout))
            if first_kill_files:  # finished work: unchanged since the first kill, and the reference's
                now = complete_files(command, folder)
                kept = {k: now[k] for k in first_kill_files if k in now}
                theirs = {k: reference_files[k] for k in first_kill_files if k in reference_files}
                attempt.lost_or_altered = differences(first_kill_files, kept) + differences(first_kill_files, theirs)
        attempt.leftover_temporary_files = len(glob.glob(os.path.join(folder, "**", "*.tmp*"), recursive=True))
        attempts.append(attempt)
    return {"command": " ".join(os.path.relpath(a, ROOT) if a.startswith(ROOT) else a
                                for a in build(os.path.join("OUT", command))),
            "uninterrupted_wall_s": round(wall, 2), "kills": landed, "attempts": [vars(a) for a in attempts]}


def verdict(command: str, report: dict, kills: int) -> list[str]:
    """What fails the run: failed starts, lost or altered finished work, too few kills, and any
    difference in the outputs."""
    problems = []
    if report["kills"] < kills:
        problems.append(f"{command}: {report['kills']} kills landed, {kills} asked")
    for i, a in enumerate(report["attempts"]):
        if a["failed_starts"]:
            problems.append(f"{command} attempt {i}: a start failed: {a['failed_starts'][0][-500:]}")
        if a["lost_or_altered"]:
            problems.append(f"{command} attempt {i}: finished work lost or altered: {a['lost_or_altered']}")
        if a["differences"]:
            problems.append(f"{command} attempt {i}: outputs differ from the uninterrupted run's: {a['differences']}")
    return problems


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--kills", type=int, default=10, help="kills to land per command")
    p.add_argument("--commands", nargs="+", choices=list(COMMANDS), default=list(COMMANDS))
    p.add_argument("--out", default=os.path.join(ROOT, "runs", "fault_injection"))
    p.add_argument("--seed", type=int, default=0, help="the kill moments' random draws")
    p.add_argument("--record", default=None, help="also write the report as a record here")
    args = p.parse_args(argv)
    from benchmarks.records import provenance, write_record

    start = provenance(" ".join(["python tools/fault_injection.py", *(argv if argv is not None else sys.argv[1:])]))
    rng = np.random.default_rng(args.seed)
    reports, problems = {}, []
    for command in args.commands:
        reports[command] = inject(command, args.out, args.kills, rng)
        problems += verdict(command, reports[command], args.kills)
        r = reports[command]
        final = [a["differences"] == [] for a in r["attempts"]]
        after_work = sum(n > 0 for a in r["attempts"] for n in a["complete_at_kill"])
        print(f"{command}: {r['kills']} kills ({after_work} with finished work on disk) over "
              f"{len(r['attempts'])} attempt(s), "
              f"{sum(a['starts'] for a in r['attempts'])} starts, uninterrupted {r['uninterrupted_wall_s']} s; "
              f"outputs equal to the uninterrupted run's: {final}", flush=True)
    if args.record:
        write_record(args.record, {**start, "kills_per_command": args.kills, "seed": args.seed, "commands": reports,
                                   "problems": problems})
    for line in problems:
        print("FAIL", line)
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
