"""This core's double-precision arithmetic rates, from tiny compiled loops: the yardsticks of the
benchmarks' fraction of peak.

Two rates: with fused multiply-adds (the core's peak, 2 flops an instruction) and with separate
multiplies and adds, the instructions the kernel is allowed (fusing would change its results).
On a core whose adders are separate from its multipliers (AMD's Zen) the second is about as high
as the first; on one where both share the same two ports (Intel's Skylake) it is half.

Each loop keeps its chains of ``x <- x m + c`` in registers: a block of 64 slots, vectorised over
the slots as the kernel is, with ``k`` independent chains a slot to hide the latency. How many
chains it takes depends on the core, so each rate is the best over a few ``k``. (An earlier loop
kept its accumulators in an array; on AMD's Zen 3 LLVM spilled them and it read 27 GFLOP/s where
these read 41 and 46.)
"""

from __future__ import annotations

import time

import numba
import numpy as np

_SLOTS = 64
_CHAIN_COUNTS = (8, 10, 12, 16)
_ROUNDS = 4  # multiply-adds a chain per slot visit (the loop over them unrolls)


def _chain_loop(chains: int, fused: bool):
    """A compiled ``loop(n, m, c)``: ``n`` passes over the slots, ``_ROUNDS`` multiply-adds on
    each of ``chains`` register chains a slot. Written out, as numba cannot unroll over names."""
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
            for _r in range({_ROUNDS}):
                {step}
            {row} = {xs}
    return X.sum()
"""
    namespace = {"np": np}
    exec(source, namespace)  # noqa: S102 (our own source, built above)
    return numba.njit(fastmath=fused, error_model="numpy")(namespace["loop"])


def arithmetic_rate(fused: bool, repeats: int = 5, seconds: float = 0.05) -> float:
    """Double-precision FLOP/s of this core (2 per multiply-add, fused or not), best over the
    chain counts and ``repeats`` runs of about ``seconds`` each (this thread's CPU time)."""
    best = 0.0
    for chains in _CHAIN_COUNTS:
        loop = _chain_loop(chains, fused)
        loop(1, 0.999, 1e-3)
        flops_per_pass = 2 * chains * _ROUNDS * _SLOTS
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
