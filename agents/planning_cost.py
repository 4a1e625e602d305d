"""The planner's rollout cost: a function of the batched engine state, step by step.

A planning leader (:class:`agents.planning.PlanningLeader`) rolls candidate futures forward in a
:class:`~confine_env.core.engine.BatchEngine` and keeps the cheapest. The cost of one rollout lane is

``failure * (1 + steps_left / horizon_steps)``, once, at the step where the Definition first
fails in that lane (``engine.confined`` turns false, or the episode terminates), so that an early
failure costs more than a late one; plus, at every step while the lane is still confined,

``margin * (1 / horizon_steps) * (1/N) sum_i max(0, d_i / R - margin_radius)^2``

with ``d_i`` the follower-target distances: a pull towards keeping the followers away from the
boundary even when no failure is in sight. The Definition itself is the engine's (computed once,
by :mod:`confine_env.core.rewards`); this module only adds the margin term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from confine_env.core.params import check_range

__all__ = ["PlanCost", "RolloutCost"]


@dataclass(frozen=True)
class PlanCost:
    """Weights of the rollout cost (see the module docstring).

    Attributes:
        failure: cost of a rollout in which the Definition fails, doubled for a failure at its
            first step and falling linearly to ``failure`` at its last [-].
        margin: weight of the mean squared excess of ``d_i / R`` over ``margin_radius``,
            averaged over the horizon [-].
        margin_radius: the fraction of R beyond which a follower starts to cost [-].
    """

    failure: float = 1.0
    margin: float = 1.0
    margin_radius: float = 0.8

    def __post_init__(self) -> None:
        check_range("failure", self.failure, 0.0, None)
        check_range("margin", self.margin, 0.0, None)
        check_range("margin_radius", self.margin_radius, 0.0, 1.0)


class RolloutCost:
    """The running cost of K rollout lanes over ``horizon_steps`` steps."""

    def __init__(self, weights: PlanCost, lanes: int, horizon_steps: int, R: float):
        self.weights = weights
        self.horizon_steps = int(horizon_steps)
        self.R = float(R)
        self.total = np.zeros(lanes)
        self.alive = np.ones(lanes, dtype=bool)  # confined so far
        self.max_excess = np.zeros(lanes)  # the largest d_i / R - margin_radius seen while alive

    def add_step(self, step: int, fol: np.ndarray, target_pos: np.ndarray, confined: np.ndarray,
                 terminated: np.ndarray) -> None:
        """Account for the state after rollout step ``step`` (0-based)."""
        w = self.weights
        constants = _CostConstants(self.R, w.failure, w.margin, w.margin_radius, self.horizon_steps)
        _add_step(fol, target_pos, confined, terminated, step, constants, (self.total, self.alive, self.max_excess))

    @property
    def untroubled(self) -> np.ndarray:
        """Lanes that stayed confined with every follower inside ``margin_radius * R``."""
        return self.alive & (self.max_excess <= 0.0)


class _CostConstants(NamedTuple):
    R: float
    failure: float
    margin: float
    margin_radius: float
    horizon_steps: int


@numba.njit(cache=True, nogil=True)
def _add_step(fol, target_pos, confined, terminated, step, constants, running):
    """Add rollout step ``step``'s cost to ``running``, the arrays ``(total, alive, max_excess)``."""
    R, failure, margin, margin_radius, horizon_steps = constants
    total, alive, max_excess = running
    n = fol.shape[1]
    for b in range(fol.shape[2]):
        if not alive[b]:
            continue
        if terminated[b] or not confined[b]:
            alive[b] = False
            total[b] += failure * (1.0 + (horizon_steps - 1 - step) / horizon_steps)
            continue
        excess = 0.0
        for i in range(n):
            dx = fol[0, i, b] - target_pos[0, b]
            dy = fol[1, i, b] - target_pos[1, b]
            e = math.sqrt(dx * dx + dy * dy) / R - margin_radius
            if e > 0.0:
                excess += e * e
            max_excess[b] = max(max_excess[b], e)
        total[b] += margin * excess / (n * horizon_steps)
