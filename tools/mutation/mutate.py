"""Opt-in mutation testing for confine-env: one source edit at a time, numba-compatible.

mutmut 3 rewrites functions into Python trampolines, which numba cannot compile; this tool edits
the source text instead, so a mutant of a compiled function is compiled and run like the real
code. Each mutant is applied to a copy of the repository (never the work tree), its module's test
selection runs with ``-x`` (stop at the first failure) under a timeout, and the file is restored
in a ``finally`` block, its modification time included.

Usage (from the repository root, in the project's venv)::

    python tools/mutation/mutate.py --jobs 2                 # every target module (about 35 min, 2 quiet cores)
    python tools/mutation/mutate.py --module observations    # one module
    python tools/mutation/mutate.py --list                   # the mutants, without running them

Results go to ``<workdir>/results.jsonl`` (a re-run skips mutants already there: ``--fresh``
starts over) and a summary is printed. The report is docs/mutation.md.

Operators (tokens inside function bodies only; docstrings, comments, strings, signatures,
decorators and ``raise`` statements are left alone):

========  =====================================================================
CMP       ``<`` <-> ``<=``, ``>`` <-> ``>=``, ``==`` <-> ``!=``
ARITH     binary ``+`` <-> ``-``, ``*`` <-> ``/``; ``+=`` <-> ``-=``
NEG       a unary minus dropped (``-x`` -> ``x``)
NUM       an integer literal ``n`` -> ``n + 1`` (off by one: indices, ranges, slices); a float
          ``0.0`` -> ``1.0`` and ``x`` -> ``2 x``. Skipped: literals below 1e-6 (tolerances) and
          the arguments of shape and axis calls (``np.zeros``, ``transpose``, ``reshape``, ...,
          ``check_range``), where a changed literal fails at once with a shape error
MINMAX    ``min`` <-> ``max``, ``minimum`` <-> ``maximum``
BOOL      ``and`` <-> ``or``, ``True`` <-> ``False``, a ``not`` dropped
CLIP      a clamp dropped: ``_clip(x, b)``, ``np.clip(x, lo, hi)`` and ``min(c, max(-c, x))`` -> ``x``
========  =====================================================================

numba's cache: the package keeps its cache in a directory named after a hash of its compiled
sources (confine_env/core/_numba_cache.py), so a mutant of a compiled module would start from a cold
cache (about a minute of compiling on 2 cores). Each such mutant gets a fresh cache directory
seeded with the baseline's entries except those of the mutated module and of the modules whose
compiled code inlines it (``drop`` below); numba recompiles only those. A mutant of a pure-Python
module keeps the baseline cache (its hash does not change).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import io
import json
import keyword
import os
import queue
import shutil
import signal
import subprocess
import sys
import time
import tokenize
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PYTEST = ["-x", "-q", "-p", "no:cacheprovider", "-o", "addopts=", "--hypothesis-seed=0", "-W",
          "ignore::DeprecationWarning"]


@dataclasses.dataclass(frozen=True)
class Target:
    tests: tuple[str, ...]  # pytest arguments: files, node ids, -k expressions
    drop: tuple[str, ...] = ()  # numba cache entries (module name prefixes) a mutant invalidates


# Per-module test selections: the tests that exercise the module, fastest and sharpest first.
TARGETS: dict[str, Target] = {
    "confine_env/core/observations.py": Target(
        ("tests/core/test_observations.py", "tests/core/test_observation_edges.py",
         "tests/envs/test_single_properties.py", "tests/envs/test_single.py", "tests/core/test_set_encoding.py"),
        drop=("observations.", "engine.")),
    "confine_env/core/rewards.py": Target(
        ("tests/core/test_rewards.py", "tests/envs/test_single.py", "tests/envs/test_single_properties.py",
         "tests/agents/test_open_loop.py", "tests/envs/test_multi_leader.py"),
        drop=("rewards.", "engine.")),
    "confine_env/core/engine.py": Target(
        ("tests/core/test_observations.py", "tests/core/test_observation_edges.py", "tests/core/test_snapshot.py",
         "tests/core/test_rewards.py", "tests/core/test_engine.py", "tests/envs/test_single.py",
         "tests/envs/test_vector.py", "tests/envs/test_single_properties.py", "tests/agents/test_open_loop.py",
         "tests/analysis/test_roa.py", "tests/core/test_unicycle.py", "tests/envs/test_multi_leader.py",
         "tests/wrappers/test_sb3_multi_agent.py",
         "--deselect", "tests/envs/test_multi_leader.py::test_shared_policy_ppo_with_a_seed_is_reproducible",
         "--deselect", "tests/analysis/test_roa.py::test_cli_json"),  # training and a subprocess: slow, and covered
        drop=("engine.",)),
    "confine_env/envs/vector.py": Target(("tests/envs/test_vector.py", "tests/envs/test_torchrl.py")),
    "confine_env/core/episodes.py": Target(("tests/envs/test_vector.py", "tests/wrappers/test_sb3.py",
                                            "tests/wrappers/test_sb3_multi_agent.py", "tests/envs/test_torchrl.py")),
    "confine_env/wrappers/sb3.py": Target(("tests/wrappers/test_sb3.py", "tests/wrappers/test_sb3_multi_agent.py",
                                           "tests/core/test_set_encoding.py", "tests/core/test_randomization.py")),
    "confine_env/core/open_loop_path.py": Target(("tests/agents/test_open_loop.py", "tests/envs/test_multi_leader.py",
                                                  "tests/agents/test_policy_spec.py")),
    "agents/loading.py": Target(("tests/agents/test_loading.py", "tests/agents/test_policy_spec.py",
                                 "tests/baselines/test_evaluate.py", "tests/baselines/test_training.py",
                                 "--deselect", "tests/baselines/test_training.py::"
                                 "test_a_killed_or_interrupted_run_resumes_to_the_uninterrupted_runs_models",
                                 "--deselect", "tests/baselines/test_training.py::test_rl_zoo3_tiny_run")),
    "agents/spec.py": Target(("tests/agents/test_loading.py", "tests/agents/test_policy_spec.py",
                              "tests/baselines/test_evaluate.py")),
}

# Mutants that survive because no behaviour can tell them from the original, with the reason.
# Keyed by "path | the original source line, stripped | operator | replacement", so that edits
# elsewhere in the file (which move line numbers) do not lose them.
EQUIVALENT: dict[str, str] = {
    "confine_env/core/rewards.py | s = 0.0 | NUM | 1.0":
        "s keeps its initial value only when dd == 0, i.e. dx = dy = 0, and then px = ax + s dx = ax for any s",
    "confine_env/core/rewards.py | if dd > 0.0: | CMP | >=":
        "with dd == 0 the quotient is 0 / 0 = NaN (error_model='numpy'); numba's max(0.0, NaN) returns 0.0, so s = 0 "
        "as in the original (test_a_leader_that_stands_still_is_measured_at_its_position checks that case)",
    "confine_env/core/open_loop_path.py | if worst > 1.0 + 1e-12: | CMP | >=":
        "differs only when the largest secant component is exactly 1 + 1e-12 times the bound (in floating point)",
    "confine_env/core/engine.py | self.fol[2:4, :, lanes] = "
    "robot_velocity(np.ascontiguousarray(self.robot[:, :, lanes]), self._robot_args) | NUM | 5":
        "fol has 4 rows, so the slice 2:5 is the slice 2:4 (numpy clamps a slice's end)",
    "confine_env/core/engine.py | threaded = self.robot is None and self.num_threads > 1 | CMP | >=":
        "one thread through the threaded kernel is bit-identical to the fused step (the threads contract, "
        "tests/envs/test_vector.py); only the speed differs",
    "confine_env/core/engine.py | threaded = self.robot is None and self.num_threads > 1 | NUM | 2":
        "two threads through the fused step instead of the threaded kernel: bit-identical by the same "
        "contract; only the speed differs",
    "confine_env/core/engine.py | self.fol[2:4] = robot_velocity(self.robot, self._robot_args) | NUM | 5":
        "fol has 4 rows, so the slice 2:5 is the slice 2:4 (numpy clamps a slice's end)",
    "confine_env/core/engine.py | away = followers[:, :, 0:2] - leaders[:, 0:1, :] | NUM | 2":
        "the robot model has one leader (n_leaders > 1 is refused with it), so leaders[:, 0:2] is leaders[:, 0:1]",
    "confine_env/wrappers/sb3.py | options = self._options[0] if self._options and self._options[0] else None "
    "| BOOL | or": "the condition becomes always true, so an empty options dict is passed instead of None, "
                   "which EpisodeBatch.reset treats the same",
    "confine_env/wrappers/sb3.py | self._steps += 1 | ARITH | -=":
        "the count is read only as self._steps % self.redraw_every == 0, and in Python -k % n == 0 exactly when "
        "k % n == 0, so counting down redraws at the same steps",
}


def equivalent_reason(r: dict) -> str | None:
    return EQUIVALENT.get(f"{r['path']} | {r['source']} | {r['op']} | {r['new']}")


@dataclasses.dataclass(frozen=True)
class Mutant:
    path: str
    line: int
    col: int
    op: str
    old: str
    new: str
    start: int  # character offsets in the source
    end: int
    compiled: bool = True  # inside a numba-compiled function (or not known to be outside one)

    @property
    def key(self) -> str:
        return f"{self.path}:{self.line}:{self.col}:{self.op}:{self.new}"

    def apply(self, source: str) -> str:
        return source[:self.start] + self.new + source[self.end:]


# ------------------------------------------------------------------------------ generation
def _mutable_lines(tree: ast.AST) -> set[int]:
    """Lines of function bodies, less docstrings, decorators and raise statements."""
    lines: set[int] = set()
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                skip.update(range(body[0].lineno, body[0].end_lineno + 1))
                body = body[1:]
            for stmt in body:
                lines.update(range(stmt.lineno, stmt.end_lineno + 1))
            for dec in node.decorator_list:
                skip.update(range(dec.lineno, dec.end_lineno + 1))
        elif isinstance(node, ast.Raise):
            skip.update(range(node.lineno, node.end_lineno + 1))
    return lines - skip


_SWAP = {"<": "<=", "<=": "<", ">": ">=", ">=": ">", "==": "!=", "!=": "==", "+": "-", "-": "+", "*": "/",
         "/": "*", "+=": "-=", "-=": "+=", "min": "max", "max": "min", "minimum": "maximum", "maximum": "minimum",
         "and": "or", "or": "and", "True": "False", "False": "True"}
_CMP = {"<", "<=", ">", ">=", "==", "!="}
_BINARY_BEFORE = {")", "]", "}"}


def _number_mutation(text: str) -> str | None:
    try:
        value = ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or isinstance(value, complex):
        return None
    if isinstance(value, int) and not any(c in text.lower() for c in ".ej"):
        return str(value + 1)
    if value == 0.0:
        return "1.0"
    if abs(value) < 1e-6:
        return None
    return repr(float(value) * 2.0)


# calls whose integer arguments are shapes and axes: a changed literal there fails at once (a shape
# or broadcast error), so those mutants would only pad the score and the run time
_SHAPE_CALLS = {"zeros", "empty", "ones", "full", "transpose", "reshape", "astype", "Box", "check_range",
                "as_finite", "standard_normal", "arange", "tile"}


def _shape_spans(tree: ast.AST, offset) -> list[tuple[int, int]]:
    spans = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else None
            if name in _SHAPE_CALLS:
                spans.append((offset(node.lineno, node.col_offset), offset(node.end_lineno, node.end_col_offset)))
    return spans


def _compiled_lines(tree: ast.AST) -> set[int]:
    """Lines of functions with a numba decorator (``@numba.njit(...)``, ``@jit``, ...)."""
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and \
                any("jit" in ast.unparse(dec) for dec in node.decorator_list):
            lines.update(range(node.lineno, node.end_lineno + 1))
    return lines


def mutants_of(path: str, source: str) -> list[Mutant]:
    tree = ast.parse(source)
    lines = _mutable_lines(tree)
    compiled = _compiled_lines(tree)
    starts = [0]
    for line in source.splitlines(keepends=True):
        starts.append(starts[-1] + len(line))

    def offset(row: int, col: int) -> int:
        return starts[row - 1] + col

    shapes = _shape_spans(tree, offset)

    out: list[Mutant] = []
    tokens = [t for t in tokenize.generate_tokens(io.StringIO(source).readline)
              if t.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.COMMENT, tokenize.INDENT, tokenize.DEDENT)]
    for i, tok in enumerate(tokens):
        row, col = tok.start
        if row not in lines:
            continue
        prev = tokens[i - 1] if i else None
        nxt = tokens[i + 1] if i + 1 < len(tokens) else None
        s, e = offset(*tok.start), offset(*tok.end)

        def add(op: str, new: str, s=s, e=e, tok=tok) -> None:
            out.append(Mutant(path, tok.start[0], tok.start[1], op, tok.string, new, s, e))

        if tok.type == tokenize.OP:
            if tok.string in _CMP:
                add("CMP", _SWAP[tok.string])
            elif tok.string in ("+=", "-="):
                add("ARITH", _SWAP[tok.string])
            elif tok.string in ("+", "-", "*", "/"):
                binary = prev is not None and (prev.type in (tokenize.NUMBER, tokenize.STRING)
                                               or (prev.type == tokenize.NAME and not keyword.iskeyword(prev.string))
                                               or prev.string in _BINARY_BEFORE)
                if binary:
                    add("ARITH", _SWAP[tok.string])
                elif tok.string == "-":
                    add("NEG", "")
        elif tok.type == tokenize.NUMBER:
            new = _number_mutation(tok.string)
            if new is not None and not any(a <= s < b for a, b in shapes):
                add("NUM", new)
        elif tok.type == tokenize.NAME:
            if tok.string in ("min", "max", "minimum", "maximum") and nxt is not None and nxt.string == "(":
                add("MINMAX", _SWAP[tok.string])
            elif tok.string in ("and", "or", "True", "False"):
                add("BOOL", _SWAP[tok.string])
            elif tok.string == "not" and (nxt is None or nxt.string != "in") and (prev is None or prev.string != "is"):
                # drop "not " with the space after it
                e2 = offset(*nxt.start) if nxt is not None else e
                out.append(Mutant(path, row, col, "BOOL", "not", "", s, e2))
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call) or node.lineno not in lines or not node.args:
            continue
        func = node.func
        name = func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else None
        inner = None
        if name in ("_clip", "clip"):
            inner = node.args[0]
        elif name == "min" and len(node.args) == 2 and isinstance(node.args[1], ast.Call) \
                and getattr(node.args[1].func, "id", None) == "max" and len(node.args[1].args) == 2:
            inner = node.args[1].args[1]  # min(c, max(-c, x))
        if inner is None:
            continue
        s, e = offset(node.lineno, node.col_offset), offset(node.end_lineno, node.end_col_offset)
        text = "(" + source[offset(inner.lineno, inner.col_offset):offset(inner.end_lineno, inner.end_col_offset)] + ")"
        out.append(Mutant(path, node.lineno, node.col_offset, "CLIP", source[s:e], text, s, e))
    out = [dataclasses.replace(m, compiled=m.line in compiled) for m in out]
    out.sort(key=lambda m: (m.line, m.col, m.op, m.new))
    return out


def same_size(mutated: str, original: str, line: int) -> str | None:
    """``mutated`` padded or trimmed (trailing spaces at the end, or the end of a comment on
    another line) to the byte size of ``original``; ``None`` if no comment is long enough."""
    delta = len(mutated.encode()) - len(original.encode())
    if delta <= 0:
        return mutated + " " * -delta
    lines = mutated.splitlines(keepends=True)
    for tok in tokenize.generate_tokens(io.StringIO(mutated).readline):
        row = tok.start[0]
        if tok.type == tokenize.COMMENT and row != line and len(tok.string.encode()) == len(tok.string) \
                and len(tok.string) > delta + 1:
            text = lines[row - 1]
            col = tok.end[1]
            lines[row - 1] = text[:col - delta] + text[col:]
            return "".join(lines)
    return None


# ---------------------------------------------------------------------------------- running
def copy_repo(dest: Path, source: Path = ROOT) -> None:
    ignore = shutil.ignore_patterns(".git", ".venv*", "__pycache__", "_build", "_generated", "runs", "results",
                                    ".hypothesis", "*.pyc", ".coverage*")
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(source, dest, ignore=ignore)  # copy2: modification times kept


def _compiled_hash(repo: Path) -> str:
    """The numba cache hash of the copy's compiled sources (confine_env/core/_numba_cache.py's rule)."""
    import hashlib
    import re

    pkg = repo / "confine_env"
    uses = re.compile(rb"^\s*(import numba|from numba)", re.MULTILINE)
    digest = hashlib.sha256()
    for p in sorted(p for p in pkg.rglob("*.py") if uses.search(p.read_bytes())):
        digest.update(str(p.relative_to(pkg)).encode() + b"\0")
        digest.update(p.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def _numba_subdir(repo: Path) -> str:
    """numba's cache subdirectory for the sources of ``repo/confine_env`` (numba.core.caching names
    it after the source directory: its base name and the SHA-1 of its absolute path)."""
    import hashlib

    parent = os.path.abspath(repo / "confine_env")
    return f"{os.path.basename(parent)}_{hashlib.sha1(parent.encode()).hexdigest()}"


def _seed_cache(base: Path, base_repo: Path, dest: Path, repo: Path, digest: str, drop: tuple[str, ...]) -> None:
    """A cache for ``repo`` at hash ``digest``: the baseline's entries (compiled from ``base_repo``,
    whose files have the same modification times) less those starting with ``drop``."""
    if dest.exists():
        shutil.rmtree(dest)
    target = dest / f"confine_env-{digest}" / _numba_subdir(repo)
    found = [d / _numba_subdir(base_repo) for d in sorted(base.glob("confine_env-*"))]
    found = [d for d in found if d.is_dir()]
    if not found:
        target.mkdir(parents=True)
        return
    shutil.copytree(found[0], target)
    for f in target.iterdir():
        if f.name.startswith(drop):
            f.unlink()


def run_tests(repo: Path, tests: tuple[str, ...], cache: Path, timeout: float) -> tuple[str, float, str]:
    """``(outcome, seconds, last lines)``; outcome is passed, failed, error or timeout."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(repo), "PYTHONHASHSEED": "0",
           "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy"}
    env.pop("COVERAGE_PROCESS_START", None)
    start = time.monotonic()
    # its own process group, so that a timeout kills pytest's children too (process_group: Python 3.11+)
    proc = subprocess.Popen([sys.executable, "-m", "pytest", *tests, *PYTEST], cwd=repo, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, process_group=0)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        return "timeout", time.monotonic() - start, out[-600:]
    seconds = time.monotonic() - start
    outcome = {0: "passed", 1: "failed"}.get(proc.returncode, "error")
    return outcome, seconds, "\n".join(out.strip().splitlines()[-3:])


