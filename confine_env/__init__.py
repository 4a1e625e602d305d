"""confine-env: confinement control of damped double integrators by a repulsive leader.

Importing the package registers the Gymnasium ids of :data:`REGISTERED_IDS`. The package has four
layers (docs: development, "The package map"): :mod:`confine_env.core` (parameters, kernels,
engine), then :mod:`confine_env.envs` (the Gymnasium, vector and PettingZoo envs),
:mod:`confine_env.wrappers` (framework adapters) and :mod:`confine_env.analysis` (the averaged
system, the region of attraction, statistics). Importing the package imports only the core's
parameters: the envs load when made, the adapters and the PettingZoo env when imported.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings

from confine_env.core import _numba_cache  # noqa: F401  (first: it locates the cache of every compiled module)
from confine_env.core.params import Physics, Scenario
from confine_env.core.scenarios import make_scenario, scenario_names

__version__ = "0.1.0"
__all__ = ["Physics", "Scenario", "make_scenario", "scenario_names", "register_envs", "REGISTERED_IDS",
           "registered_id", "MULTI_LEADER_ID", "__version__"]

# Each Gymnasium id and the env options it fixes. ConfineResidual-v0 is the env the shipped
# single-leader models were trained in (a correction of the paper's clockwise open loop, at half
# weight), so that ``PPO.load(model)`` played on ``gym.make(<the id its card names>)`` is right.
REGISTERED_IDS: dict[str, dict] = {
    "confine_env/Confine-v0": {},
    "confine_env/ConfineResidual-v0": {"residual": -1, "residual_scale": 0.5},
}


def register_envs() -> None:
    """Register the Gymnasium ids of :data:`REGISTERED_IDS` (idempotent)."""
    from gymnasium.envs.registration import register, registry

    for env_id, options in REGISTERED_IDS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="confine_env.envs.single:ConfineEnv",
                vector_entry_point="confine_env.envs.vector:ConfineVectorEnv",
                disable_env_checker=False,
                kwargs=dict(options),
            )


MULTI_LEADER_ID = "confine_env/multi_leader-v1"  # the PettingZoo id (confine_env.multi_leader_v1)


def registered_id(options: dict) -> str | None:
    """The id a model that plays in these env options is played on, and the one its model card
    names: with several leaders the PettingZoo env's, else the Gymnasium id whose fixed options are
    exactly ``options`` (a model's options less the training-only and observation ones:
    :func:`agents.sb3.play_options`); ``None`` when no registered id plays them."""
    if int(options.get("n_leaders", 1)) > 1:
        return MULTI_LEADER_ID
    rest = {k: v for k, v in options.items() if k != "n_leaders"}
    return next((env_id for env_id, fixed in REGISTERED_IDS.items() if fixed == rest), None)


# The flat module paths of releases before the subpackages: each still imports, as a thin module
# that forwards every name to its new home and warns once (a DeprecationWarning) with the new path.
# (``confine_env.analysis``, once the averaged-system module, is now the analysis subpackage, which
# forwards that module's names itself.) ``multi_leader_v1`` is not deprecated: ``from confine_env
# import multi_leader_v1`` is the PettingZoo-style import the docs show.
MOVED_MODULES: dict[str, tuple[str, ...]] = {
    "params": ("confine_env.core.params",),
    "scenarios": ("confine_env.core.scenarios",),
    "trajectories": ("confine_env.core.trajectories",),
    "kernels": ("confine_env.core.kernels",),
    "unicycle": ("confine_env.core.unicycle",),
    "rewards": ("confine_env.core.rewards",),
    "observations": ("confine_env.core.observations",),
    "engine": ("confine_env.core.engine",),
    "episodes": ("confine_env.core.episodes",),
    "seeding": ("confine_env.core.seeding",),
    "keepout_filter": ("confine_env.core.keepout_filter",),
    "randomization": ("confine_env.core.randomization",),
    "open_loop": ("confine_env.core.open_loop_path",),
    "env": ("confine_env.envs.single",),
    "vector_env": ("confine_env.envs.vector",),
    "rendering": ("confine_env.core.rendering",),
    "sb3_vec_env": ("confine_env.wrappers.sb3",),
    "roa": ("confine_env.analysis.roa", "confine_env.analysis.stats", "confine_env.analysis.plots",
            "confine_env.core.policy"),
    "planning_cost": ("agents.planning_cost",),
}
_NOT_DEPRECATED = {"multi_leader_v1": ("confine_env.envs.multi_leader_v1",)}


class _MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports ``confine_env.<old name>`` as a module forwarding to its new home(s)."""

    def find_spec(self, fullname, path=None, target=None):
        package, _, name = fullname.rpartition(".")
        if package == __name__ and (name in MOVED_MODULES or name in _NOT_DEPRECATED):
            return importlib.machinery.ModuleSpec(fullname, self)
        return None

    def create_module(self, spec):
        return None  # the default module object

    def exec_module(self, module) -> None:
        name = module.__name__.rpartition(".")[2]
        targets = [importlib.import_module(t) for t in MOVED_MODULES.get(name) or _NOT_DEPRECATED[name]]
        if name in MOVED_MODULES:
            new = " and ".join(t.__name__ for t in targets)
            warnings.warn(f"{module.__name__} has moved to {new}; import it from there", DeprecationWarning,
                          stacklevel=2)  # warnings skips the import machinery's frames
        module.__doc__ = targets[0].__doc__
        module.__all__ = [n for t in targets for n in getattr(t, "__all__", ())]

        def forward(attr: str):
            for target in targets:
                if hasattr(target, attr):
                    return getattr(target, attr)
            raise AttributeError(f"module {module.__name__!r} has no attribute {attr!r}")

        module.__getattr__ = forward
        module.__dir__ = lambda: sorted({n for t in targets for n in dir(t)})


if not any(isinstance(finder, _MovedModuleFinder) for finder in sys.meta_path):
    sys.meta_path.append(_MovedModuleFinder())
register_envs()
