"""The training state beside a PPO checkpoint: the env stack and the generators come back as they were."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize

from baselines.training_state import _layers, _rebuilt, restore_generators
from confine_env.wrappers.sb3 import make_sb3_vec_env


def _stack(**kwargs):
    venv = VecNormalize(VecMonitor(make_sb3_vec_env(6, **kwargs)))
    venv.seed(4)
    venv.reset()
    return venv


@pytest.mark.parametrize("kwargs", [{}, {"n_leaders": 2}, {"randomization": True, "randomization_groups": 2,
                                                           "redraw_every": 9}])
def test_a_rebuilt_stack_steps_as_the_original_does(kwargs):
    venv, rng = _stack(**kwargs), np.random.default_rng(0)
    for _ in range(15):  # episodes in progress, running statistics and returns that are not the defaults
        venv.step(rng.uniform(-15, 15, (venv.num_envs, 2)))
    copy = _rebuilt(_layers(venv))
    assert isinstance(copy, VecNormalize) and isinstance(copy.venv, VecMonitor)
    for _ in range(40):  # past a redraw and past episode ends (the monitor's counters)
        action = rng.uniform(-15, 15, (venv.num_envs, 2))
        (o1, r1, d1, i1), (o2, r2, d2, i2) = venv.step(action), copy.step(action)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        ends = [[(i["episode"]["r"], i["episode"]["l"]) for i in infos if "episode" in i] for infos in (i1, i2)]
        assert ends[0] == ends[1]  # the episodes' returns and lengths (their wall times differ)


def test_a_wrapper_it_does_not_know_is_refused_rather_than_dropped():
    with pytest.raises(TypeError, match="VecFrameStack"):
        _layers(VecFrameStack(make_sb3_vec_env(2), 2))


def test_the_generators_come_back():
    state = {"generators": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),  # noqa: NPY002
                            "python": random.getstate()}}
    first = (torch.rand(3), np.random.rand(3), random.random())  # noqa: NPY002
    restore_generators(state)
    again = (torch.rand(3), np.random.rand(3), random.random())  # noqa: NPY002
    assert torch.equal(first[0], again[0]) and np.array_equal(first[1], again[1]) and first[2] == again[2]