def run_mutant(repo: Path, base_repo: Path, m: Mutant, target: Target, base_cache: Path, work: Path,
               timeout: float) -> dict:
    path = repo / m.path
    original = path.read_text()
    stat = path.stat()
    cache = base_cache
    mutated = m.apply(original)
    drop = target.drop
    if drop and not m.compiled:
        # A mutant outside compiled code leaves every compiled function as it was. numba
        # recognises its cache entries by the source file's modification time and size, so a
        # mutant of the same size and time reuses them instead of recompiling the module (the
        # bulk of a killed mutant's time). Python's own bytecode cache checks the same two
        # values, so the module's .pyc files are removed.
        padded = same_size(mutated, original, m.line)
        if padded is not None:
            mutated, drop = padded, ()
    try:
        path.write_text(mutated)
        if not drop:
            os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        for pyc in path.parent.glob(f"__pycache__/{path.stem}.*.pyc"):
            pyc.unlink()
        if target.drop:
            cache = work / "cache"
            _seed_cache(base_cache, base_repo, cache, repo, _compiled_hash(repo), drop)
        outcome, seconds, tail = run_tests(repo, target.tests, cache, timeout)
    finally:  # always restore, with the original modification time (numba's cache checks it)
        path.write_text(original)
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        for pyc in path.parent.glob(f"__pycache__/{path.stem}.*.pyc"):
            pyc.unlink()
        if cache != base_cache:
            shutil.rmtree(cache, ignore_errors=True)
    status = {"passed": "survived", "failed": "killed", "error": "killed (error)", "timeout": "killed (timeout)"}
    return {"key": m.key, "path": m.path, "line": m.line, "op": m.op, "old": m.old, "new": m.new,
            "status": status[outcome], "seconds": round(seconds, 1), "tail": tail,
            "source": original.splitlines()[m.line - 1].strip()}


