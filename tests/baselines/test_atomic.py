"""Files that long runs write appear whole or not at all: a write killed midway leaves the previous
file, leftovers are invisible to the readers, and a torn log line is dropped, not fatal."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from baselines.atomic import append_jsonl, read_jsonl, temporary_name, write_text_atomically, written_atomically

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_the_temporary_name_keeps_the_extension_that_sb3_and_numpy_would_add():
    assert temporary_name("/r/checkpoints/model_200_steps.zip").name == "model_200_steps.tmp.zip"
    assert temporary_name("data_3.npz").name == "data_3.tmp.npz"


def test_a_write_that_raises_leaves_the_old_file_and_no_leftover(tmp_path):
    path = tmp_path / "results.json"
    write_text_atomically(path, "old")
    with pytest.raises(RuntimeError), written_atomically(path) as tmp:
        with open(tmp, "w") as f:
            f.write("half of the ne")
        raise RuntimeError("killed")
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["results.json"]


def test_a_write_killed_midway_leaves_the_old_file(tmp_path):
    path = tmp_path / "model.zip"
    write_text_atomically(path, "old")
    writer = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {ROOT!r})
        from baselines.atomic import written_atomically
        with written_atomically({str(path)!r}) as tmp, open(tmp, "w") as f:
            f.write("new, "); f.flush(); print("writing", flush=True); time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", writer], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert path.read_text() == "old"
    assert (tmp_path / "model.tmp.zip").read_text() == "new, "  # the leftover, under a name no reader looks for


def test_resume_ignores_a_leftover_checkpoint(tmp_path):
    from baselines.train import _last_checkpoint

    checkpoints = tmp_path / "checkpoints"
    checkpoints.mkdir()
    (checkpoints / "model_400_steps.tmp.zip").write_bytes(b"half a zip")
    assert _last_checkpoint(str(tmp_path)) is None


def test_a_torn_last_log_line_is_dropped_and_cut_before_the_next_append(tmp_path):
    log = tmp_path / "log.jsonl"
    append_jsonl(log, {"iteration": 0})
    with open(log, "a") as f:
        f.write('{"iteration": 1, "loss"')  # a kill in the middle of the line
    assert read_jsonl(log) == [{"iteration": 0}]
    append_jsonl(log, {"iteration": 1})
    assert read_jsonl(log) == [{"iteration": 0}, {"iteration": 1}]
    assert log.read_text() == '{"iteration": 0}\n{"iteration": 1}\n'


def test_a_bad_line_inside_the_log_is_an_error(tmp_path):
    log = tmp_path / "log.jsonl"
    log.write_text('{"a": 1}\nnot json\n{"a": 2}\n')
    with pytest.raises(ValueError):
        read_jsonl(log)


def test_a_selection_cut_short_is_dropped_and_a_complete_one_is_finished(tmp_path):
    import json

    from baselines.train import selection_record

    best = tmp_path / "best"
    (best / "pending").mkdir(parents=True)
    (best / "best_model.zip").write_text("old model")
    (best / "selection.json").write_text(json.dumps({"steps": 100, "mean_reward": 1.0}))
    (best / "pending" / "best_model.zip").write_text("new model")  # killed before its record
    assert selection_record(str(tmp_path)) == {"steps": 100, "mean_reward": 1.0}
    assert (best / "best_model.zip").read_text() == "old model" and not (best / "pending").exists()

    (best / "pending").mkdir()
    (best / "pending" / "best_model.zip").write_text("new model")
    (best / "pending" / "selection.json").write_text(json.dumps({"steps": 200, "mean_reward": 2.0}))
    assert selection_record(str(tmp_path)) == {"steps": 200, "mean_reward": 2.0}  # killed after it: finished
    assert (best / "best_model.zip").read_text() == "new model" and not (best / "pending").exists()
