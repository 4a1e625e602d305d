"""Observation encodings: pure functions of the batched state, and their spaces.

The layout (``D = 6 + 4 N`` float32 entries, all relative to the target and normalised) is
specified once, in the Observation Space table of :class:`confine_env.env.ConfineEnv`: leader
position (/ R), target velocity and last leader velocity (/ leader_max_speed), then per follower
its position (/ R) and velocity (/ ``velocity_scale``), clipped to the documented bounds. There is
deliberately no clock: the task is the same at every time, so a policy trained on short horizons
transfers to long ones. ``encoding="sorted"`` lists the followers by decreasing distance from the
target, which makes the observation invariant to follower labels.
"""

from __future__ import annotations

import numba
import numpy as np
from gymnasium import spaces

__all__ = ["ENCODINGS", "OBS_CLIP", "observation_size", "observation_space", "encode", "encode_into"]

ENCODINGS = ("plain", "sorted")
OBS_CLIP = 10.0
_HEAD = 6


def observation_size(n_followers: int) -> int:
    return _HEAD + 4 * n_followers


def observation_space(n_followers: int) -> spaces.Box:
    high = np.full(observation_size(n_followers), OBS_CLIP, dtype=np.float32)
    high[4:6] = 1.0
    low = -high
    return spaces.Box(low, high, dtype=np.float32)


@numba.njit(inline="always")
def _clip(x, bound):
    # NaN maps to 0: it can only come from a non-finite state, which the kernel never accepts.
    return min(bound, max(-bound, x)) if x == x else 0.0


@numba.njit(cache=True, nogil=True)
def encode_into(fol, leader, leader_vel, target, target_vel, inv_r, inv_u, inv_v, sort, out):
    """Write the observations ``(B, D)`` into ``out`` (float32)."""
    N = fol.shape[1]
    order = np.empty(N, dtype=np.int64)
    dist2 = np.empty(N)
    for b in range(fol.shape[2]):
        out[b, 0] = _clip((leader[0, b] - target[0, b]) * inv_r, OBS_CLIP)
        out[b, 1] = _clip((leader[1, b] - target[1, b]) * inv_r, OBS_CLIP)
        out[b, 2] = _clip(target_vel[0, b] * inv_u, OBS_CLIP)
        out[b, 3] = _clip(target_vel[1, b] * inv_u, OBS_CLIP)
        out[b, 4] = _clip(leader_vel[0, b] * inv_u, 1.0)
        out[b, 5] = _clip(leader_vel[1, b] * inv_u, 1.0)
        for i in range(N):
            dx = fol[0, i, b] - target[0, b]
            dy = fol[1, i, b] - target[1, b]
            dist2[i] = -(dx * dx + dy * dy)
            order[i] = i
        if sort:
            order[:] = np.argsort(dist2, kind="mergesort")  # stable: ties keep label order
        for slot in range(N):
            i = order[slot]
            k = _HEAD + 4 * slot
            out[b, k] = _clip((fol[0, i, b] - target[0, b]) * inv_r, OBS_CLIP)
            out[b, k + 1] = _clip((fol[1, i, b] - target[1, b]) * inv_r, OBS_CLIP)
            out[b, k + 2] = _clip(fol[2, i, b] * inv_v, OBS_CLIP)
            out[b, k + 3] = _clip(fol[3, i, b] * inv_v, OBS_CLIP)


def encoding_constants(scenario) -> tuple[float, float, float]:
    """``(1/R, 1/leader_max_speed, 1/velocity_scale)``."""
    return 1.0 / scenario.physics.R, 1.0 / scenario.leader_max_speed, 1.0 / scenario.velocity_scale


def encode(fol, leader, leader_vel, target, target_vel, scenario, encoding: str = "plain") -> np.ndarray:
    """Observations ``(B, D)`` from ``fol (4, N, B)`` and ``leader, leader_vel, target, target_vel (2, B)``."""
    n, b = fol.shape[1], fol.shape[2]
    out = np.empty((b, observation_size(n)), dtype=np.float32)
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (fol, leader, leader_vel, target, target_vel)]
    encode_into(*arrays, *encoding_constants(scenario), encoding == "sorted", out)
    return out
