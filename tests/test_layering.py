"""The packages layer: ``confine_env`` < ``agents`` < ``baselines``, ``benchmarks``; no import cycles.

Inside ``confine_env`` the subpackages layer too: ``core`` < ``envs``, ``wrappers``, ``analysis``
(the three top ones may not import each other), and the package's ``__init__`` sits on the
core: it may name the other layers only as strings (its table of moved module paths), never import
them. Every library module imports (``test_every_module_imports``), a module that needs an
optional extra being skipped only when that extra is missing.

Imports are read from the source (``ast``), at any depth, so an import inside a function counts
as much as one at the top. ``from pkg import name`` is an edge to ``pkg.name`` when that is a
module, else to ``pkg``; the implicit import of a module's parent packages is not an edge (a
package's ``__init__`` re-exporting its submodules is not a cycle). Tests may import anything.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {"confine_env": 0, "agents": 1, "baselines": 2, "benchmarks": 2}
# within confine_env: (rank, name); the top three share a rank but are separate layers
SUBLAYERS = {"confine_env": (0, "core"), "confine_env.core": (0, "core"), "confine_env.envs": (1, "envs"),
             "confine_env.wrappers": (1, "wrappers"), "confine_env.analysis": (1, "analysis")}
# the optional frameworks a module at the edge may need (pyproject's extras)
OPTIONAL = {"stable_baselines3", "pettingzoo", "supersuit", "torch", "matplotlib", "pygame", "yaml", "ray",
            "torchrl", "tensordict", "rl_zoo3", "imageio"}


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
    assert "confine_env.core.engine" in GRAPH["confine_env.envs.single"]
    assert "benchmarks.throughput" in GRAPH["baselines.cli"]  # imported inside a function
    assert "agents.open_loop" in GRAPH["agents"]
    assert "confine_env.core.kernels" in GRAPH["confine_env.core.engine"]  # ``from confine_env.core import kernels``


def _upward(graph: dict[str, set[str]]) -> list[str]:
    return sorted(f"{m} imports {d}" for m, deps in graph.items() for d in deps if _layer(d) > _layer(m))


def test_no_upward_imports():
    upward = _upward(GRAPH)
    assert not upward, "against the layering confine_env < agents < baselines, benchmarks:\n" + "\n".join(upward)


def _sublayer(module: str) -> tuple[int, str]:
    parts = module.split(".")
    return SUBLAYERS[".".join(parts[:2])]


def _across_sublayers(graph: dict[str, set[str]]) -> list[str]:
    """Imports inside confine_env from a lower or sibling subpackage to a higher or other one."""
    bad = []
    for module, deps in graph.items():
        if not module.startswith("confine_env"):
            continue
        rank, name = _sublayer(module)
        for dep in deps:
            if dep.startswith("confine_env") and dep != "confine_env":
                dep_rank, dep_name = _sublayer(dep)
                if dep_rank > rank or (dep_rank == rank and dep_name != name):
                    bad.append(f"{module} imports {dep}")
    return sorted(bad)


def test_every_library_module_lives_in_a_subpackage():
    flat = sorted(p.name for p in (ROOT / "confine_env").glob("*.py") if p.name != "__init__.py")
    assert not flat, f"modules outside confine_env's subpackages: {flat}"
    assert all(m == "confine_env" or ".".join(m.split(".")[:2]) in SUBLAYERS
               for m in MODULES if m.startswith("confine_env")), "a subpackage missing from SUBLAYERS"


def test_no_imports_against_the_subpackage_layers():
    bad = _across_sublayers(GRAPH)
    assert not bad, "against the layering core < envs, wrappers, analysis:\n" + "\n".join(bad)


def test_the_layer_checks_catch_a_deliberate_upward_import():
    # the real graph with one import added against each rule
    graph = {m: set(deps) for m, deps in GRAPH.items()}
    graph["confine_env.core.engine"].add("confine_env.envs.single")
    graph["confine_env.wrappers.sb3"].add("confine_env.analysis.roa")
    graph["confine_env.core.params"].add("agents.open_loop")
    assert _across_sublayers(graph) == ["confine_env.core.engine imports confine_env.envs.single",
                                        "confine_env.wrappers.sb3 imports confine_env.analysis.roa"]
    assert _upward(graph) == ["confine_env.core.params imports agents.open_loop"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_module_imports(module):
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as error:
        if (error.name or "").split(".")[0] in OPTIONAL:
            pytest.skip(f"{module} needs the optional {error.name}")
        raise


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
