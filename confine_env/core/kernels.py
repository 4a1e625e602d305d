"""The physics: follower dynamics of eq:MainSys and its error-controlled integrator (numba).

This is the only implementation of the follower dynamics in the project. Every env, the analysis
tools and the benchmark call it.

Layout. Follower states are a structure of arrays ``fol[c, i, b]``: component ``c`` in
``(x, y, v_x, v_y)``, follower ``i < N``, episode (lane) ``b < B``. The lane index is innermost,
so LLVM vectorises the loops across episodes. A single environment is the case ``B = 1``.

Leader. Over one control interval the leader moves at constant velocity ``u`` (zero-order
hold), so its path is exactly ``p_l(t0 + s) = p_l(t0) + u s``.

Integrator. Dormand-Prince 5(4) with an embedded error estimate and a step-size controller per
lane (``h <- h * clip(SAFETY q^(-1/4), MAX_SHRINK, MAX_GROWTH)`` for error ratio q: the exponent
1/4 instead of the textbook 1/5 is slightly more cautious and costs two square roots instead of a
``pow``). Each lane takes as many substeps as its own error demands (many in close passes, few in
ordinary motion). The suggested substep ``h[b]`` is carried from one interval to the next (it is
part of the episode state).

Scheduling. Lanes are integrated ``_BLOCK`` at a time, each in a slot of the block's work arrays,
all slots advancing together through the same vectorised arithmetic, one substep at a time. A
lane that finishes its interval hands its slot to the next waiting lane at once, so a lane in a
close pass holds back no other. Two paths do the arithmetic: for uncoupled followers, one leader
and integer alpha (the paper's setting) each follower's seven stages stay in registers; coupled
followers, several leaders and other alpha go stage-major, each stage one pass over all followers
(the consensus term needs every follower's stage value). Both perform each lane's floating-point
operations in the same order, so they agree bit for bit, and a lane's arithmetic never depends on
the other lanes or on its slot: lane b of a batch is bit-identical to the same episode simulated
alone, with or without threads.

Powers. ``|d|^(2 alpha) = (r^2)^alpha`` is computed in :func:`inv_pow`, the one place that
decides it: integer alpha by repeated squaring, half-integer alpha by squaring and one sqrt,
anything else by ``pow`` (correct, about 10x slower).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

__all__ = [
    "POW_GENERAL",
    "POW_INTEGER",
    "POW_HALF_INTEGER",
    "STATUS_OK",
    "STATUS_FAILED",
    "R2_FLOOR",
    "FLOPS_PER_FOLLOWER_SUBSTEP",
    "KernelParams",
    "inv_pow",
    "power_mode",
    "kernel_args",
    "integrate_into",
    "integrate_interval",
    "follower_derivative",
]

POW_GENERAL, POW_INTEGER, POW_HALF_INTEGER = 0, 1, 2
STATUS_OK, STATUS_FAILED = 0, 1
_MAX_POW_BITS = 6  # repeated squaring covers integer parts of alpha below 2**6
R2_FLOOR = 1e-300  # keeps the divisor provably positive (and the loop vectorisable)

# Step-size controller: h <- h * clip(SAFETY q^(-1/4), MAX_SHRINK, MAX_GROWTH) for error ratio q.
SAFETY = 0.9
MAX_GROWTH = 5.0
MAX_SHRINK = 0.2
MIN_STEP_FRACTION = 1e-13  # a lane whose step falls below this fraction of dt has failed
_ERR_FLOOR = 1e-300  # an error estimate of exactly 0 grows the step by MAX_GROWTH, not 1/0

_jit = numba.njit(cache=True, error_model="numpy", nogil=True)

# Dormand-Prince 5(4) tableau (Hairer, Norsett & Wanner, Solving ODEs I, Table II.5.2).
_C2, _C3, _C4, _C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
_A21 = 1 / 5
_A31, _A32 = 3 / 40, 9 / 40
_A41, _A42, _A43 = 44 / 45, -56 / 15, 32 / 9
_A51, _A52, _A53, _A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
_A61, _A62, _A63, _A64, _A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
_B1, _B3, _B4, _B5, _B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
# 5th-order minus embedded 4th-order weights: the local error estimate.
_E1, _E3, _E4, _E5, _E6, _E7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40
# Floating-point operations per follower-substep of the register path (one leader, integer alpha),
# each +, -, *, / one, max and abs none: 6 right-hand sides of 25 (2 for d, 3 for |d|^2, 12 for the
# power by squaring over _MAX_POW_BITS bits, 1 division, 1 for A, 2 for g d, 4 for the damping),
# 46 per component for the six stage combinations (one of m stages costs 2 m + 1), 6 per stage for
# 5 stage times and leader positions, 15 per component for the error ratio. The benchmark's
# fraction of peak uses it.
FLOPS_PER_FOLLOWER_SUBSTEP = 6 * 25 + 4 * 46 + 5 * 6 + 4 * 15
_BLOCK = 64  # slots integrated together: a block's work arrays stay in the L1 cache for small N
_FRESH_PASS = 16  # stage-major path: refilled slots' first stages in one pass over all when >= 1 / this


class KernelParams(NamedTuple):
    """The kernel's parameters (numba passes a named tuple by value): see :func:`kernel_args`."""

    A: float
    k: float
    power_mode: int
    power_n: int
    alpha: float
    laplacian: np.ndarray  # (N, N) graph Laplacian of the consensus coupling
    consensus_position_gain: float
    consensus_velocity_gain: float
    coupled: bool
    rtol: float
    atol: float


