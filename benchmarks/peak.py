"""This core's double-precision FMA rate, from a tiny compiled loop: the yardstick of the
benchmarks' fraction of peak."""

from __future__ import annotations

import time

import numba
import numpy as np

_FMA_CHAINS = 64  # independent accumulators: enough to hide the FMA latency, few enough for registers


@numba.njit(fastmath=True, cache=True)
def _fma_loop(n: int, m: float, c: float) -> float:
    acc = np.empty(_FMA_CHAINS)
    for j in range(_FMA_CHAINS):
        acc[j] = 1.0 + 1e-3 * j
    for _ in range(n):
        for j in range(_FMA_CHAINS):
            acc[j] = acc[j] * m + c  # fastmath contracts this to one fused multiply-add
    return acc.sum()


def fma_flops(repeats: int = 5, n: int = 2_000_000) -> float:
    """Double-precision FLOP/s (2 per FMA) of numba's code on this core, best of ``repeats``
    (this thread's CPU time)."""
    _fma_loop(10, 0.999, 1e-3)
    best = 0.0
    for _ in range(repeats):
        start = time.thread_time()
        _fma_loop(n, 0.999, 1e-3)
        best = max(best, 2 * _FMA_CHAINS * n / (time.thread_time() - start))
    return best
