"""The physics: follower dynamics of eq:MainSys and its error-controlled integrator (numba).

This is the only implementation of the follower dynamics in the project. Every env, the analysis
tools and the benchmark call it.

Layout. Follower states are a structure of arrays ``fol[c, i, b]``: component ``c`` in
``(x, y, v_x, v_y)``, follower ``i < N``, episode (lane) ``b < B``. The lane index is innermost,
so LLVM vectorises the loops across episodes. A single environment is the case ``B = 1``.

Leader. Over one control interval the leader moves at constant velocity ``u`` (zero-order
hold), so its path is exactly ``p_l(t0 + s) = p_l(t0) + u s``.

Integrator. Dormand-Prince 5(4) with an embedded error estimate and a step-size controller per
lane (``h <- h * clip(0.9 q^(-1/4), 0.2, 5)`` for error ratio q: the exponent 1/4 instead of the
textbook 1/5 is slightly more cautious and costs two square roots instead of a ``pow``). Each
lane takes as many substeps as its own error demands (many in close passes, few in ordinary
motion), while all lanes of a block advance through the same vectorised arithmetic.
A lane's arithmetic never depends on the other lanes, so lane b of a batch is bit-identical to
the same episode simulated alone. The suggested substep ``h[b]`` is carried from one interval to
the next (it is part of the episode state).

Powers. ``|d|^(2 alpha) = (r^2)^alpha`` is computed in :func:`_inv_pow`, the one place that
decides it: integer alpha by repeated squaring, half-integer alpha by squaring and one sqrt,
anything else by ``pow`` (correct, about 10x slower).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "POW_GENERAL",
    "POW_INTEGER",
    "POW_HALF_INTEGER",
    "STATUS_OK",
    "STATUS_FAILED",
    "power_mode",
    "integrate_interval",
    "follower_derivative",
]

POW_GENERAL, POW_INTEGER, POW_HALF_INTEGER = 0, 1, 2
STATUS_OK, STATUS_FAILED = 0, 1
_MAX_POW_BITS = 6  # repeated squaring covers integer parts of alpha below 2**6
_R2_FLOOR = 1e-300  # keeps the divisor provably positive (and the loop vectorisable)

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
_BLOCK = 64  # lanes integrated together: the stage arrays of a block stay in L1/L2 cache


def power_mode(alpha: float) -> tuple[int, int]:
    """How ``(r^2)^alpha`` is computed: ``(POW_INTEGER | POW_HALF_INTEGER | POW_GENERAL, n)``."""
    two_alpha = 2.0 * float(alpha)
    n = int(math.floor(alpha))
    if two_alpha == round(two_alpha) and n < 2**_MAX_POW_BITS:
        return (POW_INTEGER if float(alpha) == n else POW_HALF_INTEGER), n
    return POW_GENERAL, 0


@numba.njit(inline="always", error_model="numpy")
def _inv_pow(r2, mode, n, alpha):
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


@_jit
def _rhs(y, lx, ly, out, nb, A, k, mode, n, alpha, lap, cp, cv, coupled):
    """``out = f(y)`` for lanes ``< nb``: eq:MainSys with the repulsions of every leader summed
    (``lx, ly`` are ``(M, lanes)``), plus the Remark's consensus term."""
    N = y.shape[1]
    for i in range(N):
        for b in range(nb):
            dx = y[0, i, b] - lx[0, b]
            dy = y[1, i, b] - ly[0, b]
            r2 = max(dx * dx + dy * dy, _R2_FLOOR)
            g = A * _inv_pow(r2, mode, n, alpha)
            out[0, i, b] = y[2, i, b]
            out[1, i, b] = y[3, i, b]
            out[2, i, b] = g * dx - k * y[2, i, b]
            out[3, i, b] = g * dy - k * y[3, i, b]
    for j in range(1, lx.shape[0]):  # further leaders (the multi-leader env)
        for i in range(N):
            for b in range(nb):
                dx = y[0, i, b] - lx[j, b]
                dy = y[1, i, b] - ly[j, b]
                r2 = max(dx * dx + dy * dy, _R2_FLOOR)
                g = A * _inv_pow(r2, mode, n, alpha)
                out[2, i, b] += g * dx
                out[3, i, b] += g * dy
    if coupled:
        for i in range(N):
            for j in range(N):
                w = lap[i, j]
                if w != 0.0:
                    for b in range(nb):
                        out[2, i, b] -= w * (cp * y[0, j, b] + cv * y[2, j, b])
                        out[3, i, b] -= w * (cp * y[1, j, b] + cv * y[3, j, b])


