"""The paper's open-loop periodic leader as an SB3-style policy (see :mod:`confine_env.core.open_loop_path`)."""

from __future__ import annotations

import math

import numpy as np

from agents.path_index import PathIndex
from confine_env.core.open_loop_path import open_loop_actions, open_loop_path
from confine_env.core.params import Scenario, orbit_radius

__all__ = ["OpenLoopLeader", "PhasedOpenLoopLeaders"]


class OpenLoopLeader:
    """Open-loop leader (eq:MainContr, eq:phacon) with SB3's ``predict`` protocol.

    The recurrent ``state`` returned by :meth:`predict` is the step count of each episode, so
    ``stable_baselines3.common.evaluation.evaluate_policy`` scores it like any model, on any
    number of environments. Called without it (``action, _ = leader.predict(obs)``, the loop of
    SB3's tutorials), it reads the step from the observation (:mod:`agents.path_index`) and plays
    the same action, or raises if the observation is on no step of its path. Actions are the
    secant velocities of the closed-form path, so the leader is exactly on it at every control
    instant; they are float64, as the env's action space is (rounded to float32 they would cut
    into the keep-out circle, which the chords clear by about 1e-9 R).

    Args:
        scenario: the task (its T, dt, R, trajectory and speed bound are used).
        omega: orbit angular frequency [rad / time]; default ``scenario.leader.omega``.
        phase: the orbit angle ``phi`` at t = 0 [rad]; default ``scenario.leader.start_phase``.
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
        self.omega = float(scenario.leader.omega if omega is None else omega)
        self.direction = int(direction)
        self.phase = float(scenario.leader.start_phase if phase is None else phase)
        self.radius = orbit_radius(scenario.physics.R, self.omega, scenario.dt) if radius is None else float(radius)
        self._index: PathIndex | None = None  # built by the first predict without a state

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

    def actions_at(self, steps: np.ndarray) -> np.ndarray:
        """The actions ``(n, 2)`` for step counts ``(n,)`` (the last one past the horizon)."""
        return self._actions[np.minimum(steps, len(self._actions) - 1)]

    def steps(self, observation, state=None, episode_start=None) -> np.ndarray:
        """The step count ``(n,)`` of each observation: 0 where an episode starts, else ``state``,
        else read from the observation."""
        obs = np.asarray(observation).reshape(-1, np.shape(observation)[-1])
        n = obs.shape[0]
        start = np.zeros(n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(n)
        if state is not None:
            steps = np.array(state, dtype=np.int64).reshape(n)
        else:
            steps = np.zeros(n, dtype=np.int64)
            if not start.all():
                steps[~start] = self._path_index().steps(obs[~start])
        steps[start] = 0
        return steps

    def _path_index(self) -> PathIndex:
        if self._index is None:
            sc = self.scenario
            if sc.leader.start_phase is None:
                raise ValueError("the env starts the leader at a random phase, so the step cannot be read from "
                                 "the observation; pass the state that predict returns back to it")
            # the env starts the leader on its own orbit and this leader adds its secants from there
            phi = sc.leader.start_phase
            rho = orbit_radius(sc.physics.R, sc.leader.omega, sc.dt)
            start = sc.trajectory.position(np.zeros(1))[:, 0] + rho * np.array([math.cos(phi), math.sin(phi)])
            path = self.leader_position(np.arange(len(self._actions) + 1) * sc.dt)
            self._index = PathIndex(sc, path - path[:, :1] + start[:, None], self._actions)
        return self._index

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        steps = self.steps(observation, state, episode_start)
        actions = self.actions_at(steps)
        return (actions if np.ndim(observation) == 2 else actions[0]), steps + 1


class PhasedOpenLoopLeaders:
    """M open-loop leaders on the same orbit, leader j at phase ``phi + 2 pi j / M`` (the
    multi-leader baseline). ``predict`` returns actions ``(n_envs, M, 2)`` (or ``(M, 2)``) and
    :meth:`actions` the dict a PettingZoo env takes."""

    acts_for_all_leaders = True  # one predict call returns every leader's action (core.policy.leader_actions)

    def __init__(self, scenario: Scenario, omega: float | None = None, phase: float | None = None,
                 direction: int = 1, radius: float | None = None):
        m = scenario.leader.count
        phi = float(scenario.leader.start_phase if phase is None else phase)
        self.leaders = [OpenLoopLeader(scenario, omega, phi + 2.0 * np.pi * j / m, direction, radius) for j in range(m)]

    @classmethod
    def from_env(cls, env, direction: int = 1, **kwargs) -> PhasedOpenLoopLeaders:
        return cls(env.scenario, direction=direction, **kwargs)

    def actions(self, step: int) -> dict[str, np.ndarray]:
        return {f"leader_{j}": leader.action(step) for j, leader in enumerate(self.leaders)}

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        # one step count for all: leader 0's own entries (0..5) locate it when no state is passed
        steps = self.leaders[0].steps(observation, state, episode_start)
        actions = np.stack([leader.actions_at(steps) for leader in self.leaders], axis=-2)
        return (actions if np.ndim(observation) == 2 else actions[0]), steps + 1
