"""The fault-injection harness (tools/fault_injection.py): its comparison sees every difference,
its verdict fails what it must, and (slow) one command killed and resumed ends as it would have."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tools"))

import fault_injection as fi  # noqa: E402


def test_differences_sees_a_flipped_bit_a_missing_file_and_a_changed_row():
    a = {"model.zip": {"w": np.array([1.0, 2.0])}, "table.md": "| a |", "rows": [1, 2]}
    assert fi.differences(a, {k: v for k, v in a.items()}) == []
    flipped = np.array([1.0, 2.0])
    flipped.view(np.uint64)[1] ^= 1  # one ulp: equal to print, not to the bit
    assert fi.differences(a, {**a, "model.zip": {"w": flipped}}) == ["model.zip/w"]
    assert fi.differences(a, {"table.md": "| a |", "rows": [1, 2]}) == ["model.zip (only in one)"]
    assert fi.differences(a, {**a, "rows": [1, 3]}) == ["rows"]
    assert fi.differences(a, {**a, "model.zip": {"w": np.array([1.0, 2.0, 3.0])}}) == ["model.zip/w"]


def _report(**attempt):
    base = {"kill_moments_s": [1.0], "complete_at_kill": [0], "starts": 2, "failed_starts": [], "differences": [],
            "lost_or_altered": [], "leftover_temporary_files": 0}
    return {"kills": 1, "attempts": [{**base, **attempt}]}


def test_the_verdict_fails_differences_lost_work_failed_starts_and_too_few_kills():
    assert fi.verdict("distill", _report(), kills=1) == []
    assert fi.verdict("distill", _report(), kills=2) != []
    assert fi.verdict("distill", _report(differences=["student.zip/w"]), kills=1) != []
    assert fi.verdict("suite", _report(lost_or_altered=["row 0"]), kills=1) != []
    assert fi.verdict("roa", _report(failed_starts=["Traceback"]), kills=1) != []
    # a resumed training's model must equal the uninterrupted run's, as an unkilled one must
    assert fi.verdict("train", _report(differences=["model.zip/w"]), kills=1) != []
    assert fi.verdict("train", _report(differences=["model.zip/w"], kill_moments_s=[]), kills=0) != []
    assert fi.verdict("train", _report(lost_or_altered=["model_1024_steps.zip/w"]), kills=1) != []


@pytest.mark.slow
@pytest.mark.parametrize("command", ["train", "distill", "suite"])
def test_a_killed_and_resumed_command_ends_with_the_uninterrupted_outputs(tmp_path, command):
    report = fi.inject(command, str(tmp_path), kills=2, rng=np.random.default_rng(0))
    assert report["kills"] == 2
    assert fi.verdict(command, report, kills=2) == []