def power_mode(alpha: float) -> tuple[int, int]:
    """How ``(r^2)^alpha`` is computed: ``(POW_INTEGER | POW_HALF_INTEGER | POW_GENERAL, n)``."""
    two_alpha = 2.0 * float(alpha)
    n = int(math.floor(alpha))
    if two_alpha == round(two_alpha) and n < 2**_MAX_POW_BITS:
        return (POW_INTEGER if float(alpha) == n else POW_HALF_INTEGER), n
    return POW_GENERAL, 0


@numba.njit(inline="always", error_model="numpy")
def inv_pow(r2, mode, n, alpha):
    """``r2^(-alpha)`` for ``r2 > 0``."""
    if mode == POW_GENERAL:
        return r2 ** (-alpha)
    p = 1.0
    base = r2
    m = n
    for _ in range(_MAX_POW_BITS):
        p *= base if (m & 1) else 1.0
        base *= base
        m >>= 1
    if mode == POW_HALF_INTEGER:
        p *= math.sqrt(r2)
    return 1.0 / p


# ---------------------------------------------------------------- the dynamics (eq:MainSys)
class Force(NamedTuple):
    """The scalars of eq:MainSys. Hot loops take these, not :class:`KernelParams`: passing a tuple
    that holds an array (the Laplacian) into an inlined helper costs a reference count each time."""

    A: float
    k: float
    power_mode: int
    power_n: int
    alpha: float


@numba.njit(inline="always")
def _force(P):
    return Force(P.A, P.k, P.power_mode, P.power_n, P.alpha)


@numba.njit(inline="always", error_model="numpy")
def repulsion(px, py, lx, ly, F, mode):
    """eq:MainSys's repulsion ``A d / |d|^(2 alpha)``, ``d = p - p_l``, of one leader at ``(lx, ly)``.
    ``mode`` is ``F.power_mode``, or that value as a constant where the caller knows it."""
    dx = px - lx
    dy = py - ly
    r2 = max(dx * dx + dy * dy, R2_FLOOR)
    g = F.A * inv_pow(r2, mode, F.power_n, F.alpha)
    return g * dx, g * dy


@numba.njit(inline="always", error_model="numpy")
def _f(z, lx, ly, F, mode):
    """eq:MainSys for one follower ``z = (x, y, v_x, v_y)`` and one leader: ``dz/dt``."""
    gx, gy = repulsion(z[0], z[1], lx, ly, F, mode)
    return z[2], z[3], gx - F.k * z[2], gy - F.k * z[3]


@_jit
def _rhs(y, lx, ly, out, o, b0, b1, P):
    """``out[o:o + 4] = f(y[0:4])`` for lanes ``b0 .. b1`` of arrays ``[component, follower, lane]``:
    eq:MainSys with the repulsions of every leader summed (``lx, ly`` are ``(M, lanes)``), plus the
    Remark's consensus term."""
    N = y.shape[1]
    F = _force(P)
    for i in range(N):
        for b in range(b0, b1):
            gx, gy = repulsion(y[0, i, b], y[1, i, b], lx[0, b], ly[0, b], F, F.power_mode)
            out[o, i, b] = y[2, i, b]
            out[o + 1, i, b] = y[3, i, b]
            out[o + 2, i, b] = gx - F.k * y[2, i, b]
            out[o + 3, i, b] = gy - F.k * y[3, i, b]
    for j in range(1, lx.shape[0]):  # further leaders (the multi-leader env)
        for i in range(N):
            for b in range(b0, b1):
                gx, gy = repulsion(y[0, i, b], y[1, i, b], lx[j, b], ly[j, b], F, F.power_mode)
                out[o + 2, i, b] += gx
                out[o + 3, i, b] += gy
    if P.coupled:
        lap, cp, cv = P.laplacian, P.consensus_position_gain, P.consensus_velocity_gain
        for i in range(N):
            for j in range(N):
                w = lap[i, j]
                if w != 0.0:
                    for b in range(b0, b1):
                        out[o + 2, i, b] -= w * (cp * y[0, j, b] + cv * y[2, j, b])
                        out[o + 3, i, b] -= w * (cp * y[1, j, b] + cv * y[3, j, b])


