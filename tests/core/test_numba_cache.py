"""numba's on-disk cache is keyed by a hash of the compiled sources (confine_env/core/_numba_cache.py)."""

from __future__ import annotations

import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from confine_env.core import _numba_cache, kernels


def _copy_sources(dest: Path) -> list[Path]:
    for path in _numba_cache.compiled_sources():
        target = dest / path.relative_to(_numba_cache.PACKAGE_DIR)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, target)
    return _numba_cache.compiled_sources(dest)


def test_editing_any_compiled_source_changes_the_cache_dir(tmp_path):
    sources = _copy_sources(tmp_path)
    names = {p.name for p in sources}
    assert {"kernels.py", "rewards.py", "observations.py", "trajectories.py", "engine.py"} <= names
    before = _numba_cache.source_hash(sources, tmp_path)
    assert before == _numba_cache.source_hash(_numba_cache.compiled_sources(), _numba_cache.PACKAGE_DIR)
    seen = {before}
    for name in ("kernels.py", "rewards.py", "observations.py", "trajectories.py"):
        path = tmp_path / "core" / name
        original = path.read_bytes()
        path.write_bytes(original + b"# an edit\n")
        seen.add(_numba_cache.source_hash(_numba_cache.compiled_sources(tmp_path), tmp_path))
        path.write_bytes(original)
    assert len(seen) == 5  # each edit gives its own hash
    assert len({_numba_cache.cache_dir(h, tmp_path / "base") for h in seen}) == 5
    (tmp_path / "new_kernel.py").write_text("import numba\n")  # a new compiled module counts too
    (tmp_path / "plain.py").write_text("import numpy\n")  # a module without compiled code does not
    names = {p.name for p in _numba_cache.compiled_sources(tmp_path)}
    assert "new_kernel.py" in names and "plain.py" not in names


def test_package_functions_are_cached_in_the_dir_of_the_current_sources():
    digest = _numba_cache.source_hash(_numba_cache.compiled_sources())
    assert _numba_cache.CACHE_DIR.name == "confine_env-" + digest
    assert Path(kernels.integrate_into._cache._cache_path).is_relative_to(_numba_cache.CACHE_DIR)
    assert os.environ["NUMBA_CACHE_DIR"] == str(_numba_cache.CACHE_DIR)
    # a process started from this one keeps the same base directory, not one nested in it
    assert _numba_cache.cache_dir(digest) == _numba_cache.CACHE_DIR


_CALLER = """import numba
from pkg.callee import f


@numba.njit(cache=True)
def g():
    return f()
"""
_CALLEE = """import numba


@numba.njit(cache=True)
def f():
    return {}
"""


def test_an_edited_callee_in_another_module_is_not_run_stale(tmp_path):
    """The trap itself: numba checks ``g``'s cache against caller.py only, so without the hashed
    directory the cached ``g`` would keep returning the old ``f``'s value after callee.py changes."""
    pkg = tmp_path / "pkg"
    (pkg / "core").mkdir(parents=True)  # the package's layout: the locator in core/, the cache above it
    shutil.copy(Path(_numba_cache.__file__), pkg / "core" / "_numba_cache.py")
    (pkg / "core" / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("from pkg.core import _numba_cache  # noqa: F401\n")
    (pkg / "caller.py").write_text(_CALLER)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}

    def run(value: int) -> str:
        (pkg / "callee.py").write_text(_CALLEE.format(value))
        out = subprocess.run([sys.executable, "-c", "import pkg.caller; print(pkg.caller.g())"], cwd=tmp_path,
                             env=env, capture_output=True, text=True, check=True)
        return out.stdout.strip()

    assert run(1) == "1"
    assert run(1) == "1"  # from the cache
    assert run(2) == "2"
    assert len(list((pkg / "__pycache__").glob("confine_env-*"))) == 2


def test_directories_of_other_hashes_are_pruned_after_a_week(tmp_path):
    current = tmp_path / ("confine_env-" + "0" * 16)
    old, recent, foreign = (tmp_path / ("confine_env-" + "1" * 16), tmp_path / ("confine_env-" + "2" * 16),
                            tmp_path / "other-cache")
    for d in (current, old, recent, foreign):
        d.mkdir()
    week_ago = os.path.getmtime(current) - _numba_cache.STALE_AFTER_S - 60
    for d in (current, old, foreign):
        os.utime(d, (week_ago, week_ago))
    assert _numba_cache.prune(current) == [old]
    assert current.exists() and recent.exists() and foreign.exists() and not old.exists()


# A small compiled computation with a deterministic result: eq:MainSys's derivative of a fixed state.
_DERIVATIVE = """
import numpy as np
import confine_env
from confine_env.core import kernels
from confine_env.core.params import Physics
fol = np.ascontiguousarray(np.linspace(-0.3, 0.4, 24).reshape(4, 3, 2))
args = kernels.kernel_args(Physics(), 3, 1e-10, 1e-10)
out = kernels.follower_derivative(fol, np.array([[1.0, 1.1], [0.2, -0.1]]), args)
print(out.tobytes().hex())
"""


def _run_derivative(base: Path, *flags: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(base)}
    return subprocess.run([sys.executable, *flags, "-c", _DERIVATIVE], env=env, capture_output=True, text=True,
                          timeout=600)


def _indexes(base: Path) -> list[Path]:
    return sorted(base.rglob("*derivative*.nbi"))


@pytest.mark.parametrize("damage", ["garbage", "a module that is gone", "cut short"])
def test_an_unreadable_cache_index_is_ignored_with_a_warning_and_written_anew(tmp_path, damage):
    base = tmp_path / "cache"
    first = _run_derivative(base)
    assert first.returncode == 0, first.stderr
    indexes = _indexes(base)
    assert indexes, "the first run wrote no index"
    for index in indexes:
        with open(index, "rb") as f:
            version = pickle.load(f)
        body = {"garbage": b"\x00 not a pickle \xff" * 4,
                "a module that is gone": pickle.dumps(version) + b"cno_such_module\nThing\n.",
                "cut short": index.read_bytes()[: len(pickle.dumps(version)) + 5]}[damage]
        index.write_bytes(body)
    second = _run_derivative(base, "-W", "always")
    assert second.returncode == 0, second.stderr
    assert second.stdout == first.stdout  # recompiled, the same numbers
    assert second.stderr.count("is unreadable") >= 1 and "RuntimeWarning" in second.stderr
    third = _run_derivative(base, "-W", "always")  # the index was written anew: a clean load
    assert third.returncode == 0 and third.stdout == first.stdout and "is unreadable" not in third.stderr


def test_four_processes_cold_starting_one_empty_cache_at_once_agree(tmp_path):
    base = tmp_path / "cache"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(base)}
    runs = [subprocess.Popen([sys.executable, "-c", _DERIVATIVE], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True) for _ in range(4)]
    outs = [run.communicate(timeout=600) for run in runs]
    assert all(run.returncode == 0 for run in runs), [err for _, err in outs]
    assert len({out for out, _ in outs}) == 1
    again = _run_derivative(base, "-W", "always")  # what they left behind loads cleanly
    assert again.returncode == 0 and again.stdout == outs[0][0] and "is unreadable" not in again.stderr
