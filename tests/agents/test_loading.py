"""agents/loading.py: the simple leaders' actions, for one observation and for a batch."""

from __future__ import annotations

import numpy as np
import pytest

from agents.loading import RandomLeader, ZeroLeader, load_policy


def test_zero_leader_gives_one_action_per_observation():
    z = ZeroLeader()
    action, state = z.predict(np.ones(18, np.float32), state="s")
    assert action.shape == (2,) and not action.any() and state == "s"
    assert z.predict(np.ones((3, 4, 18)))[0].shape == (3, 4, 2)


def test_random_leader_is_its_seeded_generator_uniform_in_the_box():
    a = RandomLeader(seed=5)
    one, _ = a.predict(np.zeros(18))
    batch, _ = a.predict(np.zeros((500, 18)))
    want = np.random.default_rng(5)
    np.testing.assert_array_equal(one, want.uniform(-1.0, 1.0, (2,)))
    np.testing.assert_array_equal(batch, want.uniform(-1.0, 1.0, (500, 2)))
    assert batch.min() < -0.95 and batch.max() > 0.95  # the whole box, both signs
    np.testing.assert_array_equal(load_policy("random:5", None).predict(np.zeros(18))[0], one)


def test_open_loop_spec_accepts_omega_zero_and_fractions():
    from agents.spec import parse_policy_spec

    assert parse_policy_spec("open_loop:cw:0").omega == 0.0
    assert parse_policy_spec("open_loop:ccw:0.5").omega == 0.5


def test_a_plan_spec_builds_a_planner_with_the_options_given():
    from agents.planning import PlannerOptions, PlanningLeader
    from confine_env.core.scenarios import make_scenario

    sc = make_scenario("case1")
    default = load_policy("plan:open_loop", sc)
    assert isinstance(default, PlanningLeader) and default.options == PlannerOptions()
    chosen = load_policy("plan:open_loop", sc, planner={"candidates": 4, "horizon": 1.0})
    assert (chosen.options.candidates, chosen.options.horizon) == (4, 1.0)


def test_a_models_training_only_options_stay_out_of_its_evaluation(tmp_path):
    """Every reward and episode-end option but the escape radius shapes training only: a model
    trained with them is evaluated in the env of the Definition (before, a model trained with the
    leash was evaluated with it, which ended episodes the Definition does not end)."""
    import dataclasses

    yaml = pytest.importorskip("yaml")  # the train extra

    from agents.sb3 import _TRAINING_ONLY, model_env_kwargs
    from confine_env.core.params import RewardOptions

    shaping = {f.name for f in dataclasses.fields(RewardOptions)} - {"escape_factor"}
    assert shaping <= set(_TRAINING_ONLY)
    trained = {"residual": -1, "n_leaders": 3, "leash_factor": 2.5, "terminate_on_leash": True,
               "leash_penalty": 0.5, "tracking_penalty": 0.5, "init_radius": 0.35}
    (tmp_path / "m.config.yml").write_text(yaml.safe_dump({"hyperparams": {"env_kwargs": trained}}))
    assert model_env_kwargs(str(tmp_path / "m.zip")) == {"residual": -1, "n_leaders": 3}