# ------------------------------------------------------ Dormand-Prince arithmetic, one place each
# Stage combinations ``y + h (a_1 k_1 + ...)``, summed left to right. Both paths use these, so a
# lane's floating-point operations are the same in either (and the same as before the paths).
@numba.njit(inline="always")
def _lc1(y, h, a0, k0):
    return y + h * (a0 * k0)


@numba.njit(inline="always")
def _lc2(y, h, a0, k0, a1, k1):
    return y + h * (a0 * k0 + a1 * k1)


@numba.njit(inline="always")
def _lc3(y, h, a0, k0, a1, k1, a2, k2):
    return y + h * (a0 * k0 + a1 * k1 + a2 * k2)


@numba.njit(inline="always")
def _lc4(y, h, a0, k0, a1, k1, a2, k2, a3, k3):
    return y + h * (a0 * k0 + a1 * k1 + a2 * k2 + a3 * k3)


@numba.njit(inline="always")
def _lc5(y, h, a0, k0, a1, k1, a2, k2, a3, k3, a4, k4):
    return y + h * (a0 * k0 + a1 * k1 + a2 * k2 + a3 * k3 + a4 * k4)


@numba.njit(inline="always")
def _error_estimate(h, k0, k2, k3, k4, k5, k6):
    """``|y5 - y4|`` of one component (the embedded pair's difference; ``k1`` has weight 0)."""
    return abs(h * (_E1 * k0 + _E3 * k2 + _E4 * k3 + _E5 * k4 + _E6 * k5 + _E7 * k6))


@numba.njit(inline="always")
def _error_ratio(e, y0, y1, rtol, atol):
    """One component's error ratio ``e / (atol + rtol max(|y0|, |y1|))``; inf if it or the new
    value ``y1`` is not finite (so the step is rejected and shrunk)."""
    q = e / (atol + rtol * max(abs(y0), abs(y1)))
    return np.inf if not (q < np.inf) or not (abs(y1) < np.inf) else q


@numba.njit(inline="always")
def _step_factor(q):
    """The controller: the next step is ``h * clip(SAFETY q^(-1/4), MAX_SHRINK, MAX_GROWTH)``."""
    return min(MAX_GROWTH, max(MAX_SHRINK, SAFETY / math.sqrt(math.sqrt(max(q, _ERR_FLOOR)))))


# ------------------------------------------------------------ one substep of every slot, two ways
# The scheduler's work arrays are ``[follower, row, slot]`` with constant inner extents. ``Z`` holds
# each slot's state, rows 0-3, and its first stage f(state), rows 4-7 (the last stage of the
# previous accepted step: FSAL). A substep writes its result into ``ZS`` in the same layout: the
# new state, its last stage and, in row 8, each follower's error ratio. So an accepted step's
# result is the next ``Z`` as it stands: the scheduler overwrites the rejected slots' results with
# their old values, then copies rows 0-7 of ``ZS`` into ``Z`` (whose row 8 goes unused). Copying
# the accepted slots alone vectorises into masked stores, which are slow on AMD's cores. ``L``
# rows 0-3 hold the leader's position and velocity ``[row, leader, slot]``. The stage-major path
# works in row-major copies ``[row, follower, slot]``: LLVM vectorises its loops in that layout
# only (measured: 2-4x slower in the other), and the register path's in the first only.
_Z_ROWS = 9
_CARRIED = 8  # rows a slot carries from substep to substep: its state and first stage


