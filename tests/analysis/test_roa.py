"""Region-of-attraction estimator: statistics, determinism, batching and the CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from agents import OpenLoopLeader
from confine_env import make_scenario
from confine_env.analysis.roa import Execution, Progress, confinement_probability, r50
from confine_env.analysis.stats import wilson_interval


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(50, 100)
    assert math.isclose(lo, 0.4038, abs_tol=1e-4) and math.isclose(hi, 0.5962, abs_tol=1e-4)
    assert wilson_interval(0, 10)[0] < 1e-12 and wilson_interval(10, 10)[1] > 1 - 1e-12
    assert math.isclose(wilson_interval(0, 10)[1], 0.2775, abs_tol=1e-4)


def test_wilson_interval_holds_the_fraction_and_stays_in_0_1():
    for n in (1, 2, 10, 16, 100, 200, 1000):
        for k in range(n + 1):
            lo, hi = wilson_interval(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0, (k, n, lo, hi)
    assert wilson_interval(10, 10)[1] == 1.0 and wilson_interval(0, 200)[0] == 0.0


def test_r50_interpolates():
    assert math.isclose(r50([0.1, 0.2, 0.3], [1.0, 0.6, 0.2]), 0.225)
    assert r50([0.1, 0.2], [1.0, 0.9]) is None


def test_identical_draws_give_all_or_nothing():
    """At r = 0 every draw is the same state, so the fraction is exactly 0 or 1 (catches any
    dependence of one lane on another or on uninitialised memory)."""
    sc = make_scenario("case1", horizon=20.0)
    for direction in (1, -1):
        res = confinement_probability(sc, OpenLoopLeader(sc, direction=direction), 0.0, samples=150,
                                      execution=Execution(batch_size=64))
        assert res.fraction in (0.0, 1.0)


def test_matches_single_env_episodes():
    """The batched estimator and plain single-env episodes agree draw by draw."""
    import gymnasium as gym

    import confine_env  # noqa: F401

    sc = make_scenario("case1", horizon=30.0)
    leader = OpenLoopLeader(sc, direction=-1)
    res = confinement_probability(sc, leader, 0.15, samples=12, seed=4, execution=Execution(batch_size=5))
    env = gym.make("confine_env/Confine-v0", horizon=30.0).unwrapped
    rng = np.random.default_rng(4)
    wins = 0
    for _ in range(12):
        followers, leaders = env.engine.draw_initial_states([rng], {"init_radius": 0.15})
        _, info = env.reset(options={"followers": followers[0], "leader": leaders[0, 0]})
        for k in range(sc.max_steps):
            _, _, term, trunc, info = env.step(leader.action(k))
            if term or trunc:
                break
        wins += info["confined"] and not term
    assert res.successes == wins


def test_cli_json():
    out = subprocess.run([sys.executable, "-m", "baselines.cli", "roa", "--scenario", "case1", "--radius", "0.05",
                          "--radius", "0.3", "--samples", "16", "--seed", "0", "--direction", "-1", "--json",
                          "--no-progress"], capture_output=True, text=True, check=True)
    rows = [json.loads(line) for line in out.stdout.strip().splitlines()]
    assert [r["radius"] for r in rows] == [0.05, 0.3]
    sc = make_scenario("case1")
    leader = OpenLoopLeader(sc, direction=-1)
    results = [confinement_probability(sc, leader, r, samples=16, seed=0) for r in (0.05, 0.3)]
    for r, res in zip(rows, results):
        assert set(r) == {"radius", "samples", "fraction", "ci_low", "ci_high", "r50"}
        assert (r["samples"], r["fraction"]) == (16, res.fraction)
        assert (r["ci_low"], r["ci_high"]) == pytest.approx(wilson_interval(res.successes, 16))
        assert r["r50"] == r50([0.05, 0.3], [x.fraction for x in results])
    assert rows[0]["fraction"] > rows[1]["fraction"]  # the small ball is confined more often


def test_sweep_is_the_per_radius_estimates_and_its_progress_counts_add_up(tmp_path):
    """``sweep`` plays each radius on the same seed (common random numbers), so its rows are the
    single estimates; the progress callbacks count every control step of every batch, and every
    draw decided exactly once."""
    from confine_env.analysis.plots import plot_sweep
    from confine_env.analysis.roa import sweep

    sc = make_scenario("case1", horizon=3.0)
    leader = OpenLoopLeader(sc, direction=-1)
    rows = sweep(sc, leader, [0.05, 0.6], samples=10, seed=5, execution=Execution(batch_size=4), progress=True)
    single = [confinement_probability(sc, leader, r, samples=10, seed=5, execution=Execution(batch_size=4))
              for r in (0.05, 0.6)]
    assert rows == single and rows[0].fraction > rows[1].fraction
    steps, decided = [], []
    confinement_probability(sc, leader, 0.6, samples=10, seed=5, execution=Execution(batch_size=4),
                            progress=Progress(on_step=steps.append, on_decided=decided.append))
    assert sum(steps) == math.ceil(10 / 4) * sc.max_steps and sum(decided) == 10
    plot_sweep(rows, str(tmp_path / "roa.png"), title="case1", r50_value=0.3)
    assert (tmp_path / "roa.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_inputs():
    sc = make_scenario("case1")
    with pytest.raises(ValueError, match="samples"):
        confinement_probability(sc, OpenLoopLeader(sc), 0.1, samples=0)
    with pytest.raises(ValueError, match="radius"):
        confinement_probability(sc, OpenLoopLeader(sc), -0.1)


def test_chunks_with_a_draw_offset_play_the_single_run_draws():
    from baselines.ray_sweep import roa_chunk

    overrides = {"horizon": 20.0}
    sc = make_scenario("case1", **overrides)
    single = confinement_probability(sc, OpenLoopLeader(sc, direction=-1), 0.125, 12, 3)
    parts = [roa_chunk({"scenario": "case1", "overrides": overrides, "policy": "open_loop", "radius": 0.125,
                        "seed": 3, "offset": lo, "samples": 4, "defaults": {"direction": -1}}) for lo in (0, 4, 8)]
    assert sum(p["successes"] for p in parts) == single.successes
    assert 0 < single.successes < 12  # the draws differ in outcome, so a wrong offset would show
