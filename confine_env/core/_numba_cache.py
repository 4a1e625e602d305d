"""numba's on-disk cache, in a directory named after a hash of the package's compiled sources.

numba checks a cached function only against its own source file. A compiled function that calls
compiled code in another module (``engine._advance`` calls ``kernels.integrate_into``) holds the
callee's machine code in its own cache entry, and module constants are frozen into it too, so
after an edit of the callee's module the old callee would still run. Here every module of the
package that uses numba is hashed together and the cache lives in ``<base>/confine_env-<hash>``:
an edit of any of them selects a fresh directory, so a stale kernel cannot run.

``<base>`` is ``$NUMBA_CACHE_DIR`` if the user set it, else the package's ``__pycache__``, else
(read-only install) a per-user cache directory. The choice is made once, when ``confine_env`` is
imported and before any of its compiled modules is; it is written to ``numba.config.CACHE_DIR``
and ``$NUMBA_CACHE_DIR`` (numba re-reads its settings from the environment before compiling, and
subprocesses then agree). Other packages' ``cache=True`` functions compiled later in the same
process are cached there too, which is harmless. Directories of other hashes untouched for a week
are deleted (every edit of a compiled module leaves one behind). An index file that numba cannot
read (a write cut short, another version's, a pickle of a module that is gone) counts as an empty
one: a warning, a recompile, and the index is written anew (:func:`tolerate_unreadable_indexes`).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
import time
import warnings
from collections.abc import Iterable
from pathlib import Path

import numba

__all__ = ["PACKAGE_DIR", "CACHE_DIR", "compiled_sources", "source_hash", "cache_dir", "prune",
           "tolerate_unreadable_indexes", "configure"]

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # confine_env/, above core/
_PREFIX = "confine_env-"
_OURS = re.compile(re.escape(_PREFIX) + r"[0-9a-f]{16}")
_USES_NUMBA = re.compile(rb"^\s*(import numba|from numba)", re.MULTILINE)
STALE_AFTER_S = 7 * 24 * 3600


def compiled_sources(package_dir: Path = PACKAGE_DIR) -> list[Path]:
    """The package's modules that use numba (compiled code and what it calls), sorted."""
    return sorted(p for p in package_dir.rglob("*.py") if _USES_NUMBA.search(p.read_bytes()))


def source_hash(paths: Iterable[Path], root: Path = PACKAGE_DIR) -> str:
    """16 hex digits of SHA-256 over the paths (relative to ``root``) and contents of ``paths``."""
    digest = hashlib.sha256()
    for path in sorted(paths):
        digest.update(str(Path(path).relative_to(root)).encode() + b"\0")
        digest.update(Path(path).read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()  # the test numba's cache locator makes
        return True
    except OSError:
        return False


def cache_dir(digest: str, base: str | os.PathLike | None = None) -> Path:
    """The cache directory for sources of hash ``digest``: ``<base>/confine_env-<digest>``.

    ``base`` defaults to ``$NUMBA_CACHE_DIR`` (a value this module set earlier, in this process or
    a parent, stands for its own base), then the package's ``__pycache__``, then a per-user
    cache directory and the temporary directory, whichever is writable first.
    """
    if base is None:
        user = os.environ.get("NUMBA_CACHE_DIR", "")
        if user and _OURS.fullmatch(Path(user).name):
            user = str(Path(user).parent)
        xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        candidates = [user] if user else [PACKAGE_DIR / "__pycache__", Path(xdg) / "confine_env",
                                          Path(tempfile.gettempdir()) / "confine_env_numba"]
        for candidate in candidates:
            if _writable(Path(candidate) / (_PREFIX + digest)):
                return Path(candidate) / (_PREFIX + digest)
        base = candidates[0]  # nothing writable: numba falls back to not caching
    return Path(base) / (_PREFIX + digest)


def prune(path: Path, stale_after_s: float = STALE_AFTER_S) -> list[Path]:
    """Delete the cache directories beside ``path`` (other hashes) untouched for ``stale_after_s``;
    returns them. Errors (another process deleting or using one) are ignored."""
    removed = []
    try:
        siblings = list(path.parent.iterdir())
    except OSError:
        return removed
    now = time.time()
    for other in siblings:
        try:
            if other != path and _OURS.fullmatch(other.name) and now - other.stat().st_mtime > stale_after_s:
                shutil.rmtree(other)
                removed.append(other)
        except OSError:
            pass
    return removed


_WARNED: set[str] = set()  # cache directories already reported unreadable in this process


def tolerate_unreadable_indexes() -> None:
    """Make numba treat a cache index it cannot read as an empty one (a miss), with one warning per
    directory, instead of raising.

    numba unpickles each function's index file and lets any error through, so one truncated write
    (a compile interrupted by Ctrl-C), a file of another numba or Python, or a pickled reference to
    a module that no longer imports made every later import of the package fail until the cache
    was deleted by hand. An index read as empty is simply written anew after the compile. numba
    has no hook for this, so its index reader is wrapped, once per process.
    """
    from numba.core import caching

    original = caching.IndexDataCacheFile._load_index
    if getattr(original, "tolerant", False):
        return

    def load_index(self):
        try:
            return original(self)
        except Exception as error:  # an UnpicklingError, EOFError, ImportError, AttributeError, ...
            where = os.path.dirname(self._index_path)
            if where not in _WARNED:
                _WARNED.add(where)
                warnings.warn(f"numba's cache index {self._index_path} is unreadable ({type(error).__name__}: "
                              f"{error}); it is ignored and the function recompiled (so are others in {where})",
                              RuntimeWarning, stacklevel=2)
            return {}

    load_index.tolerant = True
    caching.IndexDataCacheFile._load_index = load_index


def configure() -> Path:
    """Point numba's cache at the directory for the current sources; returns it."""
    path = cache_dir(source_hash(compiled_sources()))
    numba.config.CACHE_DIR = str(path)
    os.environ["NUMBA_CACHE_DIR"] = str(path)
    prune(path)
    tolerate_unreadable_indexes()
    return path


CACHE_DIR = configure()