@numba.njit(inline="always", error_model="numpy")
def _step_registers(Z, ZS, L, tau, hs, nb, F, rtol, atol):
    """Uncoupled followers, one leader, integer alpha: a follower's seven stages stay in registers
    (the loop over slots is vectorised). The power mode is a constant here, so that no branch on
    it is left in the loop: LLVM would not vectorise a loop around a ``pow`` call. Inlined into the
    scheduler, whose work arrays have constant inner extents: LLVM then knows every stride and
    needs few overlap checks, without which it would not vectorise either."""
    for i in range(Z.shape[0]):
        for s in range(nb):
            h, t = hs[s], tau[s]
            px, py, vx, vy = L[0, 0, s], L[1, 0, s], L[2, 0, s], L[3, 0, s]
            y = (Z[i, 0, s], Z[i, 1, s], Z[i, 2, s], Z[i, 3, s])
            k0 = (Z[i, 4, s], Z[i, 5, s], Z[i, 6, s], Z[i, 7, s])
            # (tuples indexed by constants only: a loop over components would keep them in memory)
            z = (_lc1(y[0], h, _A21, k0[0]), _lc1(y[1], h, _A21, k0[1]),
                 _lc1(y[2], h, _A21, k0[2]), _lc1(y[3], h, _A21, k0[3]))
            ts = t + _C2 * h
            k1 = _f(z, px + vx * ts, py + vy * ts, F, POW_INTEGER)
            z = (_lc2(y[0], h, _A31, k0[0], _A32, k1[0]), _lc2(y[1], h, _A31, k0[1], _A32, k1[1]),
                 _lc2(y[2], h, _A31, k0[2], _A32, k1[2]), _lc2(y[3], h, _A31, k0[3], _A32, k1[3]))
            ts = t + _C3 * h
            k2 = _f(z, px + vx * ts, py + vy * ts, F, POW_INTEGER)
            z = (_lc3(y[0], h, _A41, k0[0], _A42, k1[0], _A43, k2[0]),
                 _lc3(y[1], h, _A41, k0[1], _A42, k1[1], _A43, k2[1]),
                 _lc3(y[2], h, _A41, k0[2], _A42, k1[2], _A43, k2[2]),
                 _lc3(y[3], h, _A41, k0[3], _A42, k1[3], _A43, k2[3]))
            ts = t + _C4 * h
            k3 = _f(z, px + vx * ts, py + vy * ts, F, POW_INTEGER)
            z = (_lc4(y[0], h, _A51, k0[0], _A52, k1[0], _A53, k2[0], _A54, k3[0]),
                 _lc4(y[1], h, _A51, k0[1], _A52, k1[1], _A53, k2[1], _A54, k3[1]),
                 _lc4(y[2], h, _A51, k0[2], _A52, k1[2], _A53, k2[2], _A54, k3[2]),
                 _lc4(y[3], h, _A51, k0[3], _A52, k1[3], _A53, k2[3], _A54, k3[3]))
            ts = t + _C5 * h
            k4 = _f(z, px + vx * ts, py + vy * ts, F, POW_INTEGER)
            z = (_lc5(y[0], h, _A61, k0[0], _A62, k1[0], _A63, k2[0], _A64, k3[0], _A65, k4[0]),
                 _lc5(y[1], h, _A61, k0[1], _A62, k1[1], _A63, k2[1], _A64, k3[1], _A65, k4[1]),
                 _lc5(y[2], h, _A61, k0[2], _A62, k1[2], _A63, k2[2], _A64, k3[2], _A65, k4[2]),
                 _lc5(y[3], h, _A61, k0[3], _A62, k1[3], _A63, k2[3], _A64, k3[3], _A65, k4[3]))
            ts = t + 1.0 * h
            lx, ly = px + vx * ts, py + vy * ts
            k5 = _f(z, lx, ly, F, POW_INTEGER)
            # 5th-order solution (b_2 = 0); the 7th stage is evaluated at it (FSAL).
            z = (_lc5(y[0], h, _B1, k0[0], _B3, k2[0], _B4, k3[0], _B5, k4[0], _B6, k5[0]),
                 _lc5(y[1], h, _B1, k0[1], _B3, k2[1], _B4, k3[1], _B5, k4[1], _B6, k5[1]),
                 _lc5(y[2], h, _B1, k0[2], _B3, k2[2], _B4, k3[2], _B5, k4[2], _B6, k5[2]),
                 _lc5(y[3], h, _B1, k0[3], _B3, k2[3], _B4, k3[3], _B5, k4[3], _B6, k5[3]))
            k6 = _f(z, lx, ly, F, POW_INTEGER)
            q0 = _error_ratio(_error_estimate(h, k0[0], k2[0], k3[0], k4[0], k5[0], k6[0]), y[0], z[0], rtol, atol)
            q1 = _error_ratio(_error_estimate(h, k0[1], k2[1], k3[1], k4[1], k5[1], k6[1]), y[1], z[1], rtol, atol)
            q2 = _error_ratio(_error_estimate(h, k0[2], k2[2], k3[2], k4[2], k5[2], k6[2]), y[2], z[2], rtol, atol)
            q3 = _error_ratio(_error_estimate(h, k0[3], k2[3], k3[3], k4[3], k5[3], k6[3]), y[3], z[3], rtol, atol)
            ZS[i, 0, s], ZS[i, 1, s], ZS[i, 2, s], ZS[i, 3, s] = z
            ZS[i, 4, s], ZS[i, 5, s], ZS[i, 6, s], ZS[i, 7, s] = k6
            ZS[i, 8, s] = max(max(q0, q1), max(q2, q3))


@numba.njit(inline="always")
def _comb1(o, y, h, nb, a0, k0):
    for c in range(4):
        for i in range(y.shape[1]):
            for b in range(nb):
                o[c, i, b] = _lc1(y[c, i, b], h[b], a0, k0[c, i, b])


