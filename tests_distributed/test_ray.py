"""The Ray path (own venv, ``pip install -e ".[multiagent,distributed]"``): one RLlib iteration with
a checkpoint, and a 2-task sweep, both on a local Ray."""

from __future__ import annotations

import csv
import os

import pytest

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    yield
    ray.shutdown()


def _weights(algo) -> dict:
    import numpy as np

    state = algo.get_module("shared").get_state()
    return {k: np.array(v, dtype=float) for k, v in state.items() if np.asarray(v).dtype.kind == "f"}


@pytest.mark.filterwarnings("ignore:.*Overriding environment")  # each RLlib algorithm registers its env again
def test_rllib_one_iteration_and_a_checkpoint_that_restores_its_weights(tmp_path):
    import numpy as np

    from baselines.rllib_multi_leader import build_config, train

    kwargs = dict(n_leaders=2, policies="shared", env_kwargs={"horizon": 1.0}, train_batch_size=200,
                  minibatch_size=100, num_epochs=1)
    path = train(iterations=1, out=str(tmp_path / "a"), checkpoint_every=1, **kwargs)
    assert os.path.isdir(path) and os.listdir(path)
    first, second = build_config(**kwargs).build_algo(), build_config(**kwargs).build_algo()
    fresh = _weights(first)
    first.restore_from_path(path)
    second.restore_from_path(path)
    restored = _weights(first)
    assert restored and restored.keys() == fresh.keys()
    assert any(not np.array_equal(restored[k], fresh[k]) for k in restored)  # one PPO update moved the weights
    for k, v in _weights(second).items():  # and the checkpoint holds them: two restores agree
        np.testing.assert_array_equal(v, restored[k], err_msg=k)
    first.stop()
    second.stop()


def test_two_task_sweep_writes_both_rows(tmp_path):
    from baselines.ray_sweep import sweep

    out = str(tmp_path / "sweep.csv")
    grid = [{"scenario": "case1", "direction": -1, "omega": 10.0, "alpha": 10.0, "n_leaders": m, "radius": 0.05,
             "samples": 4, "seed": 0} for m in (1, 2)]
    rows = sweep(grid, out)
    assert len(rows) == 2
    with open(out) as f:
        written = list(csv.DictReader(f))
    assert sorted(int(r["n_leaders"]) for r in written) == [1, 2]
    assert sweep(grid, out, resume=True) == []  # finished rows are kept and skipped


def test_roa_over_ray_tasks_plays_the_single_run_draws():
    from baselines.ray_sweep import RoaPlay, distributed_roa
    from confine_env.analysis.roa import confinement_probability
    from confine_env.core.scenarios import make_scenario

    overrides = {"horizon": 20.0}
    ray_rows = distributed_roa(RoaPlay("case1", overrides, "open_loop", defaults={"direction": -1}), [0.125], 12, 3,
                               chunks=3, progress=False)
    single = confinement_probability(make_scenario("case1", **overrides), _open_loop(overrides), 0.125, 12, 3)
    assert ray_rows[0].successes == single.successes
    planned = distributed_roa(RoaPlay("case1", overrides, "plan:open_loop", planner={"candidates": 4}), [0.125], 4,
                              3, chunks=2, progress=False)
    assert planned[0].samples == 4 and 0 <= planned[0].successes <= 4


def _open_loop(overrides):
    from agents.open_loop import OpenLoopLeader
    from confine_env.core.scenarios import make_scenario

    return OpenLoopLeader(make_scenario("case1", **overrides), direction=-1)
