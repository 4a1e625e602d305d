"""confine-env: confinement control of damped double integrators by a repulsive leader.

Importing the package registers ``confine_env/Confine-v0`` with Gymnasium.
"""

from __future__ import annotations

from confine_env import _numba_cache  # noqa: F401  (first: it locates the cache of every compiled module)
from confine_env.params import Physics, Scenario
from confine_env.scenarios import make_scenario, scenario_names

__version__ = "0.1.0"
__all__ = ["Physics", "Scenario", "make_scenario", "scenario_names", "register_envs", "__version__"]


def register_envs() -> None:
    """Register the Gymnasium ids (idempotent)."""
    from gymnasium.envs.registration import register, registry

    if "confine_env/Confine-v0" not in registry:
        register(
            id="confine_env/Confine-v0",
            entry_point="confine_env.env:ConfineEnv",
            vector_entry_point="confine_env.vector_env:ConfineVectorEnv",
            disable_env_checker=False,
        )


register_envs()
