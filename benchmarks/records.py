"""Records of the runs behind published numbers: what ran, on what, and what it gave.

A record is a JSON object with the command, the commit, the date, the processor and the library
versions (:func:`provenance`), plus the run's own numbers. The docs' tables are rendered from
the records in ``results/records/`` by ``tools/render_records.py``; nothing there is typed by hand.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "results" / "records"


def cpu_name() -> str:
    """The processor's model name (``/proc/cpuinfo``), or what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance(command: str) -> dict:
    """The command, the commit (``None`` outside a git checkout) and whether tracked files differed
    from it, today's date, the processor and the versions that decide the numbers."""
    import numba
    import numpy as np

    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT,
                                check=False).stdout.strip() or None
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                                    text=True, cwd=ROOT, check=False).stdout.strip())
    except OSError:
        commit, dirty = None, None
    return {"command": command, "commit": commit, "uncommitted_changes": dirty,
            "date": datetime.date.today().isoformat(), "processor": cpu_name(), "cores": os.cpu_count(),
            "python": sys.version.split()[0], "numpy": np.__version__, "numba": numba.__version__}


def write_record(path: str | os.PathLike, record: dict) -> None:
    """Write ``record`` as JSON through a temporary file and a rename, so that a kill leaves the
    old record or the new one, never half of one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(record, indent=1, default=str) + "\n")
    os.replace(tmp, path)
