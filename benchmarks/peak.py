"""This core's double-precision arithmetic rates, from tiny compiled loops: the yardsticks of the
benchmarks' fraction of peak.

Two rates: with fused multiply-adds (the core's peak, 2 flops an instruction) and with separate
multiplies and adds, the instructions the kernel is allowed (fusing would change its results).
On a core whose adders are separate from its multipliers (AMD's Zen) the second is about as high
as the first; on one where both share the same two ports (Intel's Skylake) it is half.

Each loop keeps its chains of ``x <- x m + c`` in registers: a block of 64 slots, vectorised over
the slots as the kernel is, with independent chains a slot to hide the latency and a few rounds
of them a slot visit. Which shape reaches the peak depends on the core and on how LLVM unrolls
it, so each rate is the best over a few shapes. (An earlier loop kept its accumulators in an
array; on AMD's Zen 3 LLVM spilled them, and it read 27 to 29 GFLOP/s for the FMA rate where
these loops read 43 to 46, for the FMA rate and for separate multiplies and adds alike.)
"""

from __future__ import annotations

import functools
import time

import numba
import numpy as np

_SLOTS = 64
_SHAPES = ((8, 4), (8, 8), (8, 16), (12, 4), (12, 8))  # (chains a slot, rounds a slot visit)


@functools.cache
def _chain_loop(chains: int, rounds: int, fused: bool):
    """A compiled ``loop(n, m, c)``: ``n`` passes over the slots, ``rounds`` multiply-adds on each
    of ``chains`` register chains a slot. Written out, as numba cannot unroll over names."""
    if not (isinstance(chains, int) and isinstance(rounds, int) and chains > 0 and rounds > 0):
        raise ValueError(f"chains and rounds must be positive ints, got {chains!r} and {rounds!r}")
    xs = ", ".join(f"x{j}" for j in range(chains))
    row = ", ".join(f"X[{j}, s]" for j in range(chains))
    step = "; ".join(f"x{j} = x{j} * m + c" for j in range(chains))
    source = f"""
def loop(n, m, c):
    X = np.empty(({chains}, {_SLOTS}))
    for j in range({chains}):
        for s in range({_SLOTS}):
            X[j, s] = 1.0 + 1e-3 * (j + s)
    for _ in range(n):
        for s in range({_SLOTS}):
            {xs} = {row}
            for _r in range({rounds}):
                {step}
            {row} = {xs}
    return X.sum()
"""
    namespace = {"np": np, "__name__": __name__}
    exec(source, namespace)  # noqa: S102 (our own source, built above)
    return numba.njit(fastmath=fused, error_model="numpy")(namespace["loop"])


def arithmetic_rate(fused: bool, repeats: int = 5, seconds: float = 0.05) -> float:
    """Double-precision FLOP/s of this core (2 per multiply-add, fused or not), best over the
    loop shapes and ``repeats`` runs of about ``seconds`` each (this thread's CPU time)."""
    best = 0.0
    for chains, rounds in _SHAPES:
        loop = _chain_loop(chains, rounds, fused)
        loop(1, 0.999, 1e-3)
        flops_per_pass = 2 * chains * rounds * _SLOTS
        start = time.thread_time()
        loop(1000, 0.999, 1e-3)
        passes = max(1000, int(seconds / max(time.thread_time() - start, 1e-9) * 1000))
        for _ in range(repeats):
            start = time.thread_time()
            loop(passes, 0.999, 1e-3)
            best = max(best, flops_per_pass * passes / (time.thread_time() - start))
    return best


def fma_flops(repeats: int = 5) -> float:
    """This core's fused multiply-add rate (its peak), FLOP/s."""
    return arithmetic_rate(True, repeats)


def mul_add_flops(repeats: int = 5) -> float:
    """This core's rate of separate multiplies and adds (the kernel's instructions), FLOP/s."""
    return arithmetic_rate(False, repeats)