# The Dormand-Prince stage combinations, written out term by term so that each one is a single
# loop over lanes that LLVM vectorises (a loop over j inside it would not be).
@numba.njit(inline="always")
def _comb1(o, y, h, nb, a0, k0):
    for c in range(4):
        for i in range(y.shape[1]):
            for b in range(nb):
                o[c, i, b] = y[c, i, b] + h[b] * (a0 * k0[c, i, b])


@numba.njit(inline="always")
def _comb2(o, y, h, nb, a0, k0, a1, k1):
    for c in range(4):
        for i in range(y.shape[1]):
            for b in range(nb):
                o[c, i, b] = y[c, i, b] + h[b] * (a0 * k0[c, i, b] + a1 * k1[c, i, b])


@numba.njit(inline="always")
def _comb3(o, y, h, nb, a0, k0, a1, k1, a2, k2):
    for c in range(4):
        for i in range(y.shape[1]):
            for b in range(nb):
                o[c, i, b] = y[c, i, b] + h[b] * (a0 * k0[c, i, b] + a1 * k1[c, i, b] + a2 * k2[c, i, b])


@numba.njit(inline="always")
def _comb4(o, y, h, nb, a0, k0, a1, k1, a2, k2, a3, k3):
    for c in range(4):
        for i in range(y.shape[1]):
            for b in range(nb):
                o[c, i, b] = y[c, i, b] + h[b] * (a0 * k0[c, i, b] + a1 * k1[c, i, b] + a2 * k2[c, i, b]
                                                  + a3 * k3[c, i, b])


@numba.njit(inline="always")
def _comb5(o, y, h, nb, a0, k0, a1, k1, a2, k2, a3, k3, a4, k4):
    for c in range(4):
        for i in range(y.shape[1]):
            for b in range(nb):
                o[c, i, b] = y[c, i, b] + h[b] * (a0 * k0[c, i, b] + a1 * k1[c, i, b] + a2 * k2[c, i, b]
                                                  + a3 * k3[c, i, b] + a4 * k4[c, i, b])


@numba.njit(inline="always")
def _stage_leader(lx, ly, lpos, lvel, start, tau, hs, c, nb):
    for j in range(lpos.shape[1]):
        for b in range(nb):
            ts = tau[b] + c * hs[b]
            lx[j, b] = lpos[0, j, start + b] + lvel[0, j, start + b] * ts
            ly[j, b] = lpos[1, j, start + b] + lvel[1, j, start + b] * ts


@numba.njit(inline="always")
def _block_size(B):
    return max(8, min(_BLOCK, B))


