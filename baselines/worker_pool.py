"""Worker processes that end with the process that started them.

A :class:`~concurrent.futures.ProcessPoolExecutor`'s workers outlive a parent that is killed
(SIGKILL, or SIGTERM, whose default action skips the executor's shutdown): each goes on with the
job it holds, minutes of planner rollouts in a distillation, and the resumed run then shares the
cores with them. Here every worker watches its parent's sentinel, which the operating system
closes when the parent ends however it ends, and exits at once.

With the "fork" start method a worker also holds the sentinel pipes of the workers forked before
it, so the first one sees its parent's end only once the later ones have exited. Each of them
watches too, so all end; a process forked beside the pool without a watcher would keep the
earlier workers alive, which is why "spawn", whose children inherit no other descriptors, is the
default.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from concurrent.futures import ProcessPoolExecutor
from multiprocessing.connection import wait

__all__ = ["process_pool"]


def _exit_with_parent() -> None:
    """Worker initializer: a daemon thread that ends the worker when its parent ends."""
    parent = multiprocessing.parent_process()
    if parent is None:  # not started by multiprocessing: nothing to watch
        return

    def watch() -> None:
        wait([parent.sentinel])
        os._exit(1)  # no cleanup: the job's files are written atomically, and its result has no reader

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def process_pool(workers: int, start_method: str = "spawn") -> ProcessPoolExecutor:
    """A pool of ``workers`` processes (``start_method``: "spawn", fresh interpreters with no
    forked torch or numba state, or "fork") that exit when this process does."""
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(start_method),
                               initializer=_exit_with_parent)
