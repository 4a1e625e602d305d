"""Turn a policy spec (:mod:`agents.spec`: ``open_loop:cw``, ``zero``, ``random``, a saved SB3 model)
into an object with SB3's ``predict`` protocol."""

from __future__ import annotations

import numpy as np

from agents.open_loop import OpenLoopLeader, PhasedOpenLoopLeaders
from agents.spec import PolicySpec, parse_policy_spec
from confine_env.core.params import Scenario

__all__ = ["ZeroLeader", "RandomLeader", "load_policy", "policy_env_kwargs"]


class ZeroLeader:
    """A leader that stands still."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        return np.zeros(obs.shape[:-1] + (2,)), state


class RandomLeader:
    """Uniform random actions in the action box, from its own seeded generator."""

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        return self.rng.uniform(-1.0, 1.0, obs.shape[:-1] + (2,)), state


def policy_env_kwargs(spec: str | PolicySpec) -> dict:
    """Env options a policy needs: its orbit frequency for ``open_loop:DIR:OMEGA``, the options
    a model was trained with (its residual mode, for instance), those of a wrapper's base."""
    spec = parse_policy_spec(spec)
    if spec.base is not None:
        return policy_env_kwargs(spec.base)
    if spec.kind == "plan":  # plan:none
        return {}
    if spec.kind == "open_loop" and spec.omega is not None:
        return {"omega": spec.omega}
    if spec.kind == "model":
        from agents.sb3 import model_env_kwargs

        return model_env_kwargs(spec.path)
    return {}


def load_policy(spec: str | PolicySpec, scenario: Scenario, planner: dict | None = None):
    """The policy a spec names (:mod:`agents.spec`), built for ``scenario``: with several
    leaders, ``open_loop`` is the phased open-loop leaders. ``planner`` holds
    :class:`agents.planning.PlannerOptions` fields for a ``plan:`` spec.

    Raises:
        ValueError: a bad spec (naming it and the accepted forms), or a kind this function cannot build.
    """
    spec = parse_policy_spec(spec)
    if spec.kind == "plan":
        from agents.planning import PlanningLeader

        return PlanningLeader(None if spec.base is None else load_policy(spec.base, scenario), scenario,
                              **(planner or {}))
    if planner:
        raise ValueError(f"planner options {sorted(planner)} given, but policy spec {spec.text!r} does not plan")
    if spec.kind == "open_loop":
        direction = -1 if spec.direction is None else spec.direction
        if scenario.leader.count > 1:
            return PhasedOpenLoopLeaders(scenario, omega=spec.omega, direction=direction)
        return OpenLoopLeader(scenario, omega=spec.omega, direction=direction)
    if spec.kind == "zero":
        return ZeroLeader()
    if spec.kind == "random":
        return RandomLeader(spec.seed)
    if spec.kind == "model":
        from agents.sb3 import load_sb3_policy

        return load_sb3_policy(spec.path)
    raise ValueError(f"policy spec {spec.text!r}: load_policy cannot build kind {spec.kind!r}")
