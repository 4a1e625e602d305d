"""Confinement reward, keep-out cost and termination: pure functions of the batched state.

Definition (R-confinement): every follower strictly within R of ``gamma(t/T)`` and the leader at
least R from it, for all t. The reward per step is

``r = (1/N) sum_i 1[d_i < R] - outside_penalty (1/N) sum_i min(max(0, d_i/R - 1), escape_factor - 1)
- tracking_penalty (1/N) sum_i min(d_i/R, escape_factor) - keepout_penalty c
- leash_penalty (1/M) sum_j min(max(0, e_j/R - leash_factor), 1)
- keepout_margin_penalty (1/M) sum_j min(max(0, 1 - (a_j/R - 1) / keepout_margin), 1)``

plus, with ``shaping_weight = w > 0`` (off by default), the potential-based shaping term
``shaping_gamma Phi(s') - Phi(s)`` of Ng, Harada and Russell (1999), with the potential
``Phi(s) = -w (1/N) sum_i min(d_i/R, escape_factor)`` at the step's start ``s`` and end ``s'``, and
``Phi(s') = 0`` when the episode terminates at ``s'``. Over an episode the shaped discounted return is
the unshaped one plus ``shaping_gamma^T Phi(s_T) - Phi(s_0)`` (``Phi(s_T) = 0`` if it terminated),
so the optimal policies are the same (:func:`potential`; the engine adds the term).

with ``d_i`` the follower-target and ``e_j`` the leader-target distances at the end of the step
and ``a_j`` leader j's closest approach to the target during the step (the last two terms are
off by default: ``leash_factor = inf``, ``keepout_margin = 0``). The cap on the outside term
is its value at the escape radius, so the reward stays bounded even in the step where a follower
escapes. The keep-out cost ``c`` is 1 when the leader came closer than R to the target at any
time during the step, else 0. During a step the leader moves on a straight chord; the target is
taken to move on the chord between its two end positions too (it deviates from that by
``|gamma''| dt^2 / (8 T^2)``), and the closest approach of the two chords is computed exactly.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

__all__ = ["RewardParams", "OutcomeArrays", "reward_params", "closest_approach", "step_outcome", "outcome",
           "potential", "lane_potential"]


class RewardParams(NamedTuple):
    """The reward's constants (a named tuple, so compiled code reads it by name)."""

    R: float
    outside_penalty: float
    keepout_penalty: float
    escape_factor: float
    tracking_penalty: float
    leash_factor: float
    leash_penalty: float
    keepout_margin: float
    keepout_margin_penalty: float
    terminate_on_violation: bool
    terminate_on_keepout: bool
    terminate_on_leash: bool
    shaping_weight: float
    shaping_gamma: float


def reward_params(scenario) -> RewardParams:
    """:class:`RewardParams` of a :class:`~confine_env.core.params.Scenario`."""
    r = scenario.reward
    return RewardParams(float(scenario.physics.R), float(r.outside_penalty), float(r.keepout_penalty),
                        float(r.escape_factor), float(r.tracking_penalty), float(r.leash_factor),
                        float(r.leash_penalty), float(r.keepout_margin), float(r.keepout_margin_penalty),
                        bool(r.terminate_on_violation),
                        bool(r.terminate_on_keepout), bool(r.terminate_on_leash), float(r.shaping_weight),
                        float(r.shaping_gamma))

_jit = numba.njit(cache=True, error_model="numpy", nogil=True)


class OutcomeArrays(NamedTuple):
    """What :func:`step_outcome` writes, per lane (leading size B; ``leader_cost`` is ``(M, B)``)."""

    reward: np.ndarray
    cost: np.ndarray
    confined: np.ndarray  # running: a lane stays confined while every step is (updated in place)
    escaped: np.ndarray
    some_outside: np.ndarray  # some follower at R or beyond
    leader_distance: np.ndarray  # the leaders' closest approach to the target during the step
    leader_cost: np.ndarray  # each leader's own keep-out cost
    beyond_leash: np.ndarray  # some leader ended the step beyond the leash


@numba.njit(inline="always", error_model="numpy")
def closest_approach(ax, ay, bx, by):
    """Minimum of ``|a + s (b - a)|`` over ``s in [0, 1]``."""
    dx = bx - ax
    dy = by - ay
    dd = dx * dx + dy * dy
    s = 0.0
    if dd > 0.0:
        s = min(1.0, max(0.0, -(ax * dx + ay * dy) / dd))
    px = ax + s * dx
    py = ay + s * dy
    return math.sqrt(px * px + py * py)


@numba.njit(inline="always", error_model="numpy")
def lane_potential(fol, target, b, params):
    """The shaping potential ``Phi = -w (1/N) sum_i min(d_i/R, escape_factor)`` of lane ``b``, from
    ``fol (4, N, B)`` and ``target (2, B)``."""
    N = fol.shape[1]
    total = 0.0
    for i in range(N):
        dx = fol[0, i, b] - target[0, b]
        dy = fol[1, i, b] - target[1, b]
        total += min(math.sqrt(dx * dx + dy * dy) / params.R, params.escape_factor)
    return -params.shaping_weight * total / N


