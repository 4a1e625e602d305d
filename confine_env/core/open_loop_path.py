"""The paper's open-loop leader path (eq:MainContr, eq:phacon) and its secant actions.

``p_l(t) = gamma(t/T) + rho [cos(d omega t + phi), sin(d omega t + phi)]`` (eq:xlylSolns with
erratum 2 fixed), ``d = +1`` counter-clockwise as in eq:MainContr, ``d = -1`` clockwise as in
eq:RedSys (docs: notes on the paper, erratum 1). Holding each velocity for ``dt``, the secant
``(p_l(t_{k+1}) - p_l(t_k)) / dt`` puts the leader exactly on this path at every control
instant. Between instants it moves on the chord, which dips ``rho (1 - cos(omega dt / 2))``
inside the circle; the default ``rho = R / cos(omega dt / 2)`` (:func:`confine_env.core.params.orbit_radius`) keeps
the whole chord at least R from the target, as the Definition demands.

Used by :class:`agents.OpenLoopLeader` (the baseline policy) and by the env's residual mode.
"""

from __future__ import annotations

import math

import numpy as np

from confine_env.core.params import Scenario, orbit_radius

__all__ = ["open_loop_path", "open_loop_actions"]


def open_loop_path(scenario: Scenario, t, omega: float, phase: float, direction: int, radius: float) -> np.ndarray:
    """Closed-form leader positions ``(2, len(t))``."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    angle = direction * omega * t + phase
    return scenario.trajectory.position(t / scenario.T) + radius * np.stack([np.cos(angle), np.sin(angle)])


def open_loop_actions(scenario: Scenario, omega: float | None = None, phase: float | None = None,
                      direction: int = 1, radius: float | None = None) -> np.ndarray:
    """Normalised secant actions ``(max_steps, 2)`` of the open-loop leader, float64.

    Raises:
        ValueError: a parameter is out of range, or an action component exceeds 1 (the secant
            velocity is above ``leader_max_speed``, which bounds each velocity component).
    """
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 (counter-clockwise) or -1 (clockwise), got {direction!r}")
    omega = float(scenario.leader.omega if omega is None else omega)
    if not (math.isfinite(omega) and 0 <= omega < math.pi / scenario.dt):
        raise ValueError(f"omega must be in [0, pi / dt) = [0, {math.pi / scenario.dt:.4g}), got {omega!r}")
    if phase is None:
        phase = scenario.leader.start_phase
    if phase is None:
        raise ValueError("phase is required when the scenario's leader_start_phase is random (None)")
    radius = orbit_radius(scenario.physics.R, omega, scenario.dt) if radius is None else float(radius)
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be a finite number > 0, got {radius!r}")
    k = np.arange(scenario.max_steps + 1)
    path = open_loop_path(scenario, k * scenario.dt, omega, float(phase), direction, radius)
    actions = (np.diff(path, axis=1) / scenario.dt).T / scenario.leader.max_speed
    worst = float(np.max(np.abs(actions)))
    if worst > 1.0 + 1e-12:
        raise ValueError(
            f"the open-loop leader (omega={omega}, radius={radius:.6g}) needs a velocity component of "
            f"{worst * scenario.leader.max_speed:.4g}, above leader_max_speed={scenario.leader.max_speed}; "
            "raise leader_max_speed or lower omega"
        )
    return np.clip(actions, -1.0, 1.0)
