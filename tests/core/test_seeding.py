"""Bulk seeding against numpy's SeedSequence and Gymnasium's np_random: the same words, the same streams."""

import pickle

import numpy as np
import pytest
from gymnasium import error
from gymnasium.utils import seeding

from confine_env.core.seeding import PrecomputedSeedSequence, seed_words, seeded_generators

EDGE_SEEDS = [0, 1, 2, 7, 2**31, 2**32 - 1, 2**32, 2**32 + 1, 2**63, 2**64 - 1]


def test_seed_words_equal_numpys_seed_sequence():
    drawn = [int(s) for s in np.random.default_rng(3).integers(0, 2**64, 2000, dtype=np.uint64)]
    small = [int(s) for s in np.random.default_rng(4).integers(0, 2**32, 2000, dtype=np.uint64)]
    seeds = EDGE_SEEDS + list(range(1000)) + drawn + small
    reference = np.array([np.random.SeedSequence(s).generate_state(4, np.uint64) for s in seeds])
    np.testing.assert_array_equal(seed_words(np.array(seeds, dtype=np.uint64)), reference)


MANY = EDGE_SEEDS + list(range(100, 110))  # past the size where the bulk path starts


@pytest.mark.parametrize("seeds, bulk", [(MANY, MANY), (MANY + [2**64, 2**100 + 3, True], MANY),
                                         (EDGE_SEEDS[:5], [])])
def test_generators_draw_what_gymnasiums_draw(seeds, bulk):
    """Bulk-path seeds, the ones that go to Gymnasium (2**64 and up, a bool) in the same call, and a
    batch too small for the bulk path."""
    rngs = seeded_generators(seeds)
    assert [s for s, rng in zip(seeds, rngs) if isinstance(rng.bit_generator.seed_seq, PrecomputedSeedSequence)
            and rng.bit_generator.seed_seq.entropy == s] == bulk
    for seed, rng in zip(seeds, rngs):
        reference = seeding.np_random(seed)[0]
        np.testing.assert_array_equal(rng.random(7), reference.random(7))
        np.testing.assert_array_equal(rng.normal(size=(3, 4)), reference.normal(size=(3, 4)))
        assert rng.integers(0, 10**9) == reference.integers(0, 10**9)
        assert rng.bit_generator.state == reference.bit_generator.state


@pytest.mark.parametrize("bad", [-1, 1.5, np.int64(3), "7"])
def test_bad_seeds_get_gymnasiums_errors(bad):
    with pytest.raises(error.Error, match="Seed must be"):
        seeding.np_random(bad)
    with pytest.raises(error.Error, match="Seed must be"):
        seeded_generators([0, bad])


def test_the_stand_in_behaves_as_the_seed_sequence_it_replaces():
    stand_in = PrecomputedSeedSequence(12345, seed_words(np.array([12345], dtype=np.uint64))[0])
    real = np.random.SeedSequence(12345)
    np.testing.assert_array_equal(stand_in.generate_state(4, np.uint64), real.generate_state(4, np.uint64))
    np.testing.assert_array_equal(stand_in.generate_state(8), real.generate_state(8))
    for mine, theirs in zip(stand_in.spawn(3), real.spawn(3)):
        np.testing.assert_array_equal(mine.generate_state(4), theirs.generate_state(4))
    rng = seeded_generators(list(range(99, 99 + 16)))[0]
    child, reference_child = rng.spawn(1)[0], seeding.np_random(99)[0].spawn(1)[0]
    np.testing.assert_array_equal(child.random(5), reference_child.random(5))


def test_a_pickled_generator_continues_its_stream():
    rng = seeded_generators(list(range(2024, 2024 + 16)))[0]
    rng.random(3)
    copy = pickle.loads(pickle.dumps(rng))
    assert isinstance(copy.bit_generator.seed_seq, PrecomputedSeedSequence)
    np.testing.assert_array_equal(copy.random(5), rng.random(5))
    np.testing.assert_array_equal(copy.spawn(1)[0].random(3), seeding.np_random(2024)[0].spawn(1)[0].random(3))


def test_a_bad_seed_in_a_list_reseeds_no_lane():
    """The seeds are all checked before any lane's generator is replaced."""
    from confine_env.envs.vector import ConfineVectorEnv

    failed, clean = ConfineVectorEnv(num_envs=3), ConfineVectorEnv(num_envs=3)
    failed.reset(seed=0)
    clean.reset(seed=0)
    with pytest.raises(error.Error, match="Seed must be"):
        failed.reset(seed=[5, 6, -1])
    np.testing.assert_array_equal(failed.reset()[0], clean.reset()[0])
