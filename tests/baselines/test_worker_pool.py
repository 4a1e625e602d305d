"""baselines.worker_pool: a pool's workers end when the process that started it is killed."""

from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from baselines.worker_pool import process_pool

ROOT = Path(__file__).resolve().parents[2]

PARENT = """
import os, sys, time
from baselines.worker_pool import process_pool

def job(path):
    with open(path + ".tmp", "w") as f:
        f.write(str(os.getpid()))
    os.replace(path + ".tmp", path)
    time.sleep(120)  # a long job, still running when the parent is killed

if __name__ == "__main__":
    pool = process_pool(int(sys.argv[2]), sys.argv[3])
    for _ in range(int(sys.argv[2])):
        pool.submit(job, sys.argv[1] + str(_))
    time.sleep(300)
"""


def _running(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie, ended and not yet reaped, is not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="reads process states from /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
@pytest.mark.parametrize("start_method", ["spawn", "fork"])
def test_the_workers_end_when_their_parent_is_killed(tmp_path, sig, start_method):
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    parent = subprocess.Popen([sys.executable, str(script), str(tmp_path / "pid"), "2", start_method], env=env)
    try:
        files = [tmp_path / f"pid{i}" for i in range(2)]
        deadline = time.time() + 60
        while not all(f.exists() for f in files):
            assert time.time() < deadline and parent.poll() is None, "the workers did not start"
            time.sleep(0.05)
        workers = [int(f.read_text()) for f in files]
        assert all(_running(w) for w in workers)
        parent.send_signal(sig)
        parent.wait(timeout=10)
        deadline = time.time() + 10  # their jobs would run 120 s more
        while any(_running(w) for w in workers) and time.time() < deadline:
            time.sleep(0.05)
        assert not any(_running(w) for w in workers), "a worker outlived its parent"
    finally:
        parent.kill()
        for f in tmp_path.glob("pid*"):
            try:
                os.kill(int(f.read_text()), signal.SIGKILL)
            except (ProcessLookupError, ValueError):
                pass


def test_a_pool_still_returns_its_results():
    with process_pool(2) as pool:
        assert list(pool.map(abs, [-1, 2, -3])) == [1, 2, 3]


def test_a_pool_needs_a_worker():
    with pytest.raises(ValueError, match="workers must be at least 1, got 0"):
        process_pool(0)


# the ways to start worker processes that would not watch their parent
POOL_NAMES = {"ProcessPoolExecutor", "Pool", "Process"}
POOL_MODULES = {"concurrent.futures", "concurrent.futures.process", "multiprocessing", "multiprocessing.pool"}


def _pool_uses(source: str) -> list[int]:
    """Lines that import a pool or process class, or name one through its module (any alias)."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.module in POOL_MODULES:
            lines += [node.lineno for alias in node.names if alias.name in POOL_NAMES]
        elif isinstance(node, ast.Attribute) and node.attr in POOL_NAMES:
            lines.append(node.lineno)  # multiprocessing.Pool(...), ctx.Process(...), futures.ProcessPoolExecutor
    return lines


@pytest.mark.parametrize("source", [
    "from concurrent.futures import ProcessPoolExecutor as PPE",
    "from concurrent.futures import ProcessPoolExecutor\nf = functools.partial(ProcessPoolExecutor, 2)",
    "import multiprocessing\np = multiprocessing.get_context('spawn').Process(target=print)",
    "import multiprocessing as mp\npool = mp.Pool(2)",
    "import concurrent.futures as cf\npool = cf.ProcessPoolExecutor(2)",
])
def test_the_check_finds_a_pool_however_it_is_named(source):
    assert _pool_uses(source)


def test_no_module_starts_a_process_pool_of_its_own():
    """Every pool of worker processes is made by process_pool, so none outlives a killed run."""
    offenders = []
    for folder in ("confine_env", "agents", "baselines", "benchmarks", "tools"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if path.name != "worker_pool.py":
                offenders += [f"{path.relative_to(ROOT)}:{line}" for line in _pool_uses(path.read_text())]
    assert offenders == []
