"""Observation encodings: compiled functions of the batched state, and the spaces they fill.

Every env's observation comes from here: the single env is agent 0 of one leader, the vector
env stacks lanes, and the multi-leader env gives each leader its own view. Agent ``j``'s
observation (``D = 6 + 4 (M - 1) + 4 N`` float32 entries, all relative to the target and
normalised) is

| entries | what | bound |
|---|---|---|
| 0, 1 | own position minus target, / R | 10 |
| 2, 3 | target velocity gamma'(t/T) / T, / leader_max_speed | 10 |
| 4, 5 | own velocity applied in the last step, / leader_max_speed | 1 |
| 6 + 4m, 7 + 4m | other leader m (cyclic order j+1, j+2, ... mod M): position minus target, / R | 10 |
| 8 + 4m, 9 + 4m | other leader m: last velocity, / leader_max_speed | 1 |
| F + 4i, F + 1 + 4i | follower i position minus target, / R (``F = 6 + 4 (M - 1)``) | 10 |
| F + 2 + 4i, F + 3 + 4i | follower i velocity, / velocity_scale | 10 |

With one leader this is the single env's ``6 + 4 N`` layout. Each entry is clipped to the bound
its space declares (:func:`observation_bounds`). The cyclic order makes the observation the same
function for every agent, so one shared policy serves them all. The global ``state`` (for
centralised critics) is every leader's position and velocity in label order, the target
velocity, then the followers.

There is deliberately no clock: the task is the same at every time, so a policy trained on short
horizons transfers to long ones. ``encoding="sorted"`` lists the followers by decreasing distance
from the target, which makes the observation invariant to follower labels.

``encoding="set"`` with ``max_followers=K`` (at least N) gives every follower a slot of five
entries, so that one observation size serves every N from 1 to K:

| entries | what | bound |
|---|---|---|
| F + 5s, F + 1 + 5s | the follower in slot s: position minus target, / R | 10 |
| F + 2 + 5s, F + 3 + 5s | its velocity, / velocity_scale | 10 |
| F + 4 + 5s | 1 if slot s holds a follower, 0 if it is padding | 1 |

Slots 0 .. N - 1 hold the followers in label order; slots N .. K - 1 are all zeros. A
permutation-invariant network (:class:`agents.set_features.FollowerSetExtractor`) reads the slots
as a set, masked by the last entry. The global ``state`` keeps its own layout (no padding).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from gymnasium import spaces

__all__ = [
    "ENCODINGS",
    "POSITION_BOUND",
    "LEADER_VELOCITY_BOUND",
    "ObservationScales",
    "observation_size",
    "head_size",
    "check_encoding",
    "state_size",
    "observation_bounds",
    "state_bounds",
    "observation_space",
    "state_space",
    "observation_scales",
    "encode_agents_into",
    "encode_state_into",
]

ENCODINGS = ("plain", "sorted", "set")
POSITION_BOUND = 10.0  # positions / R, target and follower velocities
LEADER_VELOCITY_BOUND = 1.0  # leader velocities / leader_max_speed: the action box
_HEAD = 6  # own position, target velocity, own velocity
_PER_LEADER = 4
_PER_FOLLOWER = 4
_PER_SLOT = 5  # set encoding: a follower's four entries and its presence flag
PRESENCE_BOUND = 1.0


class ObservationScales(NamedTuple):
    """Normalisers of the encoders (a named tuple, so compiled code reads it by name)."""

    inv_R: float  # 1 / R
    inv_speed: float  # 1 / leader_max_speed
    inv_velocity: float  # 1 / velocity_scale
    sort: bool  # followers by decreasing distance from the target
    slots: int  # set encoding: follower slots (max_followers); 0 for the plain and sorted layouts


def check_encoding(encoding: str, n_followers: int, max_followers: int | None) -> int:
    """The set encoding's slot count (0 for the other encodings); ``ValueError`` for a bad pair."""
    from confine_env.core.params import check_range

    if encoding not in ENCODINGS:
        raise ValueError(f"observation_encoding must be one of {ENCODINGS}, got {encoding!r}")
    if encoding != "set":
        if max_followers is not None:
            raise ValueError(f"max_followers needs observation_encoding='set', got {encoding!r}")
        return 0
    if max_followers is None:
        return int(n_followers)
    check_range("max_followers", max_followers, n_followers, 10_000, integer=True)
    return int(max_followers)


def observation_scales(scenario, encoding: str = "plain", max_followers: int | None = None) -> ObservationScales:
    """The encoders' constants for ``scenario``; ``max_followers`` (set encoding only, default N)
    is the number of follower slots."""
    slots = check_encoding(encoding, scenario.n_followers, max_followers)
    return ObservationScales(1.0 / scenario.physics.R, 1.0 / scenario.leader.max_speed,
                             1.0 / scenario.velocity_scale, encoding == "sorted", slots)


def observation_size(n_followers: int, n_leaders: int = 1, slots: int = 0) -> int:
    """Entries of one agent's observation; ``slots > 0`` is the set encoding's layout."""
    followers = _PER_SLOT * slots if slots else _PER_FOLLOWER * n_followers
    return _HEAD + _PER_LEADER * (n_leaders - 1) + followers


