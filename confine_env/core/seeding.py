"""Many seeded generators at once, each the one ``gymnasium.utils.seeding.np_random(seed)`` makes.

Gymnasium seeds a generator as ``Generator(PCG64(SeedSequence(seed)))``. Most of its 13-18 us
go into ``SeedSequence``: hashing the seed into a 128-bit pool, then hashing the pool into
PCG64's four seed words, one Python-level loop iteration per 32-bit word. For a reset of
thousands of lanes, :func:`seeded_generators` runs those two hashes (numpy's
``SeedSequence.mix_entropy`` and ``generate_state``, O'Neill's ``seed_seq``) for every lane at
once, as uint32 array arithmetic, and hands each lane's words to PCG64 through
:class:`PrecomputedSeedSequence`. Each generator's stream is bit-identical to Gymnasium's
(``tests/core/test_seeding.py`` checks the words and the draws against numpy's own classes).

Seeds outside the fast path (not a Python ``int``, negative, or 2**64 and above), and calls
with fewer than 16 fast-path seeds (where the array arithmetic costs more than it saves), go to
Gymnasium's ``np_random`` itself, which also gives its errors for bad seeds.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium.utils import seeding
from numpy.random.bit_generator import ISpawnableSeedSequence

__all__ = ["PrecomputedSeedSequence", "seed_words", "seeded_generators"]

# numpy/random/bit_generator.pyx (SeedSequence), pool size 4
_INIT_A, _MULT_A = np.uint32(0x43B0D7E5), np.uint32(0x931E8875)
_INIT_B, _MULT_B = np.uint32(0x8B51F9DD), np.uint32(0x58F38DED)
_MIX_MULT_L, _MIX_MULT_R = np.uint32(0xCA01F9DD), np.uint32(0x4973F715)
_XSHIFT = np.uint32(16)
_POOL = 4
_FAST_LIMIT = 2**64  # seeds below this are one or two 32-bit words of entropy
_FEWEST = 16  # the array arithmetic costs about what 16 Gymnasium seedings do: fewer go one by one


class _Hash:
    """``hashmix`` with its running multiplier: one uint32 constant shared by every lane."""

    def __init__(self, init: np.uint32, mult: np.uint32):
        self.const, self.mult = init, mult

    def __call__(self, value: np.ndarray) -> np.ndarray:
        value = value ^ self.const
        self.const = self.const * self.mult
        value = value * self.const
        return value ^ (value >> _XSHIFT)


def _mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    result = _MIX_MULT_L * x - _MIX_MULT_R * y
    return result ^ (result >> _XSHIFT)


def seed_words(seeds: np.ndarray) -> np.ndarray:
    """PCG64's seed words ``(K, 4) uint64`` for seeds ``0 <= seed < 2**64``: row k equals
    ``numpy.random.SeedSequence(int(seeds[k])).generate_state(4, numpy.uint64)``."""
    seeds = np.asarray(seeds, dtype=np.uint64)
    with np.errstate(over="ignore"):  # uint32 arithmetic wraps, as in the Cython original
        low = (seeds & np.uint64(0xFFFFFFFF)).astype(np.uint32)
        high = (seeds >> np.uint64(32)).astype(np.uint32)
        zero = np.zeros_like(low)
        # SeedSequence.mix_entropy: the entropy is [low, high], or [low] when high is 0, which a
        # pool of 4 words pads with zeros, so both are [low, high, 0, 0]
        hashmix = _Hash(_INIT_A, _MULT_A)
        pool = [hashmix(low), hashmix(high), hashmix(zero), hashmix(zero)]
        for src in range(_POOL):
            for dst in range(_POOL):
                if src != dst:
                    pool[dst] = _mix(pool[dst], hashmix(pool[src]))
        hashmix = _Hash(_INIT_B, _MULT_B)  # SeedSequence.generate_state(4, uint64): 8 words, cycling the pool
        words = np.stack([hashmix(pool[i % _POOL]) for i in range(2 * _POOL)], axis=1)
    return words.astype("<u4").view("<u8").astype(np.uint64)


class PrecomputedSeedSequence(ISpawnableSeedSequence):
    """A stand-in for ``numpy.random.SeedSequence(entropy)`` whose PCG64 seed words are known.

    ``generate_state(4, uint64)`` (what PCG64 asks for) returns those words; anything else, and
    ``spawn``, goes to a real ``SeedSequence(entropy)``, made on first use. It is what the
    vector env's lane generators (internal) carry as ``bit_generator.seed_seq``; it has
    ``entropy`` but not SeedSequence's other attributes (``spawn_key``, ``pool``, ``state``).
    """

    def __init__(self, entropy: int, pcg64_words: np.ndarray):
        self.entropy = entropy
        self._pcg64_words = pcg64_words
        self._full: np.random.SeedSequence | None = None

    def _sequence(self) -> np.random.SeedSequence:
        if self._full is None:
            self._full = np.random.SeedSequence(self.entropy)
        return self._full

    def generate_state(self, n_words: int, dtype: type = np.uint32) -> np.ndarray:
        if n_words == _POOL and np.dtype(dtype) == np.dtype(np.uint64):
            return self._pcg64_words.copy()
        return self._sequence().generate_state(n_words, dtype)

    def spawn(self, n_children: int) -> list[np.random.SeedSequence]:
        return self._sequence().spawn(n_children)


def seeded_generators(seeds: Sequence[int]) -> list[np.random.Generator]:
    """``[gymnasium.utils.seeding.np_random(s)[0] for s in seeds]``, bit for bit, in bulk."""
    fast = [k for k, s in enumerate(seeds) if type(s) is int and 0 <= s < _FAST_LIMIT]
    if len(fast) < _FEWEST:
        fast = []
    out: list[np.random.Generator | None] = [None] * len(seeds)
    if fast:
        words = seed_words(np.array([seeds[k] for k in fast], dtype=np.uint64))
        for row, k in enumerate(fast):
            out[k] = np.random.Generator(np.random.PCG64(PrecomputedSeedSequence(seeds[k], words[row].copy())))
    for k, s in enumerate(seeds):
        if out[k] is None:
            out[k] = seeding.np_random(s)[0]  # other ints, and Gymnasium's errors for bad seeds
    return out
