"""The generalisation suite: its variants, its rows against run_episodes, not-applicable policies,
resuming from the recorded pairs, and the CLI entry."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines import generalization
from baselines.generalization import SUITE, run_suite
from confine_env.core.scenarios import make_scenario


def test_the_suite_covers_the_variants_the_issue_lists():
    by = {v.name: make_scenario("case1", **v.overrides) for v in SUITE}
    case1 = by["case1"]
    assert by["speed_x2"].T == case1.T / 2 and by["speed_x4"].T == case1.T / 4
    assert type(by["line"].trajectory).__name__ == "Line" and type(by["spline"].trajectory).__name__ == "Waypoints"
    assert {by["A_x0.5"].physics.A, by["A_x2"].physics.A} == {0.5, 2.0}
    assert {by["k_x0.5"].physics.k, by["k_x2"].physics.k} == {0.025, 0.1}
    assert {by["alpha_8"].physics.alpha, by["alpha_12"].physics.alpha} == {8.0, 12.0}
    assert [by[n].n_followers for n in ("N1", "N5", "N10")] == [1, 5, 10]
    assert by["ball_0.2"].init_radius > case1.init_radius and by["N10_r0.1"].init_radius == 0.1
    for sc in by.values():  # every target starts where Case 1's does, so the open loop starts alike
        np.testing.assert_allclose(sc.trajectory.position(np.zeros(1))[:, 0], [2.0, 0.0], atol=1e-12)


def test_a_row_is_run_episodes_on_the_variant_and_a_rerun_resumes(tmp_path, monkeypatch):
    from baselines.evaluate import run_episodes

    rows = run_suite([], episodes=3, seed=10_000, out=str(tmp_path), variants=["N1"], progress=False)
    per, _, _ = run_episodes("open_loop:cw", {"n_followers": 1}, 3, 10_000)
    assert rows[0].success_rate == pytest.approx(per["success"].mean())
    recorded = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert recorded == [{"variant": "N1", "policy": "open_loop:cw", "episodes": 3,
                         "success_rate": rows[0].success_rate, "success_ci_low": rows[0].success_ci_low,
                         "success_ci_high": rows[0].success_ci_high, "seed": 10_000, "digest": None}]
    real_run_one = generalization._run_one
    monkeypatch.setattr(generalization, "_run_one", lambda *a: pytest.fail("a recorded pair was run again"))
    again = run_suite([], episodes=3, seed=10_000, out=str(tmp_path), variants=["N1"], progress=False)
    assert again == rows
    played = []
    monkeypatch.setattr(generalization, "_run_one", lambda *a: played.append(a[3]) or real_run_one(*a))
    other = run_suite([], episodes=3, seed=20_000, out=str(tmp_path), variants=["N1"], progress=False)
    assert played == [20_000] and other[0].seed == 20_000  # other episodes: played, not the recorded row
    assert "| N1: one follower | " in (tmp_path / "table.md").read_text() and (tmp_path / "suite.png").exists()
    with pytest.raises(ValueError, match="unknown suite variants"):
        run_suite([], variants=["N7"], out=str(tmp_path))


def test_a_model_that_cannot_read_a_variant_is_not_applicable(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from confine_env.wrappers.sb3 import ConfineSB3VecEnv

    model = PPO("MlpPolicy", ConfineSB3VecEnv(2), n_steps=8, batch_size=16, device="cpu", seed=0)
    path = str(tmp_path / "plain.zip")
    model.save(path)
    (row,) = [r for r in run_suite([path], episodes=2, out=str(tmp_path / "out"), variants=["N5"], progress=False)
              if r.policy == path]
    assert row.success_rate is None and row.episodes == 0
    assert "| n/a |" in (tmp_path / "out" / "table.md").read_text()


def test_a_model_trained_again_at_the_same_path_is_played_again(tmp_path, monkeypatch):
    """A recorded pair is keyed on the model's bytes and its card's, not on its path alone."""
    path, card = tmp_path / "m.zip", tmp_path / "m.config.yml"
    path.write_bytes(b"first")
    digest = generalization.policy_digest(str(path))
    assert generalization.policy_digest(f"plan:{path}") == digest
    assert generalization.policy_digest("open_loop:cw") is None
    card.write_text("env_kwargs: {}\n")
    with_card = generalization.policy_digest(str(path))
    path.write_bytes(b"second")
    assert len({digest, with_card, generalization.policy_digest(str(path))}) == 3
    played = []

    def fake_run_one(variant, spec, episodes, seed):
        played.append(spec)
        return generalization.SuiteRow(variant.name, spec, episodes, 1.0, 0.5, 1.0, seed,
                                       generalization.policy_digest(spec))

    monkeypatch.setattr(generalization, "_run_one", fake_run_one)
    run_suite([str(path)], episodes=2, out=str(tmp_path / "out"), variants=["N1"], progress=False)
    run_suite([str(path)], episodes=2, out=str(tmp_path / "out"), variants=["N1"], progress=False)
    assert played == ["open_loop:cw", str(path)]  # the second run found both pairs
    path.write_bytes(b"third")
    run_suite([str(path)], episodes=2, out=str(tmp_path / "out"), variants=["N1"], progress=False)
    assert played == ["open_loop:cw", str(path), str(path)]  # the changed model only


def test_the_suite_writes_a_record_that_renders_its_table(tmp_path):
    """``confine evaluate --suite --record``: the record holds every row and renders the suite's
    own table, with the episodes and the command."""
    import sys
    from pathlib import Path

    from baselines.evaluate import main

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
    import render_records

    record = tmp_path / "suite_generalization.json"
    argv = ["--suite", "generalization", "--variant", "N1", "--episodes", "2", "--out", str(tmp_path / "out"),
            "--record", str(record), "open_loop:ccw"]
    assert main(argv) == 0
    written = json.loads(record.read_text())
    assert written["command"] == "confine evaluate " + " ".join(argv)
    rows = [generalization.SuiteRow(**r) for r in written["rows"]]
    assert [(r.policy, r.seed) for r in rows] == [("open_loop:cw", 10_000), ("open_loop:ccw", 10_000)]
    table = render_records.render_suite(written)
    assert table.startswith(generalization.format_suite_table(rows) + "\n\n2 episodes per variant and policy")
    assert "(env seeds 10000..10001)" in table and "Recorded by `confine evaluate --suite" in table
