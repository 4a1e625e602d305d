"""The packages layer: ``confine_env`` < ``agents`` < ``baselines``, ``benchmarks``; no import cycles.

Imports are read from the source (``ast``), at any depth, so an import inside a function counts
as much as one at the top. ``from pkg import name`` is an edge to ``pkg.name`` when that is a
module, else to ``pkg``; the implicit import of a module's parent packages is not an edge (a
package's ``__init__`` re-exporting its submodules is not a cycle). Tests may import anything.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {"confine_env": 0, "agents": 1, "baselines": 2, "benchmarks": 2}


def _module_files() -> dict[str, Path]:
    out = {}
    for package in LAYERS:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _module_files()


def _imported(name: str, path: Path) -> set[str]:
    """The project modules that module ``name`` (file ``path``) imports."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name in MODULES)
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:
                target = f"{module}.{alias.name}"
                if target in MODULES:
                    found.add(target)
                elif module in MODULES:
                    found.add(module)
    found.discard(name)
    return found


GRAPH = {name: _imported(name, path) for name, path in MODULES.items()}


def _layer(module: str) -> int:
    return LAYERS[module.split(".")[0]]


def test_the_scan_sees_top_level_and_function_local_imports():
    assert "confine_env.engine" in GRAPH["confine_env.env"]
    assert "benchmarks.throughput" in GRAPH["baselines.cli"]  # imported inside a function
    assert "agents.open_loop" in GRAPH["agents"]


def test_no_upward_imports():
    upward = sorted(f"{m} imports {d}" for m, deps in GRAPH.items() for d in deps if _layer(d) > _layer(m))
    assert not upward, "against the layering confine_env < agents < baselines, benchmarks:\n" + "\n".join(upward)


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph``, as the list of nodes along it, or ``None``."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        path.append(module)
        for dep in sorted(graph[module]):
            if state.get(dep) == 1:
                return path[path.index(dep):] + [dep]
            if dep not in state and (found := visit(dep)):
                return found
        path.pop()
        state[module] = 2
        return None

    for module in sorted(graph):
        if module not in state and (found := visit(module)):
            return found
    return None


def test_the_cycle_finder_finds_cycles():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycles():
    cycle = _cycle(GRAPH)
    assert cycle is None, "import cycle among modules: " + " -> ".join(cycle)
    packages = {p: {d.split(".")[0] for m, deps in GRAPH.items() if m.split(".")[0] == p for d in deps} - {p}
                for p in LAYERS}
    cycle = _cycle(packages)
    assert cycle is None, "import cycle among packages: " + " -> ".join(cycle)
