"""The benchmark scripts run and report positive times (they are run by hand; this keeps them
from breaking unnoticed)."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.kernel_split import split
from benchmarks.peak import _chain_loop, arithmetic_rate
from benchmarks.throughput import bench_reset


def test_kernel_split_reports_each_layer():
    r = split(1, num_envs=64, steps=60, repeats=1)
    assert r["n_followers"] == 1 and r["num_envs"] == 64
    assert 0 < r["register_step_ns"] and 0 < r["kernel_ns"] and 0 < r["env_step_ns"]


def test_bench_reset_reports_both_kinds_of_reset():
    r = bench_reset(8, 2)
    for kind in ("seeded", "unseeded"):
        lo, hi = r[f"{kind}_us_per_lane_range"]
        assert 0 < lo <= r[f"{kind}_us_per_lane"] <= hi


def test_the_peak_loops_compute_their_recurrence_fused_or_not():
    """The yardstick loops compute the recurrence they count: the same sums as numpy's."""
    m, c = 0.999, 1e-3
    for fused in (False, True):
        loop = _chain_loop(8, 4, fused)
        x = 1.0 + 1e-3 * (np.arange(8)[:, None] + np.arange(64)[None, :])
        for _ in range(3 * 4):
            x = x * m + c
        assert loop(3, m, c) == pytest.approx(x.sum(), rel=1e-12)
    assert arithmetic_rate(False, repeats=1, seconds=0.001) > 0


def test_work_precision_measures_ours_against_the_reference():
    """A tiny workload: errors shrink with the tolerance and the reference restarts line up with
    the intervals (a misaligned restart would show errors of the size of one interval's motion)."""
    from benchmarks import work_precision as wp

    sizes = wp.Sizes(lanes=16, time_intervals=3, error_lanes=2, error_intervals=5)
    w = wp.make_workload("case1-random", sizes.lanes, 5)
    S, K = sizes.error_lanes, sizes.error_intervals
    ref = wp.reference(w, w.fol0[:, :, :S], w.pos[:K, :, :S], w.vel[:K, :, :S])
    loose = wp.measure(w, wp.ours("dopri5", 1e-6), ref, sizes)
    tight = wp.measure(w, wp.ours("dop853", 1e-10), ref, sizes)
    assert loose[0] > 0 and tight[0] > 0
    assert tight[1] < 1e-9 < loose[1] < 1e-4
    assert tight[2] < loose[2]


def test_the_peer_ratio_reads_our_time_at_the_peers_error():
    from benchmarks.work_precision import Row, fastest_peer_ratio

    rows = [Row("w", "ours a", 1e-8, 1.0, 1e-8, 0.0), Row("w", "ours a", 1e-10, 2.0, 1e-10, 0.0),
            Row("w", "ours slow", 1e-10, 5.0, 1e-10, 0.0),  # beaten in time and error: off the front
            Row("w", "peer p", 1e-9, 30.0, 1e-9, 0.0), Row("w", "peer q", 1e-12, 40.0, 1e-12, 0.0)]
    ratio, peer = fastest_peer_ratio(rows, "w")
    # our time at 1e-9, halfway (in log) between 1 us at 1e-8 and 2 us at 1e-10: sqrt(2)
    assert peer.solver == "peer p" and ratio == pytest.approx(30.0 / 2**0.5)


def test_bench_roa_times_each_method():
    from benchmarks.throughput import bench_roa

    r = bench_roa("dop853", 16)
    assert r["method"] == "dop853" and r["seconds"] > 0 and 0.0 <= r["fraction"] <= 1.0