def head_size(n_leaders: int = 1) -> int:
    """Entries before the follower block: the agent itself, the target and the other leaders."""
    return _HEAD + _PER_LEADER * (n_leaders - 1)


def state_size(n_followers: int, n_leaders: int) -> int:
    return _PER_LEADER * n_leaders + 2 + _PER_FOLLOWER * n_followers


def _leader_bounds(n: int) -> np.ndarray:
    return np.tile([POSITION_BOUND, POSITION_BOUND, LEADER_VELOCITY_BOUND, LEADER_VELOCITY_BOUND], n)


def observation_bounds(n_followers: int, n_leaders: int = 1, slots: int = 0) -> np.ndarray:
    """The upper bound of every observation entry (the lower bound is its negative), float32."""
    own = [POSITION_BOUND, POSITION_BOUND, POSITION_BOUND, POSITION_BOUND,
           LEADER_VELOCITY_BOUND, LEADER_VELOCITY_BOUND]
    followers = np.full(_PER_FOLLOWER * n_followers, POSITION_BOUND)
    if slots:
        followers = np.tile([POSITION_BOUND] * _PER_FOLLOWER + [PRESENCE_BOUND], slots)
    parts = [own, _leader_bounds(n_leaders - 1), followers]
    return np.concatenate(parts).astype(np.float32)


def state_bounds(n_followers: int, n_leaders: int) -> np.ndarray:
    """The upper bound of every state entry, float32."""
    parts = [_leader_bounds(n_leaders), [POSITION_BOUND, POSITION_BOUND],
             np.full(_PER_FOLLOWER * n_followers, POSITION_BOUND)]
    return np.concatenate(parts).astype(np.float32)


def observation_space(n_followers: int, n_leaders: int = 1, slots: int = 0) -> spaces.Box:
    high = observation_bounds(n_followers, n_leaders, slots)
    return spaces.Box(-high, high, dtype=np.float32)


def state_space(n_followers: int, n_leaders: int) -> spaces.Box:
    high = state_bounds(n_followers, n_leaders)
    return spaces.Box(-high, high, dtype=np.float32)


@numba.njit(inline="always")
def _clip(x, bound):
    # NaN maps to 0: it can only come from a non-finite state, which the kernel never accepts.
    return min(bound, max(-bound, x)) if x == x else 0.0


@numba.njit(inline="always")
def _follower_entries(x, y, vx, vy, tx, ty, s):
    """One follower's four entries: position minus target ``(tx, ty)``, / R, and velocity."""
    return (_clip((x - tx) * s.inv_R, POSITION_BOUND), _clip((y - ty) * s.inv_R, POSITION_BOUND),
            _clip(vx * s.inv_velocity, POSITION_BOUND), _clip(vy * s.inv_velocity, POSITION_BOUND))


# The encoders run on every lane at every step, so their per-lane cost counts. They fill one group of
# entries for every lane at a time: each group is a short loop over the lanes with no calls in
# it, which LLVM compiles tightly (measured 2-3x faster at 4096 lanes than filling one lane's row
# after another, which needed a call per lane: inlined into that loop, helpers with array
# arguments left reference-count calls on every lane). ``out`` is ``(B, agents, entries)``.
@numba.njit(nogil=True)
def _put_leader(out, j, kp, kv, leaders, target, m, s):
    """Agent ``j``'s entries ``kp, kp + 1`` (leader ``m``'s position minus target, / R) and
    ``kv, kv + 1`` (its last velocity, / leader_max_speed), in every lane; ``leaders`` is the
    pair (positions, last velocities)."""
    leader, leader_vel = leaders
    for b in range(out.shape[0]):
        out[b, j, kp] = _clip((leader[0, m, b] - target[0, b]) * s.inv_R, POSITION_BOUND)
        out[b, j, kp + 1] = _clip((leader[1, m, b] - target[1, b]) * s.inv_R, POSITION_BOUND)
        out[b, j, kv] = _clip(leader_vel[0, m, b] * s.inv_speed, LEADER_VELOCITY_BOUND)
        out[b, j, kv + 1] = _clip(leader_vel[1, m, b] * s.inv_speed, LEADER_VELOCITY_BOUND)


@numba.njit(nogil=True)
def _put_target_velocity(out, j, k, target_vel, s):
    for b in range(out.shape[0]):
        out[b, j, k] = _clip(target_vel[0, b] * s.inv_speed, POSITION_BOUND)
        out[b, j, k + 1] = _clip(target_vel[1, b] * s.inv_speed, POSITION_BOUND)


@numba.njit(nogil=True)
def _put_followers(out, j, k, stride, fol, target, s):
    """Follower ``i``'s entries at ``k + stride i``, in label order, in every lane."""
    for i in range(fol.shape[1]):
        o = k + stride * i
        for b in range(out.shape[0]):
            out[b, j, o], out[b, j, o + 1], out[b, j, o + 2], out[b, j, o + 3] = _follower_entries(
                fol[0, i, b], fol[1, i, b], fol[2, i, b], fol[3, i, b], target[0, b], target[1, b], s)


