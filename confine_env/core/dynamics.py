"""eq:MainSys, written once: the repulsion of one leader, a follower's right-hand side, and the
batched right-hand side with several leaders and the Remark's consensus term.

The point-mass kernel (:mod:`confine_env.core.kernels`), its generated Runge-Kutta steps
(:mod:`confine_env.core.rk_codegen`) and the robot model (:mod:`confine_env.core.unicycle`) all call
these; nothing else writes the force.

Powers. ``|d|^(2 alpha) = (r^2)^alpha`` is computed in :func:`inv_pow`, the one place that
decides it: integer alpha by repeated squaring, half-integer alpha by squaring and one sqrt,
anything else by ``pow`` (correct, about 10x slower).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from confine_env.core.tableaus import METHODS, method_index

__all__ = ["POW_GENERAL", "POW_INTEGER", "POW_HALF_INTEGER", "R2_FLOOR", "KernelParams", "Force", "power_mode",
           "inv_pow", "force", "repulsion", "follower_rhs", "rhs_rows", "kernel_args", "follower_derivative"]

POW_GENERAL, POW_INTEGER, POW_HALF_INTEGER = 0, 1, 2
_MAX_POW_BITS = 6  # repeated squaring covers integer parts of alpha below 2**6
R2_FLOOR = 1e-300  # keeps the divisor provably positive (and the loop vectorisable)

_jit = numba.njit(cache=True, error_model="numpy", nogil=True)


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
    method: int  # the Runge-Kutta method's number (confine_env.core.tableaus.method_index)
    controller_root: int  # its step-size controller's root of the error ratio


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


class Force(NamedTuple):
    """The scalars of eq:MainSys. Hot loops take these, not :class:`KernelParams`: passing a tuple
    that holds an array (the Laplacian) into an inlined helper costs a reference count each time."""

    A: float
    k: float
    power_mode: int
    power_n: int
    alpha: float


@numba.njit(inline="always")
def force(P):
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
def follower_rhs(z, lx, ly, F, mode):
    """eq:MainSys for one follower ``z = (x, y, v_x, v_y)`` and one leader: ``dz/dt``."""
    gx, gy = repulsion(z[0], z[1], lx, ly, F, mode)
    return z[2], z[3], gx - F.k * z[2], gy - F.k * z[3]


@_jit
def rhs_rows(y, lx, ly, out, o, b0, b1, P):
    """``out[o:o + 4] = f(y[0:4])`` for lanes ``b0 .. b1`` of arrays ``[component, follower, lane]``:
    eq:MainSys with the repulsions of every leader summed (``lx, ly`` are ``(M, lanes)``), plus the
    Remark's consensus term."""
    N = y.shape[1]
    F = force(P)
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


def kernel_args(physics, n_followers: int, rtol: float, atol: float, method: str = "dopri5") -> KernelParams:
    """The kernel's parameters for a :class:`~confine_env.core.params.Physics`, N followers, the
    tolerances and the Runge-Kutta ``method`` (a key of :data:`confine_env.core.tableaus.METHODS`)."""
    mode, n = power_mode(physics.alpha)
    index = method_index(method)
    return KernelParams(A=float(physics.A), k=float(physics.k), power_mode=mode, power_n=n,
                        alpha=float(physics.alpha), laplacian=physics.laplacian(n_followers),
                        consensus_position_gain=float(physics.consensus_position_gain),
                        consensus_velocity_gain=float(physics.consensus_velocity_gain),
                        coupled=bool(physics.coupled), rtol=float(rtol), atol=float(atol),
                        method=index, controller_root=METHODS[method].controller_root)


@_jit
def _derivative(y, lpos, out, P):
    rhs_rows(y, lpos[0], lpos[1], out, 0, 0, y.shape[2], P)  # lpos: (2, M, B)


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