@numba.njit(inline="always")
def _comb2(o, y, h, nb, a0, k0, a1, k1):
    for c in range(4):
        for i in range(y.shape[1]):
            for b in range(nb):
                o[c, i, b] = _lc2(y[c, i, b], h[b], a0, k0[c, i, b], a1, k1[c, i, b])


@numba.njit(inline="always")
def _comb3(o, y, h, nb, a0, k0, a1, k1, a2, k2):
    for c in range(4):
        for i in range(y.shape[1]):
            for b in range(nb):
                o[c, i, b] = _lc3(y[c, i, b], h[b], a0, k0[c, i, b], a1, k1[c, i, b], a2, k2[c, i, b])


@numba.njit(inline="always")
def _comb4(o, y, h, nb, a0, k0, a1, k1, a2, k2, a3, k3):
    for c in range(4):
        for i in range(y.shape[1]):
            for b in range(nb):
                o[c, i, b] = _lc4(y[c, i, b], h[b], a0, k0[c, i, b], a1, k1[c, i, b], a2, k2[c, i, b],
                                  a3, k3[c, i, b])


@numba.njit(inline="always")
def _comb5(o, y, h, nb, a0, k0, a1, k1, a2, k2, a3, k3, a4, k4):
    for c in range(4):
        for i in range(y.shape[1]):
            for b in range(nb):
                o[c, i, b] = _lc5(y[c, i, b], h[b], a0, k0[c, i, b], a1, k1[c, i, b], a2, k2[c, i, b],
                                  a3, k3[c, i, b], a4, k4[c, i, b])


@numba.njit(inline="always")
def _stage_leader(lx, ly, L, tau, hs, c, b0, b1):
    """Leader positions at the stage time ``tau + c h`` of slots ``b0 .. b1``."""
    for j in range(L.shape[1]):
        for b in range(b0, b1):
            ts = tau[b] + c * hs[b]
            lx[j, b] = L[0, j, b] + L[2, j, b] * ts
            ly[j, b] = L[1, j, b] + L[3, j, b] * ts


@numba.njit(inline="always")
def _to_rows(A, out, r0, rows, b0, b1):
    """``out[r, i, s] = A[i, r0 + r, s]`` for rows ``r < rows`` and slots ``b0 .. b1``."""
    for r in range(rows):
        for i in range(A.shape[0]):
            for s in range(b0, b1):
                out[r, i, s] = A[i, r0 + r, s]


@numba.njit(inline="always")
def _from_rows(A, out, rows, nb):
    """``out[i, r, s] = A[r, i, s]`` for rows ``< rows`` and slots ``< nb``."""
    for i in range(out.shape[0]):
        for r in range(rows):
            for s in range(nb):
                out[i, r, s] = A[r, i, s]


@_jit
def _step_stages(Z, ZS, Y, K0, YS, KS, L, lx, ly, tau, hs, nb, P):
    """Stage-major: each stage is one pass over every follower of every slot, so the consensus
    coupling and several leaders see all followers' stage values. Works in the row-major copies
    ``Y, K0`` (of ``Z``'s state and first stage) and ``YS`` (of ``ZS``); ``KS`` holds stages 2-6."""
    _to_rows(Z, Y, 0, 4, 0, nb)
    _to_rows(Z, K0, 4, 4, 0, nb)
    k1, k2, k3, k4, k5 = KS[0], KS[1], KS[2], KS[3], KS[4]
    _comb1(YS, Y, hs, nb, _A21, K0)
    _stage_leader(lx, ly, L, tau, hs, _C2, 0, nb)
    _rhs(YS, lx, ly, k1, 0, 0, nb, P)
    _comb2(YS, Y, hs, nb, _A31, K0, _A32, k1)
    _stage_leader(lx, ly, L, tau, hs, _C3, 0, nb)
    _rhs(YS, lx, ly, k2, 0, 0, nb, P)
    _comb3(YS, Y, hs, nb, _A41, K0, _A42, k1, _A43, k2)
    _stage_leader(lx, ly, L, tau, hs, _C4, 0, nb)
    _rhs(YS, lx, ly, k3, 0, 0, nb, P)
    _comb4(YS, Y, hs, nb, _A51, K0, _A52, k1, _A53, k2, _A54, k3)
    _stage_leader(lx, ly, L, tau, hs, _C5, 0, nb)
    _rhs(YS, lx, ly, k4, 0, 0, nb, P)
    _comb5(YS, Y, hs, nb, _A61, K0, _A62, k1, _A63, k2, _A64, k3, _A65, k4)
    _stage_leader(lx, ly, L, tau, hs, 1.0, 0, nb)
    _rhs(YS, lx, ly, k5, 0, 0, nb, P)
    # 5th-order solution (b_2 = 0); the 7th stage is evaluated at it (FSAL), into rows 4-7.
    _comb5(YS, Y, hs, nb, _B1, K0, _B3, k2, _B4, k3, _B5, k4, _B6, k5)
    _rhs(YS, lx, ly, YS, 4, 0, nb, P)
    rtol, atol = P.rtol, P.atol
    for i in range(Y.shape[1]):
        for b in range(nb):
            YS[8, i, b] = max(max(_error_ratio_at(Y, K0, k2, k3, k4, k5, YS, hs, 0, i, b, rtol, atol),
                                  _error_ratio_at(Y, K0, k2, k3, k4, k5, YS, hs, 1, i, b, rtol, atol)),
                              max(_error_ratio_at(Y, K0, k2, k3, k4, k5, YS, hs, 2, i, b, rtol, atol),
                                  _error_ratio_at(Y, K0, k2, k3, k4, k5, YS, hs, 3, i, b, rtol, atol)))
    _from_rows(YS, ZS, _Z_ROWS, nb)


