"""Analysis on the core's engine: the averaged system of the Lemma (:mod:`~confine_env.analysis.averaged`),
the region-of-attraction estimate (:mod:`~confine_env.analysis.roa`), statistics of success fractions
(:mod:`~confine_env.analysis.stats`) and figures (:mod:`~confine_env.analysis.plots`)."""

from __future__ import annotations

import importlib
import warnings

_SUBMODULES = ("averaged", "roa", "stats", "plots")


def __getattr__(name: str):
    # ``confine_env.analysis`` was the averaged-system module before the subpackages: its names
    # still answer here, with the new path (a submodule not yet imported is the import system's)
    if name in _SUBMODULES or name.startswith("__"):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    averaged = importlib.import_module(f"{__name__}.averaged")
    if name in averaged.__all__:
        warnings.warn(f"confine_env.analysis.{name} has moved to confine_env.analysis.averaged.{name}",
                      DeprecationWarning, stacklevel=2)
        return getattr(averaged, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
