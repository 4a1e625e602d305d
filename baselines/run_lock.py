"""One process at a time in a run folder.

Two processes training, distilling or searching into one folder would interleave their
checkpoints, data and logs, and the result would be neither run. That happens by mistake (the
same command in two terminals) and after a kill: a parent such as ``python -m
baselines.multi_seed`` that is SIGKILLed leaves its ``confine train`` children going, and its
rerun would start a second trainer beside each. So every long command holds an exclusive lock on
``<folder>/.<name>.lock`` while it writes there; the operating system releases it when the process
ends, however it ends, so a stale lock cannot stay behind. A second command on a folder in use
stops at once with :class:`RunFolderInUse`, naming the process that holds it.

The lock is ``fcntl.flock`` (POSIX). Where there is no ``fcntl`` (Windows), nothing is locked.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

try:
    import fcntl
except ImportError:  # Windows: no flock
    fcntl = None

__all__ = ["RunFolderInUse", "run_folder_lock"]


class RunFolderInUse(RuntimeError):
    """Another live process holds the run folder's lock."""


@contextmanager
def run_folder_lock(folder: str | os.PathLike, name: str) -> Iterator[None]:
    """Hold ``folder/.{name}.lock`` (made if missing) for the block, or raise :class:`RunFolderInUse`.

    Nested commands use other names (a recipe holds ``recipe``, its train stage ``train``), so that
    one process does not lock itself out."""
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f".{name}.lock")
    if fcntl is None:
        yield
        return
    with open(path, "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "another process"
            raise RunFolderInUse(f"{folder} is in use by {holder}; wait for it to end, or stop it, "
                                 "then run the command again (it resumes)") from None
        f.seek(0)
        f.truncate()
        f.write(f"process {os.getpid()}")
        f.flush()
        try:
            yield
        finally:
            f.seek(0)
            f.truncate()  # the lock itself goes with the file's closing