@numba.njit(inline="always")
def _error_ratio_at(Y, K0, k2, k3, k4, k5, YS, hs, c, i, b, rtol, atol):
    """The stage-major path's error ratio of component ``c`` of follower ``i`` in slot ``b``."""
    e = _error_estimate(hs[b], K0[c, i, b], k2[c, i, b], k3[c, i, b], k4[c, i, b], k5[c, i, b], YS[4 + c, i, b])
    return _error_ratio(e, Y[c, i, b], YS[c, i, b], rtol, atol)


@numba.njit(inline="always", error_model="numpy")
def _first_stages(Z, Yr, KS, L, lx, ly, tau, hs, fresh, n, nb, P, F, registers):
    """``Z``'s first stage f(state), at the interval's start, of the ``n`` refilled slots ``fresh[:n]``.
    The register path goes slot by slot in scalar code: measured faster than one vector pass over
    all slots (its conditional stores became masked ones) or over the refilled slots gathered. The
    stage-major path computes it in its row-major copy, for all ``nb`` slots at once when many are
    refilled."""
    if registers:
        for j in range(n):
            s = fresh[j]
            ts = tau[s] + 0.0 * hs[s]
            lx_s, ly_s = L[0, 0, s] + L[2, 0, s] * ts, L[1, 0, s] + L[3, 0, s] * ts
            for i in range(Z.shape[0]):
                Z[i, 4, s], Z[i, 5, s], Z[i, 6, s], Z[i, 7, s] = _f(
                    (Z[i, 0, s], Z[i, 1, s], Z[i, 2, s], Z[i, 3, s]), lx_s, ly_s, F, POW_INTEGER)
        return
    every_slot = n * _FRESH_PASS >= nb  # one pass over all slots costs about as much as a few slots
    if every_slot:
        _first_stage_rows(Z, Yr, KS, L, lx, ly, tau, hs, 0, nb, P)
    for j in range(n):
        s = fresh[j]
        if not every_slot:
            _first_stage_rows(Z, Yr, KS, L, lx, ly, tau, hs, s, s + 1, P)
        for i in range(Z.shape[0]):
            for c in range(4):
                Z[i, 4 + c, s] = KS[0, c, i, s]


@numba.njit(inline="always")
def _first_stage_rows(Z, Yr, KS, L, lx, ly, tau, hs, b0, b1, P):
    """The stage-major path's f of the states of slots ``b0 .. b1``, into ``KS[0]``."""
    _to_rows(Z, Yr, 0, 4, b0, b1)
    _stage_leader(lx, ly, L, tau, hs, 0.0, b0, b1)
    _rhs(Yr, lx, ly, KS[0], 0, b0, b1, P)


