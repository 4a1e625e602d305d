"""The soak tool's checks can fail: a short share of each adversary runs clean with one leader, and
the three-leader chasers that trap a follower end in integration_failed, which the tool counts."""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tools"))

from soak import LEADERS, Config, run_share  # noqa: E402


def test_one_leader_under_every_adversary_runs_clean():
    for kind in LEADERS:
        run = run_share(Config(1, 6, 10.0), kind, steps=3 * 256, seed=0)
        assert run["lane_steps"] == 3 * 256
        assert (run["integration_failed"], run["non_finite"], run["outside_space"]) == (0, 0, 0), kind


def test_three_leaders_diving_at_their_nearest_follower_are_counted_as_integration_failures():
    run = run_share(Config(3, 6, 10.0), "dive", steps=4 * 256, seed=0, max_substeps=2_000)
    assert run["integration_failed"] > 0
    assert run["non_finite"] == 0


def test_a_non_finite_state_is_counted_and_fails_the_run(monkeypatch):
    import soak

    from confine_env.core.episodes import EpisodeBatch

    step = EpisodeBatch.step

    def poisoned(self, actions):
        out = step(self, actions)
        out.infos["followers"][0, 0, 0] = float("nan")
        return out

    monkeypatch.setattr(EpisodeBatch, "step", poisoned)
    run = run_share(Config(1, 6, 10.0), "random", steps=2 * 256, seed=0)
    assert run["non_finite"] == 2  # one per step
    monkeypatch.setattr(soak, "CONFIGS", (Config(1, 6, 10.0),))
    assert soak.main(["--steps", "1280", "--leaders", "random"]) == 1
