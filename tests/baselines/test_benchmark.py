"""``confine benchmark``: a scorecard row is the same numbers as the evaluation and the region of
attraction computed on their own, a policy object scores as its spec does, and each spec plays
the tasks it can act in."""

from __future__ import annotations

import json
import os

import pytest

from baselines.benchmark import TASKS, Protocol, format_scorecard, main, score, score_policy, tasks_for

MODELS = os.path.join(os.path.dirname(__file__), "..", "..", "baselines", "models")
TINY = Protocol(episodes=4, roa_samples=16, radii=(0.1, 0.3))


def test_a_score_is_the_evaluation_and_the_sweep_computed_on_their_own():
    from agents import OpenLoopLeader
    from baselines.evaluate import evaluate
    from confine_env.analysis.roa import r50, sweep
    from confine_env.core.scenarios import make_scenario

    scored = score("open_loop:cw", 1, TINY)
    (row,) = evaluate(["open_loop:cw"], episodes=TINY.episodes, seed=TINY.episode_seed, out=None, gif=False)
    scenario = make_scenario("case1")
    fractions = [r.fraction for r in sweep(scenario, OpenLoopLeader(scenario, direction=-1), TINY.radii,
                                           TINY.roa_samples, TINY.roa_seed)]
    assert scored["success"] == row.success_rate
    assert scored["success_ci"] == [row.success_ci_low, row.success_ci_high]
    assert scored["roa_fractions"] == fractions
    assert scored["r50"] == r50(TINY.radii, fractions)


def test_a_policy_object_scores_as_its_spec_does():
    from agents import OpenLoopLeader
    from confine_env.core.scenarios import make_scenario

    scenario = make_scenario("case1", n_leaders=1)
    by_object = score_policy(OpenLoopLeader(scenario, direction=-1), scenario, TINY)
    assert by_object == {k: v for k, v in score("open_loop:cw", 1, TINY).items() if k != "spec"}


def test_each_spec_plays_the_tasks_it_can_act_in():
    assert tasks_for("open_loop:cw") == list(TASKS)
    assert [t.name for t in tasks_for(os.path.join(MODELS, "ppo_case1.zip"))] == ["case1", "case2"]
    assert [t.name for t in tasks_for(os.path.join(MODELS, "ppo_m3.zip"))] == ["case1_m3"]
    assert [t.name for t in tasks_for("plan:" + os.path.join(MODELS, "ppo_m2.zip"))] == ["case1_m2"]
    assert tasks_for("plan:open_loop") == list(TASKS)


def test_the_command_prints_the_scorecard_and_writes_its_record(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    record = tmp_path / "leaderboard.json"
    assert main(["--quick", "zero", "--record", str(record)]) == 0
    out = capsys.readouterr().out
    written = json.loads(record.read_text())
    assert written["command"] == f"confine benchmark --quick zero --record {record}"
    assert written["commit"] is None or len(written["commit"]) == 40
    assert [row["label"] for row in written["rows"]] == ["zero"]
    assert set(written["rows"][0]["tasks"]) == {t.name for t in TASKS}
    assert format_scorecard(written["rows"]) in out
    assert written["rows"][0]["tasks"]["case1"]["success"] == 0.0  # a leader that stands still confines nothing
    assert "r50" not in written["rows"][0]["tasks"]["case2"]  # Case 2 is scored on success alone


def test_the_recorded_leaderboard_was_run_on_todays_protocol_and_tasks():
    from dataclasses import asdict

    from baselines.benchmark import PROTOCOL

    path = os.path.join(os.path.dirname(__file__), "..", "..", "results", "records", "leaderboard.json")
    if not os.path.exists(path):
        pytest.skip("no leaderboard record yet")
    with open(path) as f:
        record = json.load(f)
    assert record["protocol"] == {**asdict(PROTOCOL), "radii": list(PROTOCOL.radii)}
    assert record["tasks"] == [asdict(t) for t in TASKS]


def test_an_update_replaces_or_adds_only_its_rows_and_says_which_run_gave_them(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from tools.render_records import render_leaderboard

    record = tmp_path / "leaderboard.json"
    assert main(["--quick", "zero", "random:1", "--record", str(record)]) == 0
    before = json.loads(record.read_text())
    assert main(["--quick", "random:1", "open_loop:cw", "--record", str(record), "--update"]) == 0
    after = json.loads(record.read_text())
    assert [row["spec"] for row in after["rows"]] == ["zero", "random:1", "open_loop:cw"]
    assert after["rows"][0] == before["rows"][0] and after["command"] == before["command"]
    assert after["updates"][0]["specs"] == ["random:1", "open_loop:cw"]
    assert "The `random:1`, `open_loop:cw` row: recorded by `confine benchmark --quick random:1" in \
        render_leaderboard(after, "scorecard")
    assert main(["--quick", "open_loop:cw", "--record", str(record), "--update"]) == 0  # scored again: its new run
    again = json.loads(record.read_text())
    assert [u["specs"] for u in again["updates"]] == [["random:1"], ["open_loop:cw"]]
    with pytest.raises(ValueError, match="another protocol"):  # the full protocol's rows cannot join quick ones
        main(["zero", "--record", str(record), "--update"])
    with pytest.raises(SystemExit):
        main(["--quick", "--record", str(record), "--update"])  # no specs


def test_an_update_finds_a_model_row_by_its_file_whatever_the_path_says(tmp_path, monkeypatch):
    from baselines.benchmark import _same_spec

    model = tmp_path / "m.zip"
    model.write_bytes(b"")
    monkeypatch.chdir(tmp_path)
    assert _same_spec(str(model)) == _same_spec("m.zip") == _same_spec(f"../{tmp_path.name}/m.zip")
    assert _same_spec("open_loop:cw") == "open_loop:cw"
