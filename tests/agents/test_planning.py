"""The planning leader: it only reads the episode it plans for, reduces to its base policy without
perturbations, is deterministic from its seed, and finds better actions than its base."""

from __future__ import annotations

import dataclasses
import os

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401  (registers the envs)
from agents.loading import load_policy
from agents.open_loop import OpenLoopLeader
from agents.planning import PERTURBATIONS, PlannerOptions, PlanningLeader, parse_planner_options
from agents.planning_cost import PlanCost, RolloutCost
from agents.spec import parse_policy_spec
from confine_env.analysis.roa import confinement_probability
from confine_env.core.engine import BatchEngine
from confine_env.core.scenarios import make_scenario

MODEL = os.path.join(os.path.dirname(__file__), "..", "..", "baselines", "models", "ppo_case1.zip")
FAST = dict(candidates=6, horizon=0.4, period=4, lazy=False)  # small searches: seconds, not minutes


def _engine(scenario, lanes=3, seed=0, radius=0.3):
    engine = BatchEngine(scenario, lanes)
    rngs = [np.random.default_rng(seed + k) for k in range(lanes)]
    engine.reset(np.arange(lanes), rngs, {"init_radius": radius})
    return engine


def _play(engine, policy, steps):
    """Actions of ``steps`` steps of ``policy`` in ``engine`` (bound to it if it plans)."""
    state, start, actions = None, np.ones(engine.num_envs, bool), []
    for _ in range(steps):
        if hasattr(policy, "bind"):
            policy.bind(engine)
        action, state = policy.predict(engine.observe()[:, 0], state=state, episode_start=start)
        start[:] = False
        actions.append(np.asarray(action, dtype=np.float64).copy())
        engine.step(action)
    return np.array(actions)


@pytest.fixture(scope="module")
def residual_scenario():
    return make_scenario("case1", residual=-1, residual_scale=0.5)


@pytest.fixture(scope="module")
def model():
    pytest.importorskip("stable_baselines3")
    return load_policy(MODEL, make_scenario("case1"))


def test_numpy_copy_of_the_model_matches_sb3(model, residual_scenario):
    from agents.numpy_policy import NumpyMlpPolicy

    fast = NumpyMlpPolicy.from_sb3(model)
    assert fast is not None
    obs = _engine(residual_scenario, 64, radius=0.8).observe()[:, 0]
    obs = np.concatenate([obs, np.random.default_rng(1).uniform(-1, 1, obs.shape).astype(np.float32)])
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(fast.actions(obs), expected, atol=1e-5)
    assert NumpyMlpPolicy.from_sb3(OpenLoopLeader(residual_scenario)) is None


def test_planning_never_changes_the_episode_it_plans_for(model, residual_scenario):
    engine = _engine(residual_scenario, 3)
    engine.step(np.zeros((3, 2)))
    before = engine.snapshot()
    planner = PlanningLeader(model, residual_scenario, engine=engine, **FAST)
    planner.predict(engine.observe()[:, 0])
    assert planner.searches == 3
    after = engine.snapshot()
    for name in before:
        np.testing.assert_array_equal(after[name], before[name], err_msg=name)


@pytest.mark.parametrize("options", [dict(candidates=1), dict(candidates=5, noise_scale=0.0)],
                         ids=["one-candidate", "zero-noise"])
@pytest.mark.parametrize("base_name", ["open_loop", "model"])
def test_without_perturbations_it_is_its_base_policy(base_name, options, request):
    if base_name == "model":
        scenario, base = make_scenario("case1", residual=-1, residual_scale=0.5), request.getfixturevalue("model")
    else:
        scenario = make_scenario("case1")
        base = OpenLoopLeader(scenario, direction=-1)
    planned_engine, base_engine = _engine(scenario), _engine(scenario)
    planner = PlanningLeader(base, scenario, **{**FAST, **options})
    planned = _play(planned_engine, planner, 40)
    alone = _play(base_engine, base, 40)
    np.testing.assert_array_equal(planned, alone)
    for name, value in base_engine.snapshot().items():
        np.testing.assert_array_equal(planned_engine.snapshot()[name], value, err_msg=name)
    assert planner.replans == 3 * 10