# ------------------------------------------------------------------ scheduling lanes on slots
@_jit
def _integrate_lanes(fol, lpos, lvel, dt, h, P, max_substeps, status, substeps, lo, hi):
    """Lanes ``lo .. hi`` over one interval. ``_BLOCK`` slots are integrated together; a lane that
    finishes its interval hands its slot to the next waiting lane at once, so a lane that needs
    many substeps (a close pass) holds back no other. A lane's arithmetic is the same whichever
    slot it is in and whatever shares the block. The register path serves uncoupled followers, one
    leader and integer alpha (the paper's setting); the rest takes the stage-major path."""
    N, M, W = fol.shape[1], lpos.shape[1], _BLOCK
    registers = not P.coupled and M == 1 and P.power_mode == POW_INTEGER
    F, rtol, atol = _force(P), P.rtol, P.atol
    Z = np.empty((N, _Z_ROWS, W))
    ZS = np.empty((N, _Z_ROWS, W))
    Ns = 0 if registers else N  # the stage-major path's row-major copies and stages 2-6
    Yr = np.empty((4, Ns, W))
    K0r = np.empty((4, Ns, W))
    YSr = np.empty((_Z_ROWS, Ns, W))
    KS = np.empty((5, 4, Ns, W))
    L = np.empty((4, M, W))
    lx = np.empty((M, W))
    ly = np.empty((M, W))
    tau = np.empty(W)
    hs = np.empty(W)
    hl = np.empty(W)
    err = np.empty(W)
    fac = np.empty(W)
    count = np.empty(W, dtype=np.int64)
    lane = np.empty(W, dtype=np.int64)
    done = np.zeros(W, dtype=np.bool_)
    fresh = np.empty(W, dtype=np.int64)  # its first n_fresh: the refilled slots, first stage still to compute
    nb = 0
    waiting = lo
    while nb < W and waiting < hi:  # the first lanes fill the slots
        _load_lane(fol, lpos, lvel, dt, h, Z, L, tau, hs, hl, count, lane, done, nb, waiting)
        fresh[nb] = nb
        nb += 1
        waiting += 1
    _first_stages(Z, Yr, KS, L, lx, ly, tau, hs, fresh, nb, nb, P, F, registers)
    while nb > 0:
        for s in range(nb):
            hs[s] = min(hl[s], dt - tau[s])
        if registers:
            _step_registers(Z, ZS, L, tau, hs, nb, F, rtol, atol)
        else:
            _step_stages(Z, ZS, Yr, K0r, YSr, KS, L, lx, ly, tau, hs, nb, P)
        for s in range(nb):
            err[s] = 0.0
        for i in range(N):
            for s in range(nb):
                err[s] = max(err[s], ZS[i, 8, s])
        for s in range(nb):
            fac[s] = _step_factor(err[s])
        for s in range(nb):
            if not err[s] <= 1.0:  # rejected: the slot keeps its state and first stage
                for i in range(N):
                    for r in range(_CARRIED):
                        ZS[i, r, s] = Z[i, r, s]
        for i in range(N):  # (unconditional: a conditional copy vectorises into slow masked stores)
            for r in range(_CARRIED):
                for s in range(nb):
                    Z[i, r, s] = ZS[i, r, s]
        for s in range(nb):
            count[s] += 1
            b = lane[s]
            if err[s] <= 1.0:
                finished = hs[s] >= dt - tau[s]
                tau[s] = dt if finished else tau[s] + hs[s]
                # A last step shortened to hit the interval end says nothing against hl.
                hl[s] = max(hl[s], hs[s] * fac[s]) if finished else hs[s] * fac[s]
                if finished:
                    for i in range(N):
                        for c in range(4):
                            fol[c, i, b] = Z[i, c, s]
                    h[b] = min(hl[s], dt)
                    substeps[b] = count[s]
                    done[s] = True
                    continue
            else:
                hl[s] = hs[s] * fac[s]
            if hl[s] < MIN_STEP_FRACTION * dt or count[s] >= max_substeps:
                status[b] = STATUS_FAILED  # the lane keeps its start-of-interval state and h
                substeps[b] = count[s]
                done[s] = True
        s = 0
        n_fresh = 0
        while s < nb:  # refill finished slots from the waiting lanes, or close the gaps
            if not done[s]:
                s += 1
            elif waiting < hi:
                _load_lane(fol, lpos, lvel, dt, h, Z, L, tau, hs, hl, count, lane, done, s, waiting)
                fresh[n_fresh] = s
                n_fresh += 1
                waiting += 1
                s += 1
            else:
                nb -= 1
                if s < nb:  # move the last slot here (it may be finished too: look again)
                    _move_slot(Z, L, tau, hl, count, lane, done, nb, s)
        if n_fresh > 0:
            _first_stages(Z, Yr, KS, L, lx, ly, tau, hs, fresh, n_fresh, nb, P, F, registers)


@numba.njit(inline="always")
def _load_lane(fol, lpos, lvel, dt, h, Z, L, tau, hs, hl, count, lane, done, s, b):
    """Lane ``b`` into slot ``s``, at the start of its interval (its first stage is still to compute)."""
    for i in range(fol.shape[1]):
        for c in range(4):
            Z[i, c, s] = fol[c, i, b]
    for j in range(lpos.shape[1]):
        for c in range(2):
            L[c, j, s] = lpos[c, j, b]
            L[2 + c, j, s] = lvel[c, j, b]
    tau[s] = 0.0
    hs[s] = 0.0  # read (times 0) by the first stage's leader position
    hl[s] = min(h[b], dt)
    count[s] = 0
    lane[s] = b
    done[s] = False


@numba.njit(inline="always")
def _move_slot(Z, L, tau, hl, count, lane, done, src, dst):
    for i in range(Z.shape[0]):
        for r in range(_CARRIED):
            Z[i, r, dst] = Z[i, r, src]
    for c in range(4):
        for j in range(L.shape[1]):
            L[c, j, dst] = L[c, j, src]
    tau[dst], hl[dst], count[dst], lane[dst], done[dst] = tau[src], hl[src], count[src], lane[src], done[src]


