"""``ConfineVectorEnv``: B episodes stepped natively in one engine call (no subprocesses, no copies).

``gym.make_vec("confine_env/Confine-v0", num_envs=4096, vectorization_mode="vector_entry_point")``
returns it. It runs the same :class:`~confine_env.core.engine.BatchEngine` as the single env, so
episode i, seeded with ``seed + i``, is bit-identical to ``ConfineEnv`` reset with that seed and
given the same actions, across autoresets.

Autoreset follows Gymnasium 1.x (``metadata["autoreset_mode"]``):

* ``NEXT_STEP`` (default): the step after an episode ends returns the reset observation with
  reward 0 and no termination;
* ``SAME_STEP``: resets in the same step and puts the last observation and info in
  ``infos["final_obs"]`` / ``infos["final_info"]`` (masked by ``infos["_final_obs"]``);
* ``DISABLED``: never resets by itself; the caller resets ended lanes with
  ``reset(options={"reset_mask": mask})``. Stepping a lane that has ended raises ``ValueError``.

``infos`` holds the same keys and dtypes on every step and after every reset (each key ``k``
with a mask ``_k``): ``t``, ``followers`` (B, N, 4), ``leader``, ``leader_velocity``, ``target``
(B, 2), ``confined``, ``cost``, ``leader_distance``, ``termination_reason`` (int codes, see
:data:`confine_env.core.engine.TERMINATION_REASONS`) and ``substeps``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from confine_env.core.engine import action_space, check_action
from confine_env.core.episodes import EpisodeBatch, as_autoreset_mode
from confine_env.core.scenarios import make_scenario

__all__ = ["ConfineVectorEnv"]


class ConfineVectorEnv(VectorEnv):
    """Native vector version of :class:`~confine_env.envs.single.ConfineEnv` (same arguments, plus
    ``num_envs``, ``autoreset_mode`` and ``num_threads``: integrate the batch on this many threads,
    opt-in, bit-identical to one thread). See the module docstring."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, scenario="case1", observation_encoding: str = "plain",
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, render_mode: str | None = None,
                 num_threads: int = 1, max_followers: int | None = None, **overrides: Any):
        if render_mode is not None:
            raise ValueError(f"render_mode must be None for the vector env (render a ConfineEnv), got {render_mode!r}")
        if "randomization" in overrides:
            raise ValueError("randomization: the vector env steps all lanes through one scenario; randomised "
                             "episodes are ConfineEnv(randomization=...) or, for SB3 training, "
                             "confine_env.wrappers.sb3.RandomizedSB3VecEnv")
        mode = as_autoreset_mode(autoreset_mode)
        self.scenario = make_scenario(scenario, caller="ConfineVectorEnv.__init__", **overrides)
        if self.scenario.leader.count != 1:
            raise ValueError(f"n_leaders must be 1 for the vector env, got {self.scenario.leader.count}; several "
                             "leaders are the PettingZoo env confine_env.multi_leader_v1 (or, batched for "
                             "training, confine_env.wrappers.sb3.ConfineSB3VecEnv(n_leaders=M))")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.episodes = EpisodeBatch(self.scenario, num_envs, observation_encoding, num_threads, mode, max_followers)
        self.engine = self.episodes.engine
        self.num_envs = self.engine.num_envs
        self.render_mode = None
        self.single_action_space = action_space()
        self.single_observation_space = self.engine.observation_space()
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        obs, infos = self.episodes.reset(seed, options)
        return obs[:, 0], _with_masks(infos)

    def step(self, actions):
        out = self.episodes.step(check_action(actions, (self.num_envs, 2)))
        infos = {}
        if out.final_obs is not None:
            final_obs = np.full(self.num_envs, None, dtype=object)
            for lane in np.flatnonzero(out.ended):
                final_obs[lane] = out.final_obs[lane, 0]
            infos = {"final_obs": final_obs, "_final_obs": out.ended.copy(), "final_info": _with_masks(out.final_info),
                     "_final_info": out.ended.copy()}
        infos.update(_with_masks(out.infos))
        return out.obs[:, 0], out.reward, out.terminated, out.truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        pass


def _with_masks(values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Gymnasium's vector info layout: every key ``k`` with a mask ``_k`` (all lanes report every key)."""
    every = np.ones(len(values["t"]), dtype=bool)
    return {**values, **{f"_{k}": every for k in values}}