def test_a_seeded_planning_run_is_deterministic(residual_scenario, model):
    runs = [_play(_engine(residual_scenario, radius=0.9),
                  PlanningLeader(model, residual_scenario, seed=seed, **FAST), 12) for seed in (7, 7, 8)]
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])  # the perturbations matter


def test_planning_confines_draws_its_open_loop_base_loses():
    scenario = make_scenario("case1", horizon=20.0)  # the failures come in the first seconds
    planner = PlanningLeader(OpenLoopLeader(scenario, direction=-1), scenario, candidates=16)
    alone = confinement_probability(scenario, OpenLoopLeader(scenario, direction=-1), 0.125, samples=16, seed=5)
    planned = confinement_probability(scenario, planner, 0.125, samples=16, seed=5)
    assert planned.successes >= alone.successes + 4, (alone, planned)  # measured: 5 and 11 of 16
    assert 0 < planner.searches < planner.replans  # the lazy rule skipped most replans


def test_the_gymnasium_loop_plans_with_or_without_the_returned_state(model):
    env = gym.make("confine_env/Confine-v0", residual=-1, residual_scale=0.5, init_radius=0.3)
    obs, _ = env.reset(seed=3)
    planner = PlanningLeader.from_env(env, model, **FAST)
    action, state = planner.predict(obs)
    assert action.shape == (2,) and state.shape == (1, 1 + 4 * 2)
    obs, *_ = env.step(action)
    planner.predict(obs, state=state)
    assert planner.replans == 1  # the plan of the first call is still running
    planner.predict(obs)  # without the state it replans: slower, never wrong
    assert planner.replans == 2
    with pytest.raises(ValueError, match="not the current state"):
        planner.predict(np.zeros_like(obs))


@pytest.mark.parametrize("noise", PERTURBATIONS)
def test_perturbation_families(noise, residual_scenario):
    planner = PlanningLeader(OpenLoopLeader(residual_scenario), residual_scenario, noise=noise, noise_scale=0.3,
                             candidates=50, period=10)
    eps = planner._perturbations(4, 1)
    assert eps.shape == (4, 50, 10, 1, 2)
    assert np.all(eps[:, 0] == 0.0) and np.all(np.abs(eps) <= 0.3 + 1e-12)
    assert np.std(eps[:, 1:]) > 0.05
    if noise == "pulse":  # the leader ends the period where the base would have put it
        np.testing.assert_allclose(eps.sum(axis=2), 0.0, atol=1e-12)
    if noise == "constant":
        assert np.all(eps[:, :, 1:] == eps[:, :, :1])


def test_rollout_cost_against_its_formula():
    R, horizon = 2.0, 4
    cost = RolloutCost(PlanCost(failure=3.0, margin=0.5, margin_radius=0.8), 3, horizon, R)
    fol = np.zeros((4, 2, 3))
    fol[0, 0] = [1.0, 1.8, 1.9]  # distances / R: 0.5, 0.9, 0.95; follower 1 at the target
    target = np.zeros((2, 3))
    no = np.zeros(3, bool)
    cost.add_step(0, fol, target, np.array([True, True, True]), no)
    cost.add_step(1, fol, target, np.array([True, False, True]), no)
    cost.add_step(2, fol, target, np.array([True, True, True]), np.array([False, False, True]))
    per_step = 0.5 * np.array([0.0, 0.1**2, 0.15**2]) / (2 * horizon)
    expected = [3 * per_step[0], per_step[1] + 3.0 * (1 + 2 / 4), 2 * per_step[2] + 3.0 * (1 + 1 / 4)]
    np.testing.assert_allclose(cost.total, expected)
    np.testing.assert_array_equal(cost.untroubled, [True, False, False])


