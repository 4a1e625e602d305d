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

``render_mode="rgb_array"`` makes ``render()`` return every lane's frame, a tuple of (H, W, 3)
uint8 arrays, as Gymnasium's vector envs do (so ``gymnasium.wrappers.vector.RecordVideo``
records them); each lane's trails restart when it resets. ``call``, ``get_attr`` and
``set_attr`` follow ``SyncVectorEnv``'s signatures; the lanes share this one env object, so an
attribute is read once and given once per lane (``call("render")`` gives each lane's own frame).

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
from confine_env.core.rendering import RENDER_FPS
from confine_env.core.scenarios import make_scenario
from confine_env.envs.episode_length import EpisodeLengthSpec

__all__ = ["ConfineVectorEnv"]


class ConfineVectorEnv(EpisodeLengthSpec, VectorEnv):
    """Native vector version of :class:`~confine_env.envs.single.ConfineEnv` (same arguments, plus
    ``num_envs``, ``autoreset_mode`` and ``num_threads``: integrate the batch on this many threads,
    opt-in, bit-identical to one thread). See the module docstring."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"], "render_fps": RENDER_FPS}
    _renderer = None  # also when __init__ raises: VectorEnv.__del__ closes the env

    def __init__(self, num_envs: int = 1, scenario="case1", observation_encoding: str = "plain",
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, render_mode: str | None = None,
                 num_threads: int = 1, max_followers: int | None = None, max_episode_steps: int | None = None,
                 **overrides: Any):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array' for the vector env (a window is ConfineEnv's "
                             f"render_mode='human'), got {render_mode!r}")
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
        # gym.make_vec passes a spec's max_episode_steps (this env's own length, on a made env's spec)
        if max_episode_steps is not None and int(max_episode_steps) != self.scenario.max_steps:
            raise ValueError(f"max_episode_steps: the vector env ends its episodes after the scenario's "
                             f"{self.scenario.max_steps} steps (ceil(horizon / dt)); set horizon instead, got "
                             f"{max_episode_steps}")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.episodes = EpisodeBatch(self.scenario, num_envs, observation_encoding, num_threads, mode, max_followers)
        self.engine = self.episodes.engine
        self.num_envs = self.engine.num_envs
        self.render_mode = render_mode
        self._renderer = None
        self.single_action_space = action_space()
        self.single_observation_space = self.engine.observation_space()
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        obs, infos = self.episodes.reset(seed, options)  # the renderer restarts a lane's trails when its time goes back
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

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Every lane's frame with ``render_mode="rgb_array"``, else ``None``."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from confine_env.core.rendering import Renderer

            self._renderer = Renderer(self.scenario, self.render_mode, self.metadata["render_fps"])
        return tuple(self._renderer.frames(self.engine))

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """The attribute ``name`` (a method called once with the arguments), once per lane;
        ``"render"`` gives each lane's own frame."""
        if name == "render":
            frames = self.render()
            return frames if frames is not None else (None,) * self.num_envs
        value = getattr(self, name)
        return ((value(*args, **kwargs) if callable(value) else value),) * self.num_envs

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """The attribute ``name``, once per lane."""
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        """Set ``name`` to one value, or to a list of ``num_envs`` values that must all be equal:
        the lanes share this one env, so they cannot hold different values."""
        if isinstance(values, (list, tuple)):
            if len(values) != self.num_envs:
                raise ValueError(f"set_attr({name!r}): a list of values needs num_envs={self.num_envs} entries, "
                                 f"got {len(values)}")
            if not all(np.array_equal(v, values[0]) if isinstance(v, np.ndarray) else v == values[0]
                       for v in values):
                raise ValueError(f"set_attr({name!r}): the lanes share one env, so they take one value; got "
                                 "different values per lane")
            values = values[0]
        setattr(self, name, values)

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _with_masks(values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Gymnasium's vector info layout: every key ``k`` with a mask ``_k`` (all lanes report every key)."""
    every = np.ones(len(values["t"]), dtype=bool)
    return {**values, **{f"_{k}": every for k in values}}
