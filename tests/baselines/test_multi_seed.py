"""The multi-seed aggregates are rliable's, computed on the numbers given (checked against the
definitions on small cases), and a record renders into its table."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rliable")

from baselines.multi_seed import aggregate  # noqa: E402


def test_iqm_mean_and_probability_of_improvement_follow_their_definitions():
    success = [0.9, 0.95, 0.5, 0.99, 0.8, 0.7, 0.85, 0.6]
    per_seed = [{"success": s, "r50": 0.3 + 0.01 * i} for i, s in enumerate(success)]
    agg = aggregate(per_seed, {"success": 0.75, "r50": 0.118})
    ordered = np.sort(success)
    assert agg["success"]["iqm"] == pytest.approx(ordered[2:6].mean())  # the middle half of 8 runs
    assert agg["success"]["mean"] == pytest.approx(np.mean(success))
    lo, hi = agg["success"]["iqm_ci"]
    assert lo < agg["success"]["iqm"] < hi
    # P(X > Y) against one baseline run: the share of seeds above it, ties counting one half
    assert agg["success"]["probability_of_improvement"] == pytest.approx(np.mean(np.array(success) > 0.75))
    assert agg["r50"]["probability_of_improvement"] == 1.0


def test_a_seed_without_r50_counts_as_zero_not_as_missing():
    per_seed = [{"success": 0.1, "r50": None}, {"success": 0.9, "r50": 0.3}, {"success": 0.8, "r50": 0.2}]
    agg = aggregate(per_seed, {"success": 0.3, "r50": 0.118})
    assert agg["r50"]["mean"] == pytest.approx(0.5 / 3)


def test_a_runs_wall_sums_its_stages_logs_through_nested_recipes(tmp_path):
    """ppo_m3's run: the PPO stage (inside the nested recipe ppo_m3_ppo) from its TensorBoard
    events, the distillation from its iterations' times; a run kept without its logs has none."""
    pytest.importorskip("tensorboard")
    import time

    from torch.utils.tensorboard import SummaryWriter

    from baselines.atomic import append_jsonl
    from baselines.multi_seed import recipe_wall_s

    assert recipe_wall_s("ppo_m3", str(tmp_path)) is None  # the model and card only
    writer = SummaryWriter(str(tmp_path / "student" / "train" / "tb" / "PPO_1"))
    start = time.time()
    writer.add_scalar("rollout/ep_rew_mean", 0.0, 0, walltime=start + 1.0)
    writer.add_scalar("rollout/ep_rew_mean", 1.0, 1, walltime=start + 301.0)
    writer.close()
    assert recipe_wall_s("ppo_m3", str(tmp_path)) is None  # the distillation's log is missing
    (tmp_path / "distill").mkdir()
    for collect, fit, select in ((100.0, 10.0, 5.0), (90.0, 20.0, 5.0)):
        append_jsonl(tmp_path / "distill" / "log.jsonl", {"collect_s": collect, "fit_s": fit, "select_s": select})
    assert recipe_wall_s("ppo_m3", str(tmp_path)) == pytest.approx(301.0 + 230.0, abs=1.0)


def test_a_run_that_fills_the_cores_trains_alone():
    """ppo_distilled's distillation uses two workers and two fit threads, ppo_m3's (inside no
    nested recipe) two workers; PPO and evolution one process."""
    from baselines.multi_seed import cores_per_run, trainings_side_by_side

    assert [cores_per_run(r) for r in ("ppo_case1", "es_scratch", "ppo_m3", "ppo_distilled")] == [1, 1, 2, 2]
    assert trainings_side_by_side("ppo_case1", 2) == 2
    assert trainings_side_by_side("ppo_distilled", 2) == 1
    assert trainings_side_by_side("ppo_distilled", 1) == 1  # never none
    assert trainings_side_by_side("ppo_distilled", 4) == 2
