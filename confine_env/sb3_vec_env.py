"""``ConfineSB3VecEnv``: stable-baselines3's ``VecEnv`` over the native batch.

SB3 does not accept Gymnasium ``VectorEnv``s, and ``DummyVecEnv``/``SubprocVecEnv`` step one
Python env at a time. This adapter steps all B episodes in one engine call (the
:class:`~confine_env.vector_env.ConfineVectorEnv` in SAME_STEP autoreset mode) and speaks SB3's
protocol: autoreset in the same step, ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` for episodes that end (so PPO bootstraps truncated episodes),
``seed()`` applied at the next ``reset()``, and ``get_attr``/``set_attr``/``env_method`` on the
vector env (the same object for every index).

Requires the ``train`` extra (``pip install "confine-env[train]"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from confine_env.vector_env import ConfineVectorEnv

__all__ = ["ConfineSB3VecEnv"]


class ConfineSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` with ``num_envs`` native episodes; other keywords go to ``ConfineVectorEnv``."""

    def __init__(self, num_envs: int = 1, **kwargs: Any):
        self.venv = ConfineVectorEnv(num_envs=num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self._actions: np.ndarray | None = None
        self.render_mode = None

    @property
    def scenario(self):
        return self.venv.scenario

    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else self._seeds
        options = self._options[0] if self._options and self._options[0] else None
        obs, _ = self.venv.reset(seed=seeds, options=options)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 2)

    def step_wait(self):
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for lane in np.flatnonzero(dones):
            infos[lane] = {
                "terminal_observation": info["final_obs"][lane],
                "TimeLimit.truncated": bool(truncated[lane] and not terminated[lane]),
                "confined": bool(info["final_info"]["confined"][lane]),
                "termination_reason": str(info["final_info"]["termination_reason"][lane]),
            }
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        return [None for _ in range(self.num_envs)]
