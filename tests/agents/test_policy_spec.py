"""One grammar for naming a policy (agents/spec.py), and load_policy built on it."""

from __future__ import annotations

import os

import pytest

from agents import spec as spec_module
from agents.loading import RandomLeader, ZeroLeader, load_policy, policy_env_kwargs
from agents.open_loop import OpenLoopLeader, PhasedOpenLoopLeaders
from agents.spec import ACCEPTED_FORMS, PolicySpec, parse_policy_spec
from confine_env import make_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHIPPED_MODEL = os.path.join(ROOT, "baselines", "models", "ppo_case1.zip")


@pytest.mark.parametrize("text, kind, direction, omega, seed", [
    ("open_loop", "open_loop", None, None, 0),
    ("open_loop:cw", "open_loop", -1, None, 0),
    ("open_loop:ccw", "open_loop", 1, None, 0),
    ("open_loop:cw:14", "open_loop", -1, 14.0, 0),
    ("open_loop:ccw:12.5", "open_loop", 1, 12.5, 0),
    ("zero", "zero", None, None, 0),
    ("random", "random", None, None, 0),
    ("random:7", "random", None, None, 7),
])
def test_every_keyword_form(text, kind, direction, omega, seed):
    spec = parse_policy_spec(text)
    assert (spec.kind, spec.direction, spec.omega, spec.seed, spec.text) == (kind, direction, omega, seed, text)
    assert spec.label == text and spec.base is None and spec.path is None


def test_a_model_path():
    for text in (SHIPPED_MODEL, SHIPPED_MODEL[: -len(".zip")]):  # SB3 adds the .zip itself
        spec = parse_policy_spec(text)
        assert spec.kind == "model" and spec.path == text
    assert parse_policy_spec(SHIPPED_MODEL).label == "ppo_case1.zip"


@pytest.mark.parametrize("text, why", [
    ("open_lop", "unknown policy"),
    ("open_loop:up", "cw or ccw"),
    ("open_loop:cw:fast", "omega must be a number"),
    ("open_loop:cw:-3", "omega must be a finite number >= 0"),
    ("open_loop:cw:nan", "omega must be a finite number >= 0"),
    ("open_loop:cw:14:2", "at most a direction and an omega"),
    ("zero:1", "zero takes no arguments"),
    ("random:x", "seed must be an integer"),
    ("random:-1", "seed must be an integer"),
    ("random:1:2", "at most a seed"),
    ("missing/model.zip", "no such model file"),
    ("", "non-empty"),
])
def test_bad_forms_name_the_spec_and_list_the_accepted_forms(text, why):
    with pytest.raises(ValueError, match=why) as err:
        parse_policy_spec(text)
    assert repr(text) in str(err.value)
    assert all(form in str(err.value) for form in ACCEPTED_FORMS)


def test_with_defaults_fills_only_what_the_spec_leaves_open():
    assert parse_policy_spec("open_loop").with_defaults(direction=1, omega=12.0) == \
        PolicySpec("open_loop", "open_loop", direction=1, omega=12.0)
    assert parse_policy_spec("open_loop:cw:14").with_defaults(direction=1, omega=12.0).direction == -1
    assert parse_policy_spec("open_loop:cw:14").with_defaults(direction=1, omega=12.0).omega == 14.0
    assert parse_policy_spec("zero").with_defaults(direction=1) == parse_policy_spec("zero")


def test_wrapping_kinds_parse_their_base(monkeypatch):
    spec = parse_policy_spec("plan:open_loop:ccw:12")
    assert spec.kind == "plan" and spec.base == parse_policy_spec("open_loop:ccw:12")
    assert spec.with_defaults(direction=-1).base.direction == 1
    assert policy_env_kwargs(spec) == {"omega": 12.0}
    with pytest.raises(ValueError, match="wraps another policy"):
        parse_policy_spec("plan")
    monkeypatch.setattr(spec_module, "WRAPPING_KINDS", {"plan", "later"})
    with pytest.raises(ValueError, match="cannot build kind 'later'"):
        load_policy("later:zero", make_scenario("case1"))


def test_load_policy_builds_each_kind():
    sc = make_scenario("case1")
    cw = load_policy("open_loop", sc)
    assert isinstance(cw, OpenLoopLeader) and cw.direction == -1 and cw.omega == sc.leader.omega
    fast = load_policy("open_loop:ccw:12", sc)
    assert fast.direction == 1 and fast.omega == 12.0
    assert isinstance(load_policy("zero", sc), ZeroLeader)
    assert isinstance(load_policy("random:3", sc), RandomLeader)
    assert isinstance(load_policy("open_loop:cw", make_scenario("case1", n_leaders=2)), PhasedOpenLoopLeaders)
    with pytest.raises(ValueError, match="accepted forms"):
        load_policy("open_lop", sc)


def test_random_seed_is_the_generators():
    import numpy as np

    sc, obs = make_scenario("case1"), np.zeros((4, 18))
    first, again, other = (load_policy(text, sc).predict(obs)[0] for text in ("random:3", "random:3", "random"))
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def test_policy_env_kwargs():
    assert policy_env_kwargs("open_loop:cw") == {}
    assert policy_env_kwargs("open_loop:cw:14") == {"omega": 14.0}
    assert policy_env_kwargs("zero") == {}


def test_a_model_brings_the_env_options_it_was_trained_with():
    pytest.importorskip("yaml")
    kwargs = policy_env_kwargs(SHIPPED_MODEL)
    assert kwargs == {"residual": -1, "residual_scale": 0.5}  # training-only options are dropped
