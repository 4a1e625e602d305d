"""The physics: follower dynamics of eq:MainSys and its error-controlled integrator (numba).

This is the only implementation of the follower dynamics in the project. Every env, the analysis
tools and the benchmark call it.

Layout. Follower states are a structure of arrays ``fol[c, i, b]``: component ``c`` in
``(x, y, v_x, v_y)``, follower ``i < N``, episode (lane) ``b < B``. The lane index is innermost,
so LLVM vectorises the loops across episodes. A single environment is the case ``B = 1``.

Leader. Over one control interval the leader moves at constant velocity ``u`` (zero-order
hold), so its path is exactly ``p_l(t0 + s) = p_l(t0) + u s``.

Integrator. An explicit embedded Runge-Kutta pair of :mod:`confine_env.core.tableaus`, chosen by
``Integrator.method``: Dormand-Prince 5(4) (the default) or 8(5,3). Each lane has its own
step-size controller, ``h <- h * clip(SAFETY q^(-1/root), MAX_SHRINK, MAX_GROWTH)`` for error
ratio q (the maximum over components and followers), with root 4 for DOPRI5 (more cautious than
the textbook 5, and two square roots instead of a ``pow``) and 8 for DOP853. Each lane takes as
many substeps as its own error demands (many in close passes, few in ordinary motion). The
suggested substep ``h[b]`` is carried from one interval to the next (it is part of the episode
state).

Scheduling. Lanes are integrated ``_BLOCK`` at a time, each in a slot of the block's work arrays,
all slots advancing together through the same vectorised arithmetic, one substep at a time. A
lane that finishes its interval hands its slot to the next waiting lane at once, so a lane in a
close pass holds back no other. Two paths do the arithmetic: for uncoupled followers, one leader
and integer alpha (the paper's setting) each follower's seven stages stay in registers; coupled
followers, several leaders and other alpha go stage-major, each stage one pass over all followers
(the consensus term needs every follower's stage value). Both steps of every method are generated
from its tableau (:mod:`confine_env.core.rk_codegen`) and perform each lane's floating-point
operations in the same order, so they agree bit for bit, and a lane's arithmetic never depends on
the other lanes or on its slot: lane b of a batch is bit-identical to the same episode simulated
alone, with or without threads.

The dynamics themselves (the force, the powers) are :mod:`confine_env.core.dynamics`, re-exported
here.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from confine_env.core._rk_steps import STORED_STAGES, substep
from confine_env.core.dynamics import (
    POW_GENERAL,
    POW_HALF_INTEGER,
    POW_INTEGER,
    R2_FLOOR,
    Force,
    KernelParams,
    follower_derivative,
    follower_rhs,
    force,
    inv_pow,
    kernel_args,
    power_mode,
    repulsion,
    rhs_rows,
)
from confine_env.core.rk_support import (
    CARRIED,
    Z_ROWS,
    stage_leader,
    step_factor,
    to_rows,
)

__all__ = [
    "POW_GENERAL",
    "POW_INTEGER",
    "POW_HALF_INTEGER",
    "STATUS_OK",
    "STATUS_FAILED",
    "R2_FLOOR",
    "FLOPS_PER_FOLLOWER_SUBSTEP",
    "Force",
    "IntervalArrays",
    "KernelParams",
    "inv_pow",
    "power_mode",
    "repulsion",
    "kernel_args",
    "integrate_into",
    "integrate_interval",
    "follower_derivative",
]

STATUS_OK, STATUS_FAILED = 0, 1

MIN_STEP_FRACTION = 1e-13  # a lane whose step falls below this fraction of dt has failed

_jit = numba.njit(cache=True, error_model="numpy", nogil=True)

# Floating-point operations per follower-substep of the register path (one leader, integer alpha),
# each +, -, *, / one, max and abs none: 6 right-hand sides of 25 (2 for d, 3 for |d|^2, 12 for the
# power by squaring over the 6 bits, 1 division, 1 for A, 2 for g d, 4 for the damping),
# 46 per component for the six stage combinations (one of m stages costs 2 m + 1), 6 per stage for
# 5 stage times and leader positions, 15 per component for the error ratio. The benchmark's
# fraction of peak uses it.
FLOPS_PER_FOLLOWER_SUBSTEP = 6 * 25 + 4 * 46 + 5 * 6 + 4 * 15
_BLOCK = 64  # slots integrated together: a block's work arrays stay in the L1 cache for small N
_FRESH_PASS = 16  # stage-major path: refilled slots' first stages in one pass over all when >= 1 / this


class IntervalArrays(NamedTuple):
    """The per-lane arrays of one control interval: follower states ``(4, N, B)`` (updated),
    leader positions and velocities ``(2, M, B)``, the suggested substep ``(B,)`` (updated), and
    the outputs, each lane's status and substep count."""

    fol: np.ndarray
    leader_pos: np.ndarray
    leader_vel: np.ndarray
    h: np.ndarray
    status: np.ndarray
    substeps: np.ndarray


