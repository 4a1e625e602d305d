"""The paper's open-loop periodic leader, eq:MainContr and eq:phacon, as an SB3-style policy.

The closed-form leader path is ``p_l(t) = gamma(t/T) + rho [cos(d omega t + phi), sin(d omega t + phi)]``
(eq:xlylSolns with erratum 2 fixed), ``d = +1`` counter-clockwise as in eq:MainContr, ``d = -1``
clockwise as in the reduced system eq:RedSys (PAPER-NOTES, erratum 1). In discrete time the
leader holds each velocity for ``dt``, so the policy outputs the secant velocity
``(p_l(t_{k+1}) - p_l(t_k)) / dt``: the leader is then exactly on the closed-form path at every
control instant. Between instants it moves on the chord, which dips ``rho (1 - cos(omega dt / 2))``
inside the circle; the default ``rho = R / cos(omega dt / 2)`` (``Scenario.orbit_radius``) keeps
the whole chord at least R from the target, as the Definition demands.
"""

from __future__ import annotations

import math

import numpy as np

from confine_env.params import Scenario

__all__ = ["OpenLoopLeader"]


class OpenLoopLeader:
    """Open-loop leader with SB3's ``predict(obs, state, episode_start, deterministic)`` protocol.

    The recurrent ``state`` returned by :meth:`predict` is the step count of each episode, so
    ``stable_baselines3.common.evaluation.evaluate_policy`` scores it like any model, on any
    number of environments. The action at step k is precomputed from the closed form.

    Args:
        scenario: the task (its T, dt, R, trajectory and speed bound are used).
        omega: orbit angular frequency [rad / time]; default ``scenario.omega``.
        phase: the orbit angle ``phi`` at t = 0 [rad]; default ``scenario.leader_start_phase``.
        direction: +1 counter-clockwise (eq:MainContr), -1 clockwise (eq:RedSys).
        radius: orbit radius ``rho``; default ``R / cos(omega dt / 2)`` (see the module docstring).

    Raises:
        ValueError: a parameter is out of range, or the secant velocity exceeds the env's speed
            bound (``leader_max_speed`` bounds each velocity component).
    """

    def __init__(self, scenario: Scenario, omega: float | None = None, phase: float | None = None,
                 direction: int = 1, radius: float | None = None):
        if direction not in (1, -1):
            raise ValueError(f"direction must be +1 (counter-clockwise) or -1 (clockwise), got {direction!r}")
        self.scenario = scenario
        self.omega = float(scenario.omega if omega is None else omega)
        if not (math.isfinite(self.omega) and self.omega >= 0 and self.omega * scenario.dt < math.pi):
            raise ValueError(f"omega must be in [0, pi / dt) = [0, {math.pi / scenario.dt:.4g}), got {omega!r}")
        if phase is None:
            phase = scenario.leader_start_phase
        if phase is None:
            raise ValueError("phase is required when the scenario's leader_start_phase is random (None)")
        self.phase = float(phase)
        self.direction = int(direction)
        default_rho = scenario.physics.R / math.cos(0.5 * self.omega * scenario.dt) * (1.0 + 1e-9)
        self.radius = float(default_rho if radius is None else radius)
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"radius must be a finite number > 0, got {radius!r}")
        k = np.arange(scenario.max_steps + 1)
        path = self.leader_position(k * scenario.dt)
        self._actions = (np.diff(path, axis=1) / scenario.dt).T / scenario.leader_max_speed
        worst = float(np.max(np.abs(self._actions)))
        if worst > 1.0 + 1e-12:
            need = worst * scenario.leader_max_speed
            raise ValueError(
                f"the open-loop leader (omega={self.omega}, radius={self.radius:.6g}) needs a velocity "
                f"component of {need:.4g}, above leader_max_speed={scenario.leader_max_speed}; raise "
                "leader_max_speed or lower omega"
            )

    @classmethod
    def from_env(cls, env, direction: int = 1, phase: float | None = None, omega: float | None = None,
                 radius: float | None = None) -> OpenLoopLeader:
        """Build from a ``ConfineEnv`` (wrapped or not) or a vector env with a ``scenario``."""
        scenario = getattr(env, "scenario", None)
        if scenario is None:
            scenario = env.get_wrapper_attr("scenario") if hasattr(env, "get_wrapper_attr") else env.unwrapped.scenario
        return cls(scenario, omega=omega, phase=phase, direction=direction, radius=radius)

    def leader_position(self, t) -> np.ndarray:
        """Closed-form leader positions ``(2, len(t))`` (eq:xlylSolns, erratum 2 fixed)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        sc = self.scenario
        angle = self.direction * self.omega * t + self.phase
        return sc.trajectory.position(t / sc.T) + self.radius * np.stack([np.cos(angle), np.sin(angle)])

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
        idx = np.minimum(steps, len(self._actions) - 1)
        actions = self._actions[idx]
        return (actions if batched else actions[0]), steps + 1
