"""Minari (the released 0.5) records the paper's open-loop leader on Confine-v0 without a warning and
loads the dataset back: docs/examples/clients/minari_collect.py."""

from __future__ import annotations

import runpy
import warnings
from pathlib import Path

import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "clients" / "minari_collect.py"
pytest.importorskip("minari")


def test_three_open_loop_episodes_round_trip_through_a_dataset(tmp_path, monkeypatch):
    import gymnasium as gym

    from agents import OpenLoopLeader

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dataset = runpy.run_path(str(EXAMPLE))["main"]()
    # Minari 0.5.4's DataCollector drops its TemporaryDirectory objects without cleanup(), which Python
    # reports as a ResourceWarning when they are collected; anything else (an action outside the action
    # space, missing metadata) is a failure
    assert [str(w.message) for w in caught if w.category is not ResourceWarning] == []
    assert (tmp_path / "confine" / "case1-open-loop-cw-v0").is_dir()
    assert dataset.total_episodes == 3 and dataset.total_steps == 3 * 25
    assert dataset.spec.action_space == gym.make("confine_env/Confine-v0").action_space  # float64
    leader = OpenLoopLeader.from_env(dataset.recover_environment(), direction=-1)
    for episode in dataset.iterate_episodes():
        np.testing.assert_array_equal(episode.actions, leader.actions_at(np.arange(25)))  # stored exactly
        assert episode.observations.shape == (26, 18) and episode.truncations[-1] and not episode.terminations.any()
        assert episode.rewards.sum() == 25.0  # every follower confined at every step
    assert dataset.recover_environment().spec.max_episode_steps == 25