class _Slots(NamedTuple):
    """The scheduler's per-slot work arrays (:mod:`confine_env.core.rk_support` has the layout)."""

    Z: np.ndarray  # state and first stage
    L: np.ndarray  # the leader's position and velocity
    tau: np.ndarray  # time into the interval
    hs: np.ndarray  # this substep
    hl: np.ndarray  # the next substep the controller suggests
    count: np.ndarray  # substeps so far
    lane: np.ndarray  # the lane in the slot
    done: np.ndarray  # the lane finished or failed its interval


class _Rows(NamedTuple):
    """The stage-major path's row-major copies and stages, and the leader at a stage time."""

    Y: np.ndarray
    K0: np.ndarray
    YS: np.ndarray
    KS: np.ndarray
    lx: np.ndarray
    ly: np.ndarray


@numba.njit(inline="always", error_model="numpy")
def _first_stages(slots, rows, fresh, n, nb, P, registers):
    """The first stage f(state), at the interval's start, of the ``n`` refilled slots ``fresh[:n]``.
    The register path goes slot by slot in scalar code: measured faster than one vector pass over
    all slots (its conditional stores became masked ones) or over the refilled slots gathered. The
    stage-major path computes it in its row-major copy, for all ``nb`` slots at once when many are
    refilled."""
    Z, L, tau, hs = slots.Z, slots.L, slots.tau, slots.hs
    if registers:
        F = force(P)
        for j in range(n):
            s = fresh[j]
            ts = tau[s] + 0.0 * hs[s]
            lx_s, ly_s = L[0, 0, s] + L[2, 0, s] * ts, L[1, 0, s] + L[3, 0, s] * ts
            for i in range(Z.shape[0]):
                Z[i, 4, s], Z[i, 5, s], Z[i, 6, s], Z[i, 7, s] = follower_rhs(
                    (Z[i, 0, s], Z[i, 1, s], Z[i, 2, s], Z[i, 3, s]), lx_s, ly_s, F, POW_INTEGER)
        return
    every_slot = n * _FRESH_PASS >= nb  # one pass over all slots costs about as much as a few slots
    if every_slot:
        _first_stage_rows(slots, rows, 0, nb, P)
    KS = rows.KS
    for j in range(n):
        s = fresh[j]
        if not every_slot:
            _first_stage_rows(slots, rows, s, s + 1, P)
        for i in range(Z.shape[0]):
            for c in range(4):
                Z[i, 4 + c, s] = KS[0, c, i, s]


@numba.njit(inline="always")
def _first_stage_rows(slots, rows, b0, b1, P):
    """The stage-major path's f of the states of slots ``b0 .. b1``, into ``KS[0]``."""
    to_rows(slots.Z, rows.Y, 0, 4, b0, b1)
    stage_leader(rows.lx, rows.ly, slots.L, slots.tau, slots.hs, 0.0, b0, b1)
    rhs_rows(rows.Y, rows.lx, rows.ly, rows.KS[0], 0, b0, b1, P)