@numba.njit(nogil=True)
def _put_sorted_followers(out, j, k, fol, target, s, order):
    """The followers' entries from ``k`` in each lane's ``order[b]``."""
    for slot in range(fol.shape[1]):
        o = k + _PER_FOLLOWER * slot
        for b in range(out.shape[0]):
            i = order[b, slot]
            out[b, j, o], out[b, j, o + 1], out[b, j, o + 2], out[b, j, o + 3] = _follower_entries(
                fol[0, i, b], fol[1, i, b], fol[2, i, b], fol[3, i, b], target[0, b], target[1, b], s)


@numba.njit(nogil=True)
def _put_follower_set(out, j, k, fol, target, s):
    """The set encoding's slots from ``k``: the followers in label order, each with its presence
    flag, then all-zero padding."""
    N = fol.shape[1]
    _put_followers(out, j, k, _PER_SLOT, fol, target, s)
    for slot in range(N):
        for b in range(out.shape[0]):
            out[b, j, k + _PER_SLOT * slot + _PER_FOLLOWER] = 1.0
    for slot in range(N, s.slots):
        for b in range(out.shape[0]):
            for c in range(_PER_SLOT):
                out[b, j, k + _PER_SLOT * slot + c] = 0.0


@numba.njit(nogil=True)
def _followers_by_distance(fol, target):
    """``order[b]``: lane ``b``'s followers by decreasing distance from the target, ties in label
    order. A stable insertion sort per lane: for the few followers of a lane it is 3x faster
    than numpy's argsort, which allocates on every lane."""
    N, B = fol.shape[1], fol.shape[2]
    order = np.empty((B, N), dtype=np.int64)
    key = np.empty(N)
    for b in range(B):
        for i in range(N):
            dx = fol[0, i, b] - target[0, b]
            dy = fol[1, i, b] - target[1, b]
            d2 = dx * dx + dy * dy
            j = i
            # strictly nearer ones move back, equal ones keep their order, and a NaN goes last (as in
            # numpy's argsort)
            while j > 0 and (key[j - 1] < d2 or (key[j - 1] != key[j - 1] and d2 == d2)):
                key[j] = key[j - 1]
                order[b, j] = order[b, j - 1]
                j -= 1
            key[j] = d2
            order[b, j] = i
    return order


@numba.njit(cache=True, nogil=True)
def encode_agents_into(fol, leader, leader_vel, target, target_vel, scales, out):
    """Every agent's observation: ``out[b, j]`` (float32, C-contiguous ``(B, M, D)``) from
    ``fol (4, N, B)``, ``leader, leader_vel (2, M, B)`` and ``target, target_vel (2, B)``."""
    M = leader.shape[1]
    if not out.flags.c_contiguous:  # as the state's encoder, whose reshape needs it (every caller's is)
        raise ValueError("encode_agents_into: out must be C-contiguous")
    first = _HEAD + _PER_LEADER * (M - 1)  # the first follower entry
    order = _followers_by_distance(fol, target) if scales.sort else np.empty((0, 0), dtype=np.int64)
    for j in range(M):
        # the head (the module docstring's table): own position 0, 1; target velocity 2, 3; own velocity 4, 5
        _put_leader(out, j, 0, 4, (leader, leader_vel), target, j, scales)
        _put_target_velocity(out, j, 2, target_vel, scales)
        for m in range(1, M):  # the other leaders in cyclic order
            o = _HEAD + _PER_LEADER * (m - 1)
            _put_leader(out, j, o, o + 2, (leader, leader_vel), target, (j + m) % M, scales)
        if scales.slots:
            _put_follower_set(out, j, first, fol, target, scales)
        elif scales.sort:
            _put_sorted_followers(out, j, first, fol, target, scales, order)
        else:
            _put_followers(out, j, first, _PER_FOLLOWER, fol, target, scales)


@numba.njit(cache=True, nogil=True)
def encode_state_into(fol, leader, leader_vel, target, target_vel, scales, out):
    """The global state ``out[b]`` (float32, C-contiguous ``(B, S)``): every leader in label order,
    the target velocity, then the followers (in label order unless ``scales.sort``)."""
    M = leader.shape[1]
    if not out.flags.c_contiguous:
        raise ValueError("encode_state_into: out must be C-contiguous")
    rows = out.reshape((out.shape[0], 1, out.shape[1]))  # one agent: the helpers' layout
    for j in range(M):
        _put_leader(rows, 0, _PER_LEADER * j, _PER_LEADER * j + 2, (leader, leader_vel), target, j, scales)
    k = _PER_LEADER * M
    _put_target_velocity(rows, 0, k, target_vel, scales)
    if scales.sort:
        _put_sorted_followers(rows, 0, k + 2, fol, target, scales, _followers_by_distance(fol, target))
    else:
        _put_followers(rows, 0, k + 2, _PER_FOLLOWER, fol, target, scales)
