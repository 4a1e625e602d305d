"""Where a step's time goes: ``python -m benchmarks.kernel_split``.

Case 1 under the paper's open-loop leader (clockwise) from the 0.05 ball, 4096 lanes, N = 1 and
N = 3 followers, one thread, thread CPU time, all in one run. Per lane-substep it times

* the register step alone: :func:`confine_env.core._rk_steps.dopri5_registers` on one full block of
  slots, over and over (no scheduling, no refills);
* the kernel: :func:`confine_env.core.kernels.integrate_interval` replaying intervals recorded from
  the env (the step plus the lane scheduling around it);
* the env: ``BatchEngine.step`` (the kernel plus the observation, reward and target);

and sets them against the arithmetic's ceiling: ``kernels.FLOPS_PER_FOLLOWER_SUBSTEP`` at this core's
rate of separate multiplies and adds (:mod:`benchmarks.peak`; the kernel may not fuse a multiply
and an add, which would change results), and at its FMA peak.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numba
import numpy as np

from agents.open_loop import OpenLoopLeader
from benchmarks.peak import fma_flops, mul_add_flops
from confine_env.core import kernels
from confine_env.core._rk_steps import dopri5_registers
from confine_env.core.dynamics import force
from confine_env.core.engine import BatchEngine
from confine_env.core.rk_support import Z_ROWS
from confine_env.core.scenarios import make_scenario

_clock = time.thread_time
_W = kernels._BLOCK


@numba.njit(error_model="numpy", cache=True)
def _repeat_register_step(Y0, K00, L0, h, F, rtol, atol, reps):
    """``reps`` register steps of one full block (work arrays with the scheduler's constant
    inner extents, so that LLVM vectorises the step as it does in the kernel)."""
    N = Y0.shape[0]
    Z = np.empty((N, Z_ROWS, _W))  # the state, rows 0-3, and its first stage, rows 4-7
    ZS = np.empty((N, Z_ROWS, _W))
    L = np.empty((4, 1, _W))
    tau = np.zeros(_W)
    hs = np.empty(_W)
    Z[:, 0:4] = Y0
    Z[:, 4:8] = K00
    L[:] = L0
    hs[:] = h
    for _ in range(reps):
        dopri5_registers(Z, ZS, L, tau, hs, _W, F, rtol, atol)
    return ZS[0, 8, 0]


def split(n_followers: int, num_envs: int = 4096, steps: int = 300, repeats: int = 3) -> dict:
    """ns per lane-substep of the register step, the kernel and the env step (medians)."""
    sc = make_scenario("case1", n_followers=n_followers)
    engine = BatchEngine(sc, num_envs)
    engine.reset(np.arange(num_envs), [np.random.default_rng(0)] * num_envs, {"init_radius": 0.05})
    leader = OpenLoopLeader(sc, direction=-1)

    def action():
        return np.broadcast_to(leader.action(int(engine.steps[0])), (num_envs, 2))

    intervals = []
    for k in range(100 + steps):  # past the step-size controller's start-up transient
        if k >= 100 and k % 30 == 0:  # recorded: state, suggested substep, leader, velocity
            vel = np.empty((2, 1, num_envs))
            vel[:, 0, :] = (np.asarray(leader.action(int(engine.steps[0]))) * sc.leader.max_speed)[:, None]
            intervals.append((engine.fol.copy(), engine.h.copy(), engine.leader.copy(), vel))
        engine.step(action())

    env_rates = []
    for _ in range(repeats):
        substeps, start = 0, _clock()
        for _ in range(steps // repeats):
            engine.step(action())
            substeps += int(engine.substeps.sum())
        env_rates.append((_clock() - start) / substeps)

    P = engine.kernel_args
    kernel_rates = []
    kernels.integrate_interval(intervals[0][0].copy(), intervals[0][2], intervals[0][3], sc.dt,
                               intervals[0][1].copy(), P)
    for _ in range(repeats):
        elapsed, substeps = 0.0, 0
        for fol, h, lpos, vel in intervals:
            fol, h = fol.copy(), h.copy()
            start = _clock()
            _, taken = kernels.integrate_interval(fol, lpos, vel, sc.dt, h, P)
            elapsed += _clock() - start
            substeps += int(taken.sum())
        kernel_rates.append(elapsed / substeps)

    fol, h, lpos, vel = intervals[0]
    Y0 = np.ascontiguousarray(np.transpose(fol[:, :, :_W], (1, 0, 2)))
    K00 = np.zeros_like(Y0)
    for i in range(n_followers):  # a realistic first stage: f at the start of the interval
        K00[i] = kernels.follower_derivative(fol[:, i:i + 1, :_W], lpos[:, 0, :_W], P)[:, 0]
    L0 = np.concatenate([lpos[:, :, :_W], vel[:, :, :_W]])
    step_h = float(np.median(h[:_W]))
    F = force(P)
    reps = 20_000
    _repeat_register_step(Y0, K00, L0, step_h, F, P.rtol, P.atol, 1)
    step_rates = []
    for _ in range(repeats):
        start = _clock()
        _repeat_register_step(Y0, K00, L0, step_h, F, P.rtol, P.atol, reps)
        step_rates.append((_clock() - start) / (reps * _W))
    return {"n_followers": n_followers, "num_envs": num_envs,
            "register_step_ns": 1e9 * statistics.median(step_rates),
            "kernel_ns": 1e9 * statistics.median(kernel_rates),
            "env_step_ns": 1e9 * statistics.median(env_rates)}


def main(argv: list[str] | None = None) -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    fused, separate = fma_flops(), mul_add_flops()
    flops = kernels.FLOPS_PER_FOLLOWER_SUBSTEP
    print(f"This core: {separate / 1e9:.1f} GFLOP/s with separate multiplies and adds, {fused / 1e9:.1f} with fused "
          f"ones (its peak). At {flops} flops per follower-substep, the kernel's arithmetic takes at least "
          f"{1e9 * flops / separate:.1f} ns per follower-substep ({1e9 * flops / fused:.1f} at the FMA peak).\n")
    print("| N | register step alone | kernel (step and scheduling) | env step (kernel, observation, reward, "
          "target) |\n|---|---|---|---|")
    for n in (1, 3):
        r = split(n)
        cells = [f"{r[k]:.1f} ns per lane-substep, {r[k] / n:.1f} per follower-substep"
                 for k in ("register_step_ns", "kernel_ns", "env_step_ns")]
        print(f"| {n} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