# ------------------------------------------------------------------ scheduling lanes on slots
@_jit
def _integrate_lanes(lanes, dt, P, max_substeps, lo, hi):
    """Lanes ``lo .. hi`` over one interval. ``_BLOCK`` slots are integrated together; a lane that
    finishes its interval hands its slot to the next waiting lane at once, so a lane that needs
    many substeps (a close pass) holds back no other. A lane's arithmetic is the same whichever
    slot it is in and whatever shares the block. The register path serves uncoupled followers, one
    leader and integer alpha (the paper's setting); the rest takes the stage-major path."""
    fol, h, status, substeps = lanes.fol, lanes.h, lanes.status, lanes.substeps
    N, M, W = fol.shape[1], lanes.leader_pos.shape[1], _BLOCK
    registers = not P.coupled and M == 1 and P.power_mode == POW_INTEGER
    F = force(P)
    Z = np.empty((N, Z_ROWS, W))
    ZS = np.empty((N, Z_ROWS, W))
    Ns = 0 if registers else N  # the stage-major path's row-major copies and its stored stages
    rows = _Rows(np.empty((4, Ns, W)), np.empty((4, Ns, W)), np.empty((Z_ROWS, Ns, W)),
                 np.empty((STORED_STAGES, 4, Ns, W)), np.empty((M, W)), np.empty((M, W)))
    L = np.empty((4, M, W))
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
        _load_lane(lanes, dt, _Slots(Z, L, tau, hs, hl, count, lane, done), nb, waiting)
        fresh[nb] = nb
        nb += 1
        waiting += 1
    _first_stages(_Slots(Z, L, tau, hs, hl, count, lane, done), rows, fresh, nb, nb, P, registers)
    while nb > 0:
        for s in range(nb):
            hs[s] = min(hl[s], dt - tau[s])
        substep(Z, ZS, L, tau, hs, nb, F, rows, P, registers)
        for s in range(nb):
            err[s] = 0.0
        for i in range(N):
            for s in range(nb):
                err[s] = max(err[s], ZS[i, 8, s])
        for s in range(nb):
            fac[s] = step_factor(err[s], P.controller_root)
        for s in range(nb):
            if not err[s] <= 1.0:  # rejected: the slot keeps its state and first stage
                for i in range(N):
                    for r in range(CARRIED):
                        ZS[i, r, s] = Z[i, r, s]
        for i in range(N):  # (unconditional: a conditional copy vectorises into slow masked stores)
            for r in range(CARRIED):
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
                _load_lane(lanes, dt, _Slots(Z, L, tau, hs, hl, count, lane, done), s, waiting)
                fresh[n_fresh] = s
                n_fresh += 1
                waiting += 1
                s += 1
            else:
                nb -= 1
                if s < nb:  # move the last slot here (it may be finished too: look again)
                    _move_slot(_Slots(Z, L, tau, hs, hl, count, lane, done), nb, s)
        if n_fresh > 0:
            _first_stages(_Slots(Z, L, tau, hs, hl, count, lane, done), rows, fresh, n_fresh, nb, P, registers)


@numba.njit(inline="always")
def _load_lane(lanes, dt, slots, s, b):
    """Lane ``b`` into slot ``s``, at the start of its interval (its first stage is still to compute)."""
    fol, lpos, lvel = lanes.fol, lanes.leader_pos, lanes.leader_vel
    Z, L = slots.Z, slots.L
    for i in range(fol.shape[1]):
        for c in range(4):
            Z[i, c, s] = fol[c, i, b]
    for j in range(lpos.shape[1]):
        for c in range(2):
            L[c, j, s] = lpos[c, j, b]
            L[2 + c, j, s] = lvel[c, j, b]
    slots.tau[s] = 0.0
    slots.hs[s] = 0.0  # read (times 0) by the first stage's leader position
    slots.hl[s] = min(lanes.h[b], dt)
    slots.count[s] = 0
    slots.lane[s] = b
    slots.done[s] = False


@numba.njit(inline="always")
def _move_slot(slots, src, dst):
    Z, L = slots.Z, slots.L
    for i in range(Z.shape[0]):
        for r in range(CARRIED):
            Z[i, r, dst] = Z[i, r, src]
    for c in range(4):
        for j in range(L.shape[1]):
            L[c, j, dst] = L[c, j, src]
    slots.tau[dst], slots.hl[dst], slots.count[dst] = slots.tau[src], slots.hl[src], slots.count[src]
    slots.lane[dst], slots.done[dst] = slots.lane[src], slots.done[src]


@_jit
def _integrate(lanes, dt, P, max_substeps):
    _integrate_lanes(lanes, dt, P, max_substeps, 0, lanes.fol.shape[2])


@numba.njit(cache=True, error_model="numpy", nogil=True, parallel=True)
def _integrate_threads(lanes, dt, P, max_substeps, chunks):
    """:func:`_integrate` with the lanes split into ``chunks`` ranges shared among threads: a
    lane's arithmetic is unchanged, so the result is bit-identical to the serial one."""
    B = lanes.fol.shape[2]
    per = (B + chunks - 1) // chunks
    for c in numba.prange(chunks):
        if c * per < B:
            _integrate_lanes(lanes, dt, P, max_substeps, c * per, min(B, (c + 1) * per))


@_jit
def integrate_into(lanes, dt, kargs, max_substeps=200_000):
    """Compiled entry for callers inside numba: ``lanes`` an :class:`IntervalArrays` (leaders
    ``(2, M, B)``) and ``kargs`` a :class:`KernelParams` from :func:`kernel_args`; see
    :func:`integrate_interval`."""
    _integrate(lanes, dt, kargs, max_substeps)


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
    lanes = IntervalArrays(fol, leader_pos, leader_vel, h, status, substeps)
    if threads > 1 and B > _BLOCK:
        saved = numba.get_num_threads()
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        try:
            _integrate_threads(lanes, float(dt), args, max_substeps, 4 * threads)
        finally:
            numba.set_num_threads(saved)
    else:
        _integrate(lanes, float(dt), args, max_substeps)
    return status, substeps