@_jit
def _integrate(fol, lpos, lvel, dt, h, A, k, mode, n, alpha, lap, cp, cv, coupled,
               rtol, atol, max_substeps, status, substeps):
    B = fol.shape[2]
    block = _block_size(B)
    _integrate_blocks(fol, lpos, lvel, dt, h, A, k, mode, n, alpha, lap, cp, cv, coupled,
                      rtol, atol, max_substeps, status, substeps, 0, (B + block - 1) // block)


@numba.njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def _integrate_threads(fol, lpos, lvel, dt, h, A, k, mode, n, alpha, lap, cp, cv, coupled,
                       rtol, atol, max_substeps, status, substeps, chunks):
    """The same blocks as :func:`_integrate`, shared among threads: each block's arithmetic is
    unchanged, so the result is bit-identical to the serial one."""
    B = fol.shape[2]
    block = _block_size(B)
    n_blocks = (B + block - 1) // block
    per = (n_blocks + chunks - 1) // chunks
    for c in numba.prange(chunks):
        _integrate_blocks(fol, lpos, lvel, dt, h, A, k, mode, n, alpha, lap, cp, cv, coupled,
                          rtol, atol, max_substeps, status, substeps, c * per, min(n_blocks, (c + 1) * per))


@_jit
def _integrate_blocks(fol, lpos, lvel, dt, h, A, k, mode, n, alpha, lap, cp, cv, coupled,
                      rtol, atol, max_substeps, status, substeps, first, last):
    """Blocks ``first .. last`` of lanes, each integrated over the interval with its own work arrays."""
    N = fol.shape[1]
    B = fol.shape[2]
    block = _block_size(B)
    K = np.empty((7, 4, N, block))
    k0, k1, k2, k3, k4, k5, k6 = K[0], K[1], K[2], K[3], K[4], K[5], K[6]
    y = np.empty((4, N, block))
    ys = np.empty((4, N, block))
    lx = np.empty((lpos.shape[1], block))
    ly = np.empty((lpos.shape[1], block))
    tau = np.empty(block)
    hs = np.empty(block)
    hl = np.empty(block)
    err = np.empty(block)
    accept = np.empty(block, dtype=np.bool_)
    active = np.empty(block, dtype=np.bool_)
    count = np.empty(block, dtype=np.int64)
    for start in range(first * block, min(B, last * block), block):
        nb = min(block, B - start)
        for c in range(4):
            for i in range(N):
                for b in range(nb):
                    y[c, i, b] = fol[c, i, start + b]
        for b in range(nb):
            tau[b] = 0.0
            hs[b] = 0.0  # read (times 0) by the first leader position below: never leave it unset
            hl[b] = min(h[start + b], dt)
            active[b] = True
            count[b] = 0
        _stage_leader(lx, ly, lpos, lvel, start, tau, hs, 0.0, nb)
        _rhs(y, lx, ly, k0, nb, A, k, mode, n, alpha, lap, cp, cv, coupled)
        n_active = nb
        while n_active > 0:
            for b in range(nb):
                hs[b] = min(hl[b], dt - tau[b]) if active[b] else 0.0
            _comb1(ys, y, hs, nb, _A21, k0)
            _stage_leader(lx, ly, lpos, lvel, start, tau, hs, _C2, nb)
            _rhs(ys, lx, ly, k1, nb, A, k, mode, n, alpha, lap, cp, cv, coupled)
            _comb2(ys, y, hs, nb, _A31, k0, _A32, k1)
            _stage_leader(lx, ly, lpos, lvel, start, tau, hs, _C3, nb)
            _rhs(ys, lx, ly, k2, nb, A, k, mode, n, alpha, lap, cp, cv, coupled)
            _comb3(ys, y, hs, nb, _A41, k0, _A42, k1, _A43, k2)
            _stage_leader(lx, ly, lpos, lvel, start, tau, hs, _C4, nb)
            _rhs(ys, lx, ly, k3, nb, A, k, mode, n, alpha, lap, cp, cv, coupled)
            _comb4(ys, y, hs, nb, _A51, k0, _A52, k1, _A53, k2, _A54, k3)
            _stage_leader(lx, ly, lpos, lvel, start, tau, hs, _C5, nb)
            _rhs(ys, lx, ly, k4, nb, A, k, mode, n, alpha, lap, cp, cv, coupled)
            _comb5(ys, y, hs, nb, _A61, k0, _A62, k1, _A63, k2, _A64, k3, _A65, k4)
            _stage_leader(lx, ly, lpos, lvel, start, tau, hs, 1.0, nb)
            _rhs(ys, lx, ly, k5, nb, A, k, mode, n, alpha, lap, cp, cv, coupled)
            # 5th-order solution (b_2 = 0); the 7th stage is evaluated at it (FSAL).
            _comb5(ys, y, hs, nb, _B1, k0, _B3, k2, _B4, k3, _B5, k4, _B6, k5)
            _rhs(ys, lx, ly, k6, nb, A, k, mode, n, alpha, lap, cp, cv, coupled)
            for b in range(nb):
                err[b] = 0.0
            for c in range(4):
                for i in range(N):
                    for b in range(nb):
                        e = abs(hs[b] * (_E1 * k0[c, i, b] + _E3 * k2[c, i, b] + _E4 * k3[c, i, b]
                                         + _E5 * k4[c, i, b] + _E6 * k5[c, i, b] + _E7 * k6[c, i, b]))
                        yn = ys[c, i, b]
                        q = e / (atol + rtol * max(abs(y[c, i, b]), abs(yn)))
                        bad = not (q < np.inf) or not (abs(yn) < np.inf)
                        err[b] = max(err[b], np.inf if bad else q)
            for b in range(nb):
                accept[b] = active[b] and err[b] <= 1.0
            for c in range(4):
                for i in range(N):
                    for b in range(nb):
                        if accept[b]:
                            y[c, i, b] = ys[c, i, b]
                            k0[c, i, b] = k6[c, i, b]
            for b in range(nb):
                if not active[b]:
                    continue
                q = err[b]
                count[b] += 1
                if accept[b]:
                    finished = hs[b] >= dt - tau[b]
                    tau[b] = dt if finished else tau[b] + hs[b]
                    fac = min(5.0, max(0.2, 0.9 / math.sqrt(math.sqrt(max(q, 1e-300)))))
                    # A last step shortened to hit the interval end says nothing against hl.
                    hl[b] = max(hl[b], hs[b] * fac) if finished else hs[b] * fac
                    if finished:
                        active[b] = False
                        n_active -= 1
                        continue
                else:
                    hl[b] = hs[b] * max(0.2, 0.9 / math.sqrt(math.sqrt(q)))
                if hl[b] < 1e-13 * dt or count[b] >= max_substeps:
                    status[start + b] = STATUS_FAILED
                    active[b] = False
                    n_active -= 1
                    for c in range(4):
                        for i in range(N):
                            y[c, i, b] = fol[c, i, start + b]
        for c in range(4):
            for i in range(N):
                for b in range(nb):
                    fol[c, i, start + b] = y[c, i, b]
        for b in range(nb):
            if status[start + b] == STATUS_OK:
                h[start + b] = min(hl[b], dt)
            substeps[start + b] = count[b]


@_jit
def integrate_into(fol, leader_pos, leader_vel, dt, h, kargs, status, substeps, max_substeps=200_000):
    """Compiled entry for callers inside numba: ``kargs`` from :func:`kernel_args`."""
    _integrate(fol, leader_pos, leader_vel, dt, h, kargs[0], kargs[1], kargs[2], kargs[3], kargs[4],
               kargs[5], kargs[6], kargs[7], kargs[8], kargs[9], kargs[10], max_substeps, status,
               substeps)


def integrate_interval(fol: np.ndarray, leader_pos: np.ndarray, leader_vel: np.ndarray, dt: float,
                       h: np.ndarray, args: tuple, max_substeps: int = 200_000,
                       threads: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Advance every lane by one control interval, in place.

    Args:
        fol: ``(4, N, B)`` follower states ``(x, y, v_x, v_y)``, C-contiguous float64; updated.
        leader_pos: ``(2, B)`` (one leader) or ``(2, M, B)`` leader positions at the interval's start.
        leader_vel: the leader velocities held over the interval, shaped like ``leader_pos``.
        dt: interval length.
        h: ``(B,)`` suggested substep per lane; updated.
        args: from :func:`kernel_args`.
        max_substeps: substeps (accepted plus rejected) after which a lane fails.
        threads: share the lane blocks among this many threads (opt-in: with the other core busy,
            threads only add overhead). The result is bit-identical to ``threads=1``.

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
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        _integrate_threads(fol, leader_pos, leader_vel, float(dt), h, *args, max_substeps, status, substeps,
                           4 * threads)
    else:
        _integrate(fol, leader_pos, leader_vel, float(dt), h, *args, max_substeps, status, substeps)
    return status, substeps


def kernel_args(physics, n_followers: int, rtol: float, atol: float) -> tuple:
    """The kernel's parameter tuple for a :class:`~confine_env.params.Physics`."""
    mode, n = power_mode(physics.alpha)
    lap = physics.laplacian(n_followers)
    return (float(physics.A), float(physics.k), mode, n, float(physics.alpha), lap,
            float(physics.consensus_position_gain), float(physics.consensus_velocity_gain),
            bool(physics.coupled), float(rtol), float(atol))


@_jit
def _derivative(y, lpos, out, A, k, mode, n, alpha, lap, cp, cv, coupled):
    B = y.shape[2]
    _rhs(y, lpos[0], lpos[1], out, B, A, k, mode, n, alpha, lap, cp, cv, coupled)  # lpos: (2, M, B)


def follower_derivative(fol: np.ndarray, leader_pos: np.ndarray, args: tuple) -> np.ndarray:
    """``d fol / dt`` of eq:MainSys for ``fol`` ``(4, N, B)`` and leader positions ``(2, B)`` or
    ``(2, M, B)``."""
    fol = np.ascontiguousarray(fol, dtype=float)
    out = np.empty_like(fol)
    lpos = np.asarray(leader_pos, dtype=float)
    if lpos.ndim == 2:
        lpos = lpos[:, None, :]
    _derivative(fol, np.ascontiguousarray(lpos), out, *args[:9])
    return out
