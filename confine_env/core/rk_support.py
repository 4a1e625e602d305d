"""The work arrays that the kernel's Runge-Kutta steps share, and the helpers every step uses.

The scheduler's work arrays are ``[follower, row, slot]`` with constant inner extents. ``Z`` holds
each slot's state, rows 0-3, and its first stage f(state), rows 4-7 (the last stage of the
previous accepted step: FSAL). A substep writes its result into ``ZS`` in the same layout: the
new state, its last stage and, in row 8, each follower's error ratio. So an accepted step's
result is the next ``Z`` as it stands: the scheduler overwrites the rejected slots' results with
their old values, then copies rows 0-7 of ``ZS`` into ``Z`` (whose row 8 goes unused). Copying
the accepted slots alone vectorises into masked stores, which are slow on some cores. ``L``
rows 0-3 hold the leader's position and velocity ``[row, leader, slot]``. The stage-major steps
work in row-major copies ``[row, follower, slot]``: LLVM vectorises their loops in that layout
only, and the register steps' in the first only (the performance page has the measurements).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["Z_ROWS", "CARRIED", "SAFETY", "MAX_GROWTH", "MAX_SHRINK", "error_ratio", "error_ratio_pair",
           "step_factor", "stage_leader", "to_rows", "from_rows"]

Z_ROWS = 9
CARRIED = 8  # rows a slot carries from substep to substep: its state and first stage

# Step-size controller: h <- h * clip(SAFETY q^(-1/root), MAX_SHRINK, MAX_GROWTH) for error ratio q.
SAFETY = 0.9
MAX_GROWTH = 5.0
MAX_SHRINK = 0.2
ERR_FLOOR = 1e-300  # an error estimate of exactly 0 grows the step by MAX_GROWTH, not 1/0


@numba.njit(inline="always")
def step_factor(q, root):
    """The controller's factor ``clip(SAFETY q^(-1/root), MAX_SHRINK, MAX_GROWTH)``; roots 4 and 8
    (DOPRI5's and DOP853's) by square roots, which are cheaper than ``pow``."""
    q = max(q, ERR_FLOOR)
    if root == 4:
        r = math.sqrt(math.sqrt(q))
    elif root == 8:
        r = math.sqrt(math.sqrt(math.sqrt(q)))
    else:
        r = q ** (1.0 / root)
    return min(MAX_GROWTH, max(MAX_SHRINK, SAFETY / r))


@numba.njit(inline="always")
def error_ratio(e, y0, y1, rtol, atol):
    """One component's error ratio ``e / (atol + rtol max(|y0|, |y1|))``; inf if it or the new
    value ``y1`` is not finite (so the step is rejected and shrunk)."""
    q = e / (atol + rtol * max(abs(y0), abs(y1)))
    return np.inf if not (q < np.inf) or not (abs(y1) < np.inf) else q


@numba.njit(inline="always")
def error_ratio_pair(e, e_low, y0, y1, rtol, atol):
    """DOP853's combined error ratio of one component, ``q^2 / sqrt(q^2 + 0.01 q_low^2)`` for the
    ratios ``q`` of the 5th-order estimate ``e`` and ``q_low`` of the 3rd-order ``e_low`` (Hairer's
    dop853.f takes the same combination of whole-vector norms); inf if it or ``y1`` is not finite."""
    scale = atol + rtol * max(abs(y0), abs(y1))
    q, q_low = e / scale, e_low / scale
    d = q * q + 0.01 * (q_low * q_low)
    q = 0.0 if d == 0.0 else q * q / math.sqrt(d)
    return np.inf if not (q < np.inf) or not (abs(y1) < np.inf) else q


@numba.njit(inline="always")
def stage_leader(lx, ly, L, tau, hs, c, b0, b1):
    """Leader positions at the stage time ``tau + c h`` of slots ``b0 .. b1``."""
    for j in range(L.shape[1]):
        for b in range(b0, b1):
            ts = tau[b] + c * hs[b]
            lx[j, b] = L[0, j, b] + L[2, j, b] * ts
            ly[j, b] = L[1, j, b] + L[3, j, b] * ts


@numba.njit(inline="always")
def to_rows(A, out, r0, rows, b0, b1):
    """``out[r, i, s] = A[i, r0 + r, s]`` for rows ``r < rows`` and slots ``b0 .. b1``."""
    for r in range(rows):
        for i in range(A.shape[0]):
            for s in range(b0, b1):
                out[r, i, s] = A[i, r0 + r, s]


@numba.njit(inline="always")
def from_rows(A, out, rows, nb):
    """``out[i, r, s] = A[r, i, s]`` for rows ``< rows`` and slots ``< nb``."""
    for i in range(out.shape[0]):
        for r in range(rows):
            for s in range(nb):
                out[i, r, s] = A[r, i, s]