@_jit
def potentials_into(fol, target, params, out):
    """:func:`lane_potential` of every lane, into ``out (B,)``."""
    for b in range(fol.shape[2]):
        out[b] = lane_potential(fol, target, b, params)


@_jit
def step_outcome(fol, rel0, leader, target, params, out):
    """Per lane, into ``out`` (:class:`OutcomeArrays`): reward, cost, the running ``confined`` flag,
    escape, whether some follower is at R or beyond, the leaders' closest approach to the target
    during the step, each leader's own keep-out cost and whether some leader ended the step beyond
    the leash.

    ``fol (4, N, B)``, ``rel0 (2, M, B)`` leader-minus-target at the step's start, ``leader
    (2, M, B)`` and ``target (2, B)`` at its end; ``leader_cost`` is ``(M, B)``. The lane's cost is
    1 when any leader came within R.
    """
    N = fol.shape[1]
    R = params.R
    escape_factor = params.escape_factor
    cap = escape_factor - 1.0
    r_escape = escape_factor * R
    for b in range(fol.shape[2]):
        inside = 0.0
        outside = 0.0
        tracking = 0.0
        far = False
        for i in range(N):
            dx = fol[0, i, b] - target[0, b]
            dy = fol[1, i, b] - target[1, b]
            d = math.sqrt(dx * dx + dy * dy)
            tracking += min(d / R, escape_factor)
            if d < R:
                inside += 1.0
            else:
                outside += min(d / R - 1.0, cap)
            if not (d <= r_escape):  # also catches a NaN distance
                far = True
        lead = np.inf
        leash = 0.0
        margin = 0.0
        beyond = False
        for j in range(leader.shape[1]):
            ex = leader[0, j, b] - target[0, b]
            ey = leader[1, j, b] - target[1, b]
            dj = closest_approach(rel0[0, j, b], rel0[1, j, b], ex, ey)
            out.leader_cost[j, b] = 1.0 if dj < R else 0.0
            lead = min(lead, dj)
            if params.keepout_margin > 0.0:  # off by default
                margin += min(max(0.0, 1.0 - (dj / R - 1.0) / params.keepout_margin), 1.0)
            if params.leash_factor < np.inf:  # off by default: no square root on every step
                excess = math.sqrt(ex * ex + ey * ey) / R - params.leash_factor
                beyond = beyond or excess > 0.0
                leash += min(max(0.0, excess), 1.0)
        out.leader_distance[b] = lead
        c = 1.0 if lead < R else 0.0
        out.cost[b] = c
        out.reward[b] = ((inside - params.outside_penalty * outside - params.tracking_penalty * tracking) / N
                         - params.keepout_penalty * c - params.leash_penalty * leash / leader.shape[1]
                         - params.keepout_margin_penalty * margin / leader.shape[1])
        out.confined[b] = out.confined[b] and inside == N and c == 0.0
        out.escaped[b] = far
        out.some_outside[b] = inside < N
        out.beyond_leash[b] = beyond


def potential(followers: np.ndarray, target: np.ndarray, scenario) -> np.ndarray:
    """The shaping potential ``Phi`` (module docstring) of states given as ``followers (..., N, 2+)``
    (positions first) and ``target (..., 2)``, in NumPy (for tools and tests)."""
    r = scenario.reward
    d = np.linalg.norm(np.asarray(followers, float)[..., 0:2] - np.asarray(target, float)[..., None, :], axis=-1)
    return -r.shaping_weight * np.minimum(d / scenario.physics.R, r.escape_factor).mean(axis=-1)


def outcome(fol: np.ndarray, rel0: np.ndarray, leader: np.ndarray, target: np.ndarray, scenario,
            confined: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Python entry to :func:`step_outcome`, returning fresh arrays (for tools and tests)."""
    b = fol.shape[2]
    rel0, leader = np.asarray(rel0, float), np.asarray(leader, float)
    if rel0.ndim == 2:  # one leader
        rel0, leader = rel0[:, None, :], leader[:, None, :]
    arrays = OutcomeArrays(reward=np.empty(b), cost=np.empty(b),
                           confined=np.ones(b, dtype=np.bool_) if confined is None else confined.copy(),
                           escaped=np.empty(b, dtype=np.bool_), some_outside=np.empty(b, dtype=np.bool_),
                           leader_distance=np.empty(b), leader_cost=np.empty((leader.shape[1], b)),
                           beyond_leash=np.empty(b, dtype=np.bool_))
    step_outcome(np.ascontiguousarray(fol, float), np.ascontiguousarray(rel0, float),
                 np.ascontiguousarray(leader, float), np.ascontiguousarray(target, float),
                 reward_params(scenario), arrays)
    return {("outside" if name == "some_outside" else name): value for name, value in arrays._asdict().items()}
