"""Files that long runs write appear whole or not at all.

Every checkpoint, model, data file and record is written to a temporary file beside its final
path and then renamed onto it (``os.replace``, atomic on POSIX), so a kill mid-write leaves the
previous file, or none, never half of one. The temporary name keeps the extension after a
``.tmp`` (``model_200_steps.tmp.zip`` for ``model_200_steps.zip``): SB3 and numpy, which add an
extension that is missing, write exactly there, and readers that look for the final names
(``model_*_steps.zip``, ``data_*.npz``) never see a leftover. Logs that grow a line at a time
(JSON lines) are appended to instead, and :func:`read_jsonl` drops a last line that a kill cut.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["temporary_name", "written_atomically", "write_text_atomically", "read_jsonl", "append_jsonl"]


def temporary_name(path: str | os.PathLike) -> Path:
    """``dir/name.tmp.ext`` for ``dir/name.ext``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.tmp{path.suffix}")


@contextmanager
def written_atomically(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary path to write ``path``'s content to; move it onto ``path`` when the block
    ends, or delete it if the block raised."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    try:
        yield str(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomically(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    with written_atomically(path) as tmp, open(tmp, "w") as f:
        f.write(text)


def read_jsonl(path: str | os.PathLike) -> list[dict]:
    """The objects of a JSON-lines log, less a last line that a kill cut short (one without its
    newline); a bad line elsewhere is an error."""
    complete = Path(path).read_text().split("\n")[:-1]  # what follows the last newline is a torn write
    return [json.loads(line) for line in complete if line.strip()]


def append_jsonl(path: str | os.PathLike, record: dict) -> None:
    """Append ``record`` as one line, first cutting a torn last line that a kill left, so that the
    log stays readable line by line."""
    with open(path, "a+b") as f:
        f.seek(0)
        text = f.read()
        if text and not text.endswith(b"\n"):
            f.truncate(text.rfind(b"\n") + 1)  # 0 when the torn line is the only one
        f.write((json.dumps(record) + "\n").encode())
