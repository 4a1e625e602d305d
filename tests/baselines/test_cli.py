"""The ``confine`` command line (baselines/cli.py): each subcommand reaches its library function
with the arguments given, and prints and writes what that function returns."""

from __future__ import annotations

import json

import numpy as np
import pytest

yaml = pytest.importorskip("yaml")  # the train extra; the core-only CI stage has no yaml

from baselines.cli import main  # noqa: E402


def test_evaluate_prints_and_writes_the_library_result(tmp_path, capsys):
    from baselines.evaluate import evaluate, format_table

    out = tmp_path / "eval"
    assert main(["evaluate", "open_loop:cw", "zero", "--episodes", "3", "--horizon", "1.0", "--seed", "5",
                 "--init-radius", "0.3", "--out", str(out), "--no-gif"]) == 0
    want = evaluate(["open_loop:cw", "zero"], episodes=3, seed=5, init_radius=0.3, out=None, horizon=1.0)
    printed = capsys.readouterr().out
    assert format_table(want) in printed and "env seeds 5..7" in printed
    saved = json.loads((out / "results.json").read_text())
    assert (saved["episodes"], saved["seed"], saved["init_radius"]) == (3, 5, 0.3)
    assert [r["policy"] for r in saved["results"]] == ["open_loop:cw", "zero"]
    for got, row in zip(saved["results"], want):
        assert got["mean_return"] == row.mean_return and got["success_rate"] == row.success_rate
        assert got["mean_tracking_error"] == row.mean_tracking_error
    assert not (out / "episode.gif").exists() and (out / "episodes.png").exists()


def test_evaluate_with_several_leaders(tmp_path, capsys):
    pytest.importorskip("pettingzoo")
    from baselines.evaluate import evaluate, format_table

    assert main(["evaluate", "--n-leaders", "2", "--episodes", "2", "--horizon", "1.0", "--out", str(tmp_path)]) == 0
    want = evaluate(["open_loop:cw"], episodes=2, out=None, horizon=1.0, n_leaders=2)
    assert format_table(want) in capsys.readouterr().out  # the default policy for M > 1 is the phased open loop


def test_train_records_the_command_and_overrides_then_the_model_evaluates(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    run = tmp_path / "run"
    argv = ["train", "--timesteps", "512", "--n-envs", "8", "--run-dir", str(run), "--no-progress",
            "--eval-episodes", "1", "--checkpoint-every", "256", "--hyperparams", "n_steps=64", "batch_size=256",
            "n_epochs=1", "--env-kwargs", "horizon=1.0"]
    assert main(argv) == 0
    assert f"run folder: {run}" in capsys.readouterr().out
    assert (run / "command.txt").read_text() == "confine " + " ".join(argv) + "\n"
    config = yaml.safe_load((run / "config.yml").read_text())
    hp = config["hyperparams"]
    assert (config["algo"], config["seed"], hp["n_timesteps"], hp["n_envs"], hp["n_steps"]) == ("ppo", 0, 512, 8, 64)
    assert hp["env_kwargs"]["horizon"] == 1.0 and hp["env_kwargs"]["residual"] == -1  # recipe's options kept
    assert main(["evaluate", str(run / "model.zip"), "--episodes", "2", "--horizon", "1.0", "--out",
                 str(tmp_path / "eval"), "--no-gif"]) == 0
    saved = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert saved["results"][0]["policy"] == "model.zip" and np.isfinite(saved["results"][0]["mean_return"])


def test_reproduce_pheeno_prints_the_table_and_the_verdicts(tmp_path, capsys):
    from baselines.reproduce import format_pheeno_table

    assert main(["reproduce", "--experiment", "pheeno", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "pheeno.json").read_text())
    printed = capsys.readouterr().out
    assert format_pheeno_table(rows) in printed
    assert "robot confined: yes" in printed and "deviates farther than the holonomic follower: yes" in printed


def test_bench_passes_its_options_to_the_benchmark(monkeypatch, tmp_path):
    import benchmarks.throughput as throughput

    seen = []
    monkeypatch.setattr(throughput, "main", lambda argv: seen.append(argv) or 0)
    path = str(tmp_path / "t.json")
    assert main(["bench", "--quick", "--out-json", path]) == 0
    assert main(["bench", "--out-json", path]) == 0
    assert seen == [["--quick", "--out", path], ["--out", path]]


def test_unknown_subcommand_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as err:
        main(["fly"])
    assert err.value.code == 2 and "invalid choice" in capsys.readouterr().err
