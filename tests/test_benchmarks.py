"""The benchmark scripts run and report positive times (they are run by hand; this keeps them
from breaking unnoticed)."""

from __future__ import annotations

from benchmarks.kernel_split import split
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
