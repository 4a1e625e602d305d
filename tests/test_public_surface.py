"""The public surface across the subpackage move: documented imports work, old module paths warn
once with the new one, and ``import confine_env`` needs none of the optional frameworks."""

from __future__ import annotations

import importlib
import subprocess
import sys
import warnings

import pytest

import confine_env

# documented imports (README, docs): each must import without a warning
DOCUMENTED = [
    ("confine_env", "make_scenario"),
    ("confine_env", "Scenario"),
    ("confine_env", "multi_leader_v1"),
    ("confine_env.envs.single", "ConfineEnv"),
    ("confine_env.envs.vector", "ConfineVectorEnv"),
    ("confine_env.wrappers.sb3", "ConfineSB3VecEnv"),
    ("confine_env.analysis.roa", "confinement_probability"),
    ("confine_env.analysis.averaged", "averaged_field"),
    ("confine_env.core.policy", "leader_actions"),
    ("agents", "OpenLoopLeader"),
]
OPTIONAL = {"stable_baselines3", "pettingzoo"}


@pytest.mark.parametrize(("module", "name"), DOCUMENTED)
def test_documented_imports_work_without_a_warning(module, name):
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        try:
            exec(f"from {module} import {name}", {})
        except ModuleNotFoundError as error:
            if error.name.split(".")[0] not in OPTIONAL:
                raise
            pytest.skip(f"needs {error.name}")


def _fresh_import(statement: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-W", "always::DeprecationWarning", "-c", statement],
                          capture_output=True, text=True)


@pytest.mark.parametrize("old", sorted(confine_env.MOVED_MODULES))
def test_an_old_module_path_warns_once_naming_its_new_home_and_forwards_its_names(old):
    new = confine_env.MOVED_MODULES[old]
    try:
        first = importlib.import_module(new[0])
    except ModuleNotFoundError as error:
        if (error.name or "").split(".")[0] not in OPTIONAL:
            raise
        pytest.skip(f"{new[0]} needs {error.name}")
    public = [n for n in getattr(first, "__all__", []) if not n.startswith("_")][:3]
    if not public:
        pytest.skip(f"{new[0]} exports no names")
    names = ", ".join(public)
    out = _fresh_import(f"from confine_env.{old} import {names}\nimport confine_env.{old}\n"
                        f"import {new[0]} as new\nassert all(getattr(confine_env.{old}, n) is getattr(new, n) "
                        f"for n in {public!r})")
    if out.returncode and "ModuleNotFoundError" in out.stderr and any(m in out.stderr for m in OPTIONAL):
        pytest.skip("needs an optional framework")
    assert out.returncode == 0, out.stderr
    warned = [line for line in out.stderr.splitlines() if "DeprecationWarning" in line]
    assert len(warned) == 1, out.stderr  # the second import of the same path is silent
    assert f"confine_env.{old} has moved to {new[0]}" in warned[0]


def test_the_old_roa_path_forwards_the_names_that_now_live_in_four_modules():
    with pytest.warns(DeprecationWarning, match="confine_env.roa has moved"):
        sys.modules.pop("confine_env.roa", None)
        roa = importlib.import_module("confine_env.roa")
    from confine_env.analysis import plots, stats
    from confine_env.analysis.roa import confinement_probability
    from confine_env.core.policy import leader_actions, observation_options

    assert roa.confinement_probability is confinement_probability
    assert roa.wilson_interval is stats.wilson_interval and roa.plot_sweep is plots.plot_sweep
    assert roa.leader_actions is leader_actions and roa.observation_options is observation_options
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        roa.nothing  # noqa: B018


def test_the_averaged_system_still_answers_at_the_old_flat_module_path():
    # ``confine_env.analysis`` was the averaged-system module; it is now the analysis subpackage
    from confine_env.analysis.averaged import lemma_eigenvalues

    with pytest.warns(DeprecationWarning, match="moved to confine_env.analysis.averaged.lemma_eigenvalues"):
        from confine_env.analysis import lemma_eigenvalues as old
    assert old is lemma_eigenvalues
    with pytest.raises(ImportError):
        from confine_env.analysis import nothing  # noqa: F401


# The frameworks an env user may not have; a module set to None in sys.modules cannot be imported.
_BLOCK_OPTIONAL = """
import sys
for name in ("stable_baselines3", "torch", "pettingzoo", "supersuit", "matplotlib", "pygame", "yaml", "ray"):
    sys.modules[name] = None
"""


def test_the_core_envs_and_analysis_work_without_any_optional_framework():
    out = subprocess.run([sys.executable, "-c", _BLOCK_OPTIONAL + """
import gymnasium as gym
import confine_env
env = gym.make("confine_env/Confine-v0")
obs, info = env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
vec = gym.make_vec("confine_env/Confine-v0", num_envs=3, vectorization_mode="vector_entry_point")
vec.reset(seed=0)
vec.step(vec.action_space.sample())
from agents import OpenLoopLeader
from confine_env.analysis.roa import confinement_probability
result = confinement_probability(confine_env.make_scenario("case1", horizon=0.2), OpenLoopLeader(
    confine_env.make_scenario("case1", horizon=0.2), direction=-1), radius=0.05, samples=4)
assert result.samples == 4
for blocked in ("stable_baselines3", "torch", "pettingzoo", "matplotlib"):
    try:
        __import__(blocked)
    except ImportError:
        pass
    else:
        raise AssertionError(blocked + " was importable")
print("ok")
"""], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_the_sb3_adapter_names_its_extra_when_stable_baselines3_is_missing():
    out = subprocess.run([sys.executable, "-c", _BLOCK_OPTIONAL + "import confine_env.wrappers.sb3"],
                         capture_output=True, text=True)
    assert out.returncode != 0
    assert "pip install \"confine-env[train]\"" in out.stderr
