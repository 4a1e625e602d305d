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
