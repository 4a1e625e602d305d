"""baselines.run_lock: one process at a time in a run folder, and no lock left by a killed one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from baselines.run_lock import RunFolderInUse, run_folder_lock

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="flock is POSIX")

HOLDER = """
import sys, time
from baselines.run_lock import run_folder_lock
with run_folder_lock(sys.argv[1], sys.argv[2]):
    print("holding", flush=True)
    time.sleep(120)
"""


def _holder(folder: Path, name: str) -> subprocess.Popen:
    """A process that holds ``folder``'s lock ``name`` until it is killed."""
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder), name], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.stdout.readline().strip() == "holding"
    return proc


def test_a_second_process_is_refused_and_told_who_holds_the_folder(tmp_path):
    holder = _holder(tmp_path, "train")
    try:
        with pytest.raises(RunFolderInUse, match=rf"{tmp_path} is in use by process {holder.pid}; wait for it"):
            with run_folder_lock(tmp_path, "train"):
                pass
        with run_folder_lock(tmp_path, "recipe"):  # another name is another lock
            pass
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_holder_leaves_the_folder_free(tmp_path, sig):
    holder = _holder(tmp_path, "train")
    holder.send_signal(sig)
    holder.wait(timeout=10)
    with run_folder_lock(tmp_path, "train"):
        assert (tmp_path / ".train.lock").read_text() == f"process {os.getpid()}"
    assert (tmp_path / ".train.lock").read_text() == ""


def test_the_lock_is_held_for_the_block_only(tmp_path):
    with run_folder_lock(tmp_path, "train"):
        with pytest.raises(RunFolderInUse):  # one process, one name: it would lock itself out
            with run_folder_lock(tmp_path, "train"):
                pass
    with run_folder_lock(tmp_path, "train"):
        pass


def _train(folder):
    from baselines.train import train

    train(resume=str(folder), progress=False)


def _recipe(folder):
    from baselines.recipe import run_recipe

    run_recipe("ppo_case1", 0, run_dir=str(folder), progress=False)


def _distill(folder):
    from baselines.distill import main

    main(["--out", str(folder)])


def _evolve(folder):
    from baselines.evolution import EvolutionSettings, evolve

    evolve(EvolutionSettings(), 0, str(folder), progress=False)


@pytest.mark.parametrize(("name", "command"), [("train", _train), ("recipe", _recipe), ("distill", _distill),
                                               ("evolve", _evolve)])
def test_every_long_command_refuses_a_folder_in_use(tmp_path, name, command):
    """Before it reads or writes anything there: the folder holds nothing but the lock."""
    holder = _holder(tmp_path, name)
    try:
        t0 = time.perf_counter()
        with pytest.raises(RunFolderInUse, match=f"in use by process {holder.pid}"):
            command(tmp_path)
        assert time.perf_counter() - t0 < 30
        assert sorted(p.name for p in tmp_path.iterdir()) == [f".{name}.lock"]
    finally:
        holder.kill()
        holder.wait()


def test_multi_seed_says_why_a_seed_failed(tmp_path):
    """A seed whose folder is in use (a trainer left by an earlier, killed multi_seed) stops the
    run with the trainer's own message, not only its exit status."""
    from baselines.multi_seed import run_dir, train_seed

    holder = _holder(Path(run_dir(str(tmp_path), 3)), "recipe")
    try:
        said = r"seed 3: confine train .* exited with 1; (.|\n)*confine train: .* is in use by process"
        with pytest.raises(RuntimeError, match=said):
            train_seed("ppo_case1", str(tmp_path), 3)
    finally:
        holder.kill()
        holder.wait()
