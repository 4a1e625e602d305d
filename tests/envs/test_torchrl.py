"""Real clients: TorchRL wraps the three envs as a new user would (``GymEnv``, ``GymWrapper`` over
``gym.make_vec``, ``PettingZooWrapper``), passes ``check_env_specs`` and rolls out through episode
ends (escapes with ``init_radius=2``), which needs fixed info keys and numeric dtypes."""

from __future__ import annotations

import gymnasium as gym
import pytest
from gymnasium.vector import AutoresetMode

pytest.importorskip("torchrl")
pytest.importorskip("pettingzoo")

import torch  # noqa: E402
from torchrl.envs import GymEnv, GymWrapper, PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import confine_env  # noqa: E402, F401
from confine_env import multi_leader_v1  # noqa: E402

ENV_ID = "confine_env/Confine-v0"
ESCAPE = {"init_radius": 2.0, "horizon": 4.0}  # followers leave quickly: episodes end inside the rollout


def _ends_and_restarts(td) -> None:
    done = td["next", "done"]
    assert done.any(), "no episode ended: the rollout did not cross a reset"
    assert torch.isfinite(td["next", "observation"]).all()


def test_gym_env_by_id():
    env = GymEnv(ENV_ID, **ESCAPE)  # TorchRL probes keywords such as frameskip: needs Python's TypeError
    env.set_seed(0)
    check_env_specs(env)
    _ends_and_restarts(env.rollout(300, break_when_any_done=False))


@pytest.mark.parametrize("mode", [AutoresetMode.DISABLED, AutoresetMode.SAME_STEP])
def test_gym_wrapper_over_the_native_vector_env(mode):
    venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode=mode, **ESCAPE)
    env = GymWrapper(venv)
    env.set_seed(0)
    check_env_specs(env)
    td = env.rollout(300, break_when_any_done=False)
    assert td.batch_size[0] == 3
    _ends_and_restarts(td)


def test_pettingzoo_wrapper_over_the_multi_leader_env():
    env = PettingZooWrapper(multi_leader_v1.parallel_env(n_leaders=2, **ESCAPE))
    env.set_seed(0)
    check_env_specs(env)
    td = env.rollout(300, break_when_any_done=False)
    assert td["next", "leader", "done"].any()
    assert torch.isfinite(td["next", "leader", "observation"]).all()