def _signature(path: str, source: str, col: int, op: str, new: str) -> tuple:
    return path, source, col, op, new


def reuse_moved(done: dict[str, dict], plan: dict[str, list[Mutant]], src: Path) -> list[dict]:
    """Results for mutants whose line only moved since they were run: a killed mutant of the same
    source line, column, operator and replacement (edits elsewhere in the file shift line numbers,
    and so keys). Only kills are carried over (tests are only ever added, so a kill stays a kill);
    a survivor is run again. Identical lines are matched in order."""
    killed: dict[tuple, list[dict]] = {}
    for r in done.values():
        if r["status"].startswith("killed"):
            col = int(r["key"].split(":")[2])
            killed.setdefault(_signature(r["path"], r["source"], col, r["op"], r["new"]), []).append(r)
    moved = []
    for path, mutants in plan.items():
        lines = (src / path).read_text().splitlines() if mutants else []
        for m in mutants:
            if m.key in done:
                continue
            candidates = killed.get(_signature(path, lines[m.line - 1].strip(), m.col, m.op, m.new))
            if candidates:
                old = candidates.pop(0)
                moved.append({**old, "key": m.key, "line": m.line, "moved_from": old["key"]})
    return moved


def summarize(results: list[dict]) -> str:
    lines = ["| module | mutants | killed | survived | equivalent | score (non-equivalent killed) |",
             "|---|---|---|---|---|---|"]
    total = [0, 0, 0, 0]
    for path in sorted({r["path"] for r in results}):
        rows = [r for r in results if r["path"] == path]
        eq = sum(r["status"] == "survived" and equivalent_reason(r) is not None for r in rows)
        killed = sum(r["status"].startswith("killed") for r in rows)
        survived = sum(r["status"] == "survived" and equivalent_reason(r) is None for r in rows)
        score = killed / max(1, len(rows) - eq)
        lines.append(f"| {path} | {len(rows)} | {killed} | {survived} | {eq} | {score:.1%} |")
        for i, v in enumerate((len(rows), killed, survived, eq)):
            total[i] += v
    lines.append(f"| **all** | {total[0]} | {total[1]} | {total[2]} | {total[3]} | "
                 f"**{total[1] / max(1, total[0] - total[3]):.1%}** |")
    surv = [r for r in results if r["status"] == "survived"]
    if surv:
        lines += ["", "Surviving mutants:", ""]
        for r in surv:
            reason = equivalent_reason(r)
            tag = f" (equivalent: {reason})" if reason else " (not equivalent: needs a test)"
            lines.append(f"- `{r['key']}`: `{r['old']}` -> `{r['new']}` in `{r['source']}`{tag}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--module", action="append", default=None,
                   help="a target's stem or path (repeatable; default: every target)")
    p.add_argument("--workdir", default="/tmp/confine-mutation")
    p.add_argument("--jobs", type=int, default=1, help="mutants run at once, each in its own copy (default 1)")
    p.add_argument("--timeout", type=float, default=None,
                   help="seconds per mutant (default: 3 x the baseline run of its selection + 60)")
    p.add_argument("--list", action="store_true", help="print the mutants and exit")
    p.add_argument("--fresh", action="store_true", help="forget earlier results")
    p.add_argument("--survivors", action="store_true",
                   help="run again only the mutants that survived last time (after adding tests)")
    p.add_argument("--limit", type=int, default=None, help="at most this many mutants per module (a smoke run)")
    p.add_argument("--summary", action="store_true", help="print the summary of the recorded results and exit")
    p.add_argument("--no-moved", action="store_true",
                   help="run every mutant not recorded under its key, even one whose line only moved")
    args = p.parse_args(argv)
    chosen = [t for t in TARGETS if args.module is None
              or any(m in (t, Path(t).stem, Path(t).name) for m in args.module)]
    if not chosen:
        p.error(f"no target matches {args.module}; targets: {list(TARGETS)}")
    work = Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    results_file = work / "results.jsonl"
    if args.fresh and results_file.exists():
        results_file.unlink()
    if args.summary:  # the work tree's mutants, with the recorded (or moved) result of each
        latest = {}
        for line in results_file.read_text().splitlines():
            r = json.loads(line)
            latest[r["key"]] = r
        plan = {t: mutants_of(t, (ROOT / t).read_text()) for t in chosen}
        if not args.no_moved:
            latest.update({r["key"]: r for r in reuse_moved(latest, plan, ROOT)})
        print(summarize([latest[m.key] for ms in plan.values() for m in ms if m.key in latest]))
        for t, ms in plan.items():
            missing = sum(m.key not in latest for m in ms)
            if missing:
                print(f"{t}: {missing} of its {len(ms)} mutants not run yet")
        return 0
    repos = [work / f"repo-{i}" for i in range(max(1, args.jobs))]
    if not args.list:
        copy_repo(repos[0])  # a snapshot: the mutants are made from it, so later edits of the work tree do not matter
        for r in repos[1:]:
            copy_repo(r, source=repos[0])
    src = ROOT if args.list else repos[0]
    plan = {t: mutants_of(t, (src / t).read_text()) for t in chosen}
    if args.limit is not None:
        plan = {t: ms[:args.limit] for t, ms in plan.items()}
    if args.list:
        for ms in plan.values():
            for m in ms:
                print(f"{m.key}\t{m.old!r} -> {m.new!r}")
        print(f"{sum(map(len, plan.values()))} mutants", file=sys.stderr)
        return 0
    done = {}
    if results_file.exists():
        for line in results_file.read_text().splitlines():
            r = json.loads(line)
            done[r["key"]] = r
    if args.survivors:
        done = {k: r for k, r in done.items() if r["status"] != "survived"}
    if not args.no_moved:
        for r in reuse_moved(done, plan, src):
            done[r["key"]] = r
            with open(results_file, "a") as f:
                f.write(json.dumps(r) + "\n")
    base_cache = work / "cache-base"
    slots: queue.SimpleQueue[int] = queue.SimpleQueue()
    for i in range(len(repos)):
        slots.put(i)
    started = time.monotonic()
    for t in chosen:
        target = TARGETS[t]
        pending = [m for m in plan[t] if m.key not in done]
        if not pending:
            continue
        outcome, seconds, tail = run_tests(repos[0], target.tests, base_cache, 3600)  # must pass; warms the cache
        if outcome != "passed":
            print(f"{t}: the unmutated selection does not pass ({outcome}):\n{tail}", file=sys.stderr)
            return 2
        timeout = args.timeout or 3 * seconds + 60
        print(f"{t}: {len(pending)} mutants, baseline {seconds:.0f} s, timeout {timeout:.0f} s", flush=True)

        def one(m: Mutant, target: Target = target, timeout: float = timeout) -> dict:
            slot = slots.get()  # a repository copy of its own
            try:
                return run_mutant(repos[slot], repos[0], m, target, base_cache, work / f"slot-{slot}", timeout)
            finally:
                slots.put(slot)

        with ThreadPoolExecutor(len(repos)) as pool:
            for i, r in enumerate(pool.map(one, pending), 1):
                done[r["key"]] = r
                with open(results_file, "a") as f:
                    f.write(json.dumps(r) + "\n")
                print(f"  [{i}/{len(pending)}] {r['status']:<17} {r['seconds']:6.1f} s  {r['key']}  "
                      f"{r['old']!r} -> {r['new']!r}", flush=True)
    results = [done[m.key] for ms in plan.values() for m in ms if m.key in done]
    print(f"\n{summarize(results)}\n\nwall time this run: {time.monotonic() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
