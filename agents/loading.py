"""Turn a policy spec (``open_loop``, ``zero``, ``random`` or a saved SB3 model) into an object with
SB3's ``predict`` protocol."""

from __future__ import annotations

import os

import numpy as np

from agents.open_loop import OpenLoopLeader
from confine_env.params import Scenario

__all__ = ["ZeroLeader", "RandomLeader", "load_policy"]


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


def load_policy(spec: str, scenario: Scenario, direction: int = -1, omega: float | None = None,
                phase: float | None = None):
    """``open_loop`` | ``zero`` | ``random`` | path to an SB3 ``.zip`` (PPO or SAC)."""
    if spec == "open_loop":
        if scenario.n_leaders > 1:
            from agents.open_loop import PhasedOpenLoopLeaders

            return PhasedOpenLoopLeaders(scenario, omega=omega, phase=phase, direction=direction)
        return OpenLoopLeader(scenario, omega=omega, phase=phase, direction=direction)
    if spec == "zero":
        return ZeroLeader()
    if spec == "random":
        return RandomLeader()
    if os.path.exists(spec) or os.path.exists(spec + ".zip"):
        from agents.sb3 import load_sb3_policy

        return load_sb3_policy(spec)
    raise ValueError(f"policy must be open_loop, zero, random or a path to an SB3 model, got {spec!r}")
