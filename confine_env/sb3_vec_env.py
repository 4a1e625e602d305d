"""``ConfineSB3VecEnv``: stable-baselines3's ``VecEnv`` over the native batch, one row per agent.

SB3 does not accept Gymnasium ``VectorEnv``s, and ``DummyVecEnv``/``SubprocVecEnv`` step one
Python env at a time. This adapter steps all B episodes in one engine call
(:class:`~confine_env.episodes.EpisodeBatch`, SAME_STEP autoreset) and speaks SB3's protocol:
autoreset in the same step, ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` for episodes that end (so PPO bootstraps truncated episodes),
``seed()`` applied at the next ``reset()``, and ``get_attr``/``set_attr``/``env_method`` on the
episode batch (the same object for every index).

With ``n_leaders=M`` the rows are the ``B x M`` agents, row ``b * M + j`` being leader j of
episode b: its own observation (the multi-leader env's, :mod:`confine_env.observations`), the
episode's team reward and the episode's end. One SB3 policy trained on it is a policy shared by
all leaders (parameter sharing, as in independent PPO with shared weights), with no per-episode
Python loop. With M = 1 the rows are the episodes of the single-leader env.

Requires the ``train`` extra (``pip install "confine-env[train]"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from confine_env.engine import action_space, check_action, reason_name
from confine_env.episodes import EpisodeBatch
from confine_env.scenarios import make_scenario

__all__ = ["ConfineSB3VecEnv"]


class ConfineSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` with ``num_envs`` native episodes of ``n_leaders`` leaders each, so
    ``num_envs * n_leaders`` rows; other keywords are the env's (``scenario``, overrides,
    ``observation_encoding``, ``num_threads``)."""

    def __init__(self, num_envs: int = 1, n_leaders: int = 1, scenario="case1", observation_encoding: str = "plain",
                 num_threads: int = 1, max_followers: int | None = None, **overrides: Any):
        sc = make_scenario(scenario, caller="ConfineSB3VecEnv.__init__", n_leaders=n_leaders, **overrides)
        self.episodes = EpisodeBatch(sc, num_envs, observation_encoding, num_threads, AutoresetMode.SAME_STEP,
                                     max_followers)
        self.n_episodes, self.n_leaders = self.episodes.num_envs, sc.n_leaders
        super().__init__(self.n_episodes * self.n_leaders, self.episodes.engine.observation_space(), action_space())
        self._actions: np.ndarray | None = None

    @property
    def scenario(self):
        return self.episodes.engine.scenario

    def _rows(self, per_lane: np.ndarray) -> np.ndarray:
        """A per-episode array repeated for each of its leaders' rows."""
        return np.repeat(per_lane, self.n_leaders, axis=0)

    def reset(self) -> np.ndarray:
        # SB3's seed() numbers the rows seed + i; the episodes (one per lane) are seeded seed + b, so
        # with one leader lane b gets exactly the seed SB3 gave row b
        first = self._seeds[0] if self._seeds else None
        options = self._options[0] if self._options and self._options[0] else None
        obs, _ = self.episodes.reset(first, options)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = check_action(np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 2),
                                     (self.num_envs, 2)).reshape(self.n_episodes, self.n_leaders, 2)

    def step_wait(self):
        out = self.episodes.step(self._actions)
        dones = self._rows(out.ended)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for lane in np.flatnonzero(out.ended):
            truncated = bool(out.truncated[lane] and not out.terminated[lane])
            for j in range(self.n_leaders):
                infos[lane * self.n_leaders + j] = {
                    "terminal_observation": out.final_obs[lane, j],
                    "TimeLimit.truncated": truncated,
                    "confined": bool(out.final_info["confined"][lane]),
                    "termination_reason": int(out.final_info["termination_reason"][lane]),
                    "termination_name": reason_name(out.final_info["termination_reason"][lane]),
                }
        return out.obs.reshape(self.num_envs, -1), self._rows(out.reward).astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        if attr_name == "render_mode":  # SB3 asks at construction; the batch does not render
            return [None for _ in self._get_indices(indices)]
        target = self if attr_name == "scenario" else self.episodes
        return [getattr(target, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.episodes, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        method = getattr(self.episodes, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        return [None for _ in range(self.num_envs)]
