"""The paper's open-loop periodic leader as an SB3-style policy (see :mod:`confine_env.open_loop`)."""

from __future__ import annotations

import numpy as np

from confine_env.open_loop import open_loop_actions, open_loop_path, orbit_radius
from confine_env.params import Scenario

__all__ = ["OpenLoopLeader", "PhasedOpenLoopLeaders"]


class OpenLoopLeader:
    """Open-loop leader (eq:MainContr, eq:phacon) with SB3's ``predict`` protocol.

    The recurrent ``state`` returned by :meth:`predict` is the step count of each episode, so
    ``stable_baselines3.common.evaluation.evaluate_policy`` scores it like any model, on any
    number of environments. Actions are the secant velocities of the closed-form path, so the
    leader is exactly on it at every control instant; they are float64 (a float32 action would
    move the leader off the path by about 1e-8 per step).

    Args:
        scenario: the task (its T, dt, R, trajectory and speed bound are used).
        omega: orbit angular frequency [rad / time]; default ``scenario.omega``.
        phase: the orbit angle ``phi`` at t = 0 [rad]; default ``scenario.leader_start_phase``.
        direction: +1 counter-clockwise (eq:MainContr), -1 clockwise (eq:RedSys).
        radius: orbit radius ``rho``; default ``R / cos(omega dt / 2)``, which keeps every chord
            at least R from the target.

    Raises:
        ValueError: a parameter is out of range, or the secant velocity exceeds the speed bound.
    """

    def __init__(self, scenario: Scenario, omega: float | None = None, phase: float | None = None,
                 direction: int = 1, radius: float | None = None):
        self._actions = open_loop_actions(scenario, omega, phase, direction, radius)  # validates every argument
        self.scenario = scenario
        self.omega = float(scenario.omega if omega is None else omega)
        self.direction = int(direction)
        self.phase = float(scenario.leader_start_phase if phase is None else phase)
        self.radius = orbit_radius(scenario, self.omega) if radius is None else float(radius)

    @classmethod
    def from_env(cls, env, direction: int = 1, phase: float | None = None, omega: float | None = None,
                 radius: float | None = None) -> OpenLoopLeader:
        """Build from a ``ConfineEnv`` (wrapped or not), a vector env or an SB3 adapter."""
        scenario = getattr(env, "scenario", None)
        if scenario is None:
            scenario = env.get_wrapper_attr("scenario") if hasattr(env, "get_wrapper_attr") else env.unwrapped.scenario
        return cls(scenario, omega=omega, phase=phase, direction=direction, radius=radius)

    def leader_position(self, t) -> np.ndarray:
        """Closed-form leader positions ``(2, len(t))``."""
        return open_loop_path(self.scenario, t, self.omega, self.phase, self.direction, self.radius)

    def action(self, step: int) -> np.ndarray:
        """The normalised secant velocity for control step ``step`` (float64)."""
        return self._actions[min(int(step), len(self._actions) - 1)].copy()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation)
        batched = obs.ndim == 2
        n = obs.shape[0] if batched else 1
        steps = np.zeros(n, dtype=np.int64) if state is None else np.array(state, dtype=np.int64).reshape(n)
        if episode_start is not None:
            steps[np.asarray(episode_start, dtype=bool).reshape(n)] = 0
        actions = self._actions[np.minimum(steps, len(self._actions) - 1)]
        return (actions if batched else actions[0]), steps + 1


class PhasedOpenLoopLeaders:
    """M open-loop leaders on the same orbit, leader j at phase ``phi + 2 pi j / M`` (the
    multi-leader baseline). ``predict`` returns actions ``(n_envs, M, 2)`` (or ``(M, 2)``) and
    :meth:`actions` the dict a PettingZoo env takes."""

    def __init__(self, scenario: Scenario, omega: float | None = None, phase: float | None = None,
                 direction: int = 1, radius: float | None = None):
        m = scenario.n_leaders
        phi = float(scenario.leader_start_phase if phase is None else phase)
        self.leaders = [OpenLoopLeader(scenario, omega, phi + 2.0 * np.pi * j / m, direction, radius) for j in range(m)]

    @classmethod
    def from_env(cls, env, direction: int = 1, **kwargs) -> PhasedOpenLoopLeaders:
        return cls(env.scenario, direction=direction, **kwargs)

    def actions(self, step: int) -> dict[str, np.ndarray]:
        return {f"leader_{j}": leader.action(step) for j, leader in enumerate(self.leaders)}

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        parts = [leader.predict(observation, state, episode_start) for leader in self.leaders]
        actions = np.stack([p[0] for p in parts], axis=-2)
        return actions, parts[0][1]