@_jit
def _integrate(fol, lpos, lvel, dt, h, P, max_substeps, status, substeps):
    _integrate_lanes(fol, lpos, lvel, dt, h, P, max_substeps, status, substeps, 0, fol.shape[2])


@numba.njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def _integrate_threads(fol, lpos, lvel, dt, h, P, max_substeps, status, substeps, chunks):
    """:func:`_integrate` with the lanes split into ``chunks`` ranges shared among threads: a
    lane's arithmetic is unchanged, so the result is bit-identical to the serial one."""
    B = fol.shape[2]
    per = (B + chunks - 1) // chunks
    for c in numba.prange(chunks):
        if c * per < B:
            _integrate_lanes(fol, lpos, lvel, dt, h, P, max_substeps, status, substeps, c * per,
                             min(B, (c + 1) * per))


@_jit
def integrate_into(fol, leader_pos, leader_vel, dt, h, kargs, status, substeps, max_substeps=200_000):
    """Compiled entry for callers inside numba: ``leader_pos, leader_vel`` ``(2, M, B)`` and
    ``kargs`` a :class:`KernelParams` from :func:`kernel_args`; see :func:`integrate_interval`."""
    _integrate(fol, leader_pos, leader_vel, dt, h, kargs, max_substeps, status, substeps)


def integrate_interval(fol: np.ndarray, leader_pos: np.ndarray, leader_vel: np.ndarray, dt: float,
                       h: np.ndarray, args: KernelParams, max_substeps: int = 200_000,
                       threads: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Advance every lane by one control interval, in place.

    Args:
        fol: ``(4, N, B)`` follower states ``(x, y, v_x, v_y)``, C-contiguous float64; updated.
        leader_pos: ``(2, B)`` (one leader) or ``(2, M, B)`` leader positions at the interval's start.
        leader_vel: the leader velocities held over the interval, shaped like ``leader_pos``.
        dt: interval length.
        h: ``(B,)`` suggested substep per lane; updated.
        args: a :class:`KernelParams` from :func:`kernel_args`.
        max_substeps: substeps (accepted plus rejected) after which a lane fails.
        threads: share the lane blocks among this many threads (opt-in: with the other core busy,
            threads only add overhead). The result is bit-identical to ``threads=1``. numba's
            process-wide thread count is restored afterwards.

    Returns:
        ``(status, substeps)``: per lane, ``STATUS_OK`` or ``STATUS_FAILED`` (a failed lane is left
        at its start-of-interval state), and the number of substeps taken.
    """
    B = fol.shape[2]
    if leader_pos.ndim == 2:  # one leader
        leader_pos, leader_vel = leader_pos[:, None, :], leader_vel[:, None, :]
    leader_pos, leader_vel = np.ascontiguousarray(leader_pos), np.ascontiguousarray(leader_vel)
    status = np.zeros(B, dtype=np.int8)
    substeps = np.zeros(B, dtype=np.int64)
    if threads > 1 and B > _BLOCK:
        saved = numba.get_num_threads()
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        try:
            _integrate_threads(fol, leader_pos, leader_vel, float(dt), h, args, max_substeps, status, substeps,
                               4 * threads)
        finally:
            numba.set_num_threads(saved)
    else:
        _integrate(fol, leader_pos, leader_vel, float(dt), h, args, max_substeps, status, substeps)
    return status, substeps


def kernel_args(physics, n_followers: int, rtol: float, atol: float) -> KernelParams:
    """The kernel's parameters for a :class:`~confine_env.core.params.Physics` and N followers."""
    mode, n = power_mode(physics.alpha)
    return KernelParams(A=float(physics.A), k=float(physics.k), power_mode=mode, power_n=n,
                        alpha=float(physics.alpha), laplacian=physics.laplacian(n_followers),
                        consensus_position_gain=float(physics.consensus_position_gain),
                        consensus_velocity_gain=float(physics.consensus_velocity_gain),
                        coupled=bool(physics.coupled), rtol=float(rtol), atol=float(atol))


@_jit
def _derivative(y, lpos, out, P):
    _rhs(y, lpos[0], lpos[1], out, 0, 0, y.shape[2], P)  # lpos: (2, M, B)


def follower_derivative(fol: np.ndarray, leader_pos: np.ndarray, args: KernelParams) -> np.ndarray:
    """``d fol / dt`` of eq:MainSys for ``fol`` ``(4, N, B)`` and leader positions ``(2, B)`` or
    ``(2, M, B)``."""
    fol = np.ascontiguousarray(fol, dtype=float)
    out = np.empty_like(fol)
    lpos = np.asarray(leader_pos, dtype=float)
    if lpos.ndim == 2:
        lpos = lpos[:, None, :]
    _derivative(fol, np.ascontiguousarray(lpos), out, args)
    return out