def test_bad_options_are_named():
    with pytest.raises(ValueError, match="noise must be one of"):
        PlannerOptions(noise="brown")
    with pytest.raises(ValueError, match="candidates"):
        PlannerOptions(candidates=0)
    with pytest.raises(ValueError, match="margin_radius"):
        PlanCost(margin_radius=1.5)
    with pytest.raises(ValueError, match="unknown planner option 'horizn'"):
        parse_planner_options(["horizn=3"])
    with pytest.raises(ValueError, match="true or false"):
        parse_planner_options(["lazy=yes"])
    opts = parse_planner_options(["horizon=6", "lazy=false", "rtol=none", "failure=2"])
    assert opts == {"horizon": 6.0, "lazy": False, "rtol": None, "cost": PlanCost(failure=2.0)}
    with pytest.raises(ValueError, match="does not plan"):
        load_policy("open_loop", make_scenario("case1"), {"horizon": 6.0})
    scenario = make_scenario("case1")
    with pytest.raises(ValueError, match="no engine to plan in"):
        PlanningLeader(None, scenario).predict(np.zeros(18, np.float32))


def test_plan_specs():
    spec = parse_policy_spec("plan:open_loop:ccw")
    assert spec.kind == "plan" and spec.base == parse_policy_spec("open_loop:ccw")
    assert spec.label == "plan:open_loop:ccw"
    assert parse_policy_spec("plan:none").base is None
    assert parse_policy_spec(f"plan:{MODEL}").label == "plan:ppo_case1.zip"
    with pytest.raises(ValueError, match="plan wraps another policy"):
        parse_policy_spec("plan:")
    planner = load_policy("plan:open_loop", make_scenario("case1"), {"candidates": 4})
    assert isinstance(planner, PlanningLeader) and planner.options.candidates == 4
    assert dataclasses.replace(planner.options, candidates=32) == PlannerOptions()


def test_with_several_leaders_it_plans_them_together_and_reduces_to_the_shared_policy():
    pytest.importorskip("stable_baselines3")
    from confine_env.core.policy import leader_actions

    m2 = os.path.join(os.path.dirname(MODEL), "ppo_m2.zip")
    scenario = make_scenario("case1", residual=-1, residual_scale=0.5, n_leaders=2)
    base = load_policy(m2, scenario)
    planned_engine, base_engine = _engine(scenario, 2, radius=0.6), _engine(scenario, 2, radius=0.6)
    planner = PlanningLeader(base, scenario, candidates=1)
    for _ in range(15):
        planned, _ = leader_actions(planner, planned_engine.observe(), None, np.zeros(2, bool), planned_engine)
        alone, _ = leader_actions(base, base_engine.observe(), None, np.zeros(2, bool))
        np.testing.assert_array_equal(planned, alone)
        assert planned.shape == (2, 2, 2)
        planned_engine.step(planned)
        base_engine.step(alone)
    searching = PlanningLeader(base, scenario, engine=planned_engine, **FAST)
    eps = searching._perturbations(2, 2)
    assert eps.shape == (2, 6, 4, 2, 2) and not np.allclose(eps[:, 1:, :, 0], eps[:, 1:, :, 1])
    action, state = searching.predict(planned_engine.observe()[:, 0])
    assert action.shape == (2, 2, 2) and state.shape == (2, 1 + 4 * 2 * 2)


def test_mppi_averages_the_candidates(residual_scenario, model):
    engine = _engine(residual_scenario, 3, radius=0.9)
    engine.step(np.zeros((3, 2)))
    snap = engine.snapshot()
    plans = {}
    for temperature in (0.0, 0.05):
        planner = PlanningLeader(model, residual_scenario, engine=engine, temperature=temperature, **FAST)
        eps = planner._perturbations(3, 1)  # what the search below draws, from the same seed
        planner.rng = np.random.default_rng(planner.options.seed)
        plans[temperature] = planner._plan(engine, np.arange(3))
        engine.restore(snap)
    best, mppi = plans[0.0], plans[0.05]
    # the candidates' costs, rolled out here from the same state: the cheapest is the plan at
    # temperature 0, and their exp(-(c - c_min) / T) average the plan at T = 0.05
    cost = planner._rollout(engine.snapshot(np.arange(3)), eps).total.reshape(3, 6)
    period = planner.options.period
    np.testing.assert_array_equal(best, eps[np.arange(3), cost.argmin(axis=1), :period])
    weights = np.exp(-(cost - cost.min(axis=1, keepdims=True)) / 0.05)
    weights /= weights.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(mppi, np.einsum("nk,nk...->n...", weights, eps[:, :, :period]), rtol=1e-12, atol=1e-15)
    assert not np.allclose(mppi, best)  # an average, not one candidate
