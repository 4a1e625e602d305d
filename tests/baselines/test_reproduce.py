"""`confine reproduce` (baselines/reproduce.py) reads R from the scenario, never a constant."""

from __future__ import annotations

import pytest

from baselines.reproduce import format_pheeno_table, reproduce_pheeno, simulate


def test_summary_judges_confinement_by_the_scenarios_R():
    """Case 1 scaled to R = 0.5 (A = R^(2 alpha), speed bound 15 R): the followers stay within
    0.5 and the leader keeps 0.5 away, so it is confined; a test against 1.0 would say no."""
    ro = simulate("case1", -1, seed=0, init_radius=0.0, R=0.5, A=0.5**20, leader_max_speed=8.0, horizon=20.0)
    summary = ro.summary()
    assert ro.R == 0.5 and ro.termination is None
    assert summary["min_leader_target_distance"] == pytest.approx(0.5, rel=1e-6)
    assert summary["max_follower_target_distance"] < 0.5
    assert summary["confined"]


def test_reproduce_pheeno_judges_confinement_by_the_scenarios_R(tmp_path):
    """With R_L = 60 cm the robot deviates more than 38 cm (the default R_L) but stays within 60."""
    holo, robot = reproduce_pheeno(out=str(tmp_path), R=60.0, leader_max_speed=300.0)
    assert holo["R_cm"] == robot["R_cm"] == 60.0
    assert 38.0 < robot["max_deviation_cm"] < 60.0
    assert holo["confined"] and robot["confined"]
    assert "within 60 cm" in format_pheeno_table([holo, robot])
