"""The several-leaders PettingZoo environment's implementation; its versioned face, with the
spec, is :mod:`confine_env.envs.multi_leader_v1` (``from confine_env import multi_leader_v1``)."""


from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from confine_env import MULTI_LEADER_ID
from confine_env.core.engine import BatchEngine, action_space, check_action
from confine_env.core.observations import state_space
from confine_env.core.params import check_range
from confine_env.core.rendering import RenderingMixin
from confine_env.core.scenarios import make_scenario

__all__ = ["env", "parallel_env", "raw_env", "MultiLeaderEnv"]

ENV_ID = MULTI_LEADER_ID


class MultiLeaderEnv(RenderingMixin, ParallelEnv):
    """See the module docstring."""

    metadata = {"render_modes": ["human", "rgb_array"], "name": "multi_leader_v1", "is_parallelizable": True,
                "render_fps": 30}

    def __init__(self, n_leaders: int = 2, scenario="case1", render_mode: str | None = None,
                 max_cycles: int | None = None, **overrides: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if max_cycles is not None:
            check_range("max_cycles", max_cycles, 1, None, integer=True)
        self.scenario = make_scenario(scenario, caller="multi_leader_v1.parallel_env", n_leaders=n_leaders,
                                      **overrides)
        self.engine = BatchEngine(self.scenario, 1)
        self.render_mode = render_mode
        self.max_cycles = None if max_cycles is None else int(max_cycles)
        m, n = self.scenario.leader.count, self.scenario.n_followers
        self.possible_agents = [f"leader_{j}" for j in range(m)]
        self.agents: list[str] = []
        self._observation_space = self.engine.observation_space()
        self._action_space = action_space()
        # PettingZoo's declared attributes (its own envs and clients such as skrl read them); one
        # shared space object per kind, as the methods return
        self.observation_spaces = {agent: self._observation_space for agent in self.possible_agents}
        self.action_spaces = {agent: self._action_space for agent in self.possible_agents}
        self.state_space = state_space(n, m)
        self._rng = seeding.np_random(None)[0]
        self._renderer = None

    # ----------------------------------------------------------------------- spaces (shared)
    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._action_space

    # -------------------------------------------------------------------------- read-outs
    def _observations(self) -> dict[str, np.ndarray]:
        obs = self.engine.observe()[0]
        return {agent: obs[j] for j, agent in enumerate(self.possible_agents)}

    def state(self) -> np.ndarray:
        return self.engine.state()[0]

    def _infos(self) -> dict[str, dict]:
        lane = self.engine.lane_info(0)
        own = self.engine.leader_cost[:, 0]
        return {agent: {**lane, "cost": float(own[j])} for j, agent in enumerate(self.possible_agents)}

    # ----------------------------------------------------------------------------- API
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = seeding.np_random(seed)[0]
        # The engine's options ("followers", "leader" (M, 2), "init_radius"); others are ignored,
        # as PettingZoo's API test expects of reset(options=...).
        known = {k: v for k, v in (options or {}).items() if k in ("followers", "leader", "init_radius")}
        self.engine.reset(np.zeros(1, dtype=np.int64), [self._rng], known)
        self.agents = list(self.possible_agents)
        if self._renderer is not None:
            self._renderer.clear()
        if self.render_mode == "human":
            self.render()
        return self._observations(), self._infos()

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise ValueError("step() called on a finished episode; call reset() first")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for unknown or finished agents {sorted(unknown)}; agents are {self.agents}")
        joint = np.zeros((1, self.scenario.leader.count, 2))
        for j, agent in enumerate(self.possible_agents):
            if agent in actions:
                joint[0, j] = check_action(actions[agent], (2,), f"actions[{agent!r}]")
        res = self.engine.step(joint)
        terminated = bool(res.terminated[0])
        truncated = bool(res.truncated[0]) or (self.max_cycles is not None and self.engine.steps[0] >= self.max_cycles)
        obs = self._observations()
        rewards = dict.fromkeys(self.agents, float(res.reward[0]))
        terms = dict.fromkeys(self.agents, terminated)
        truncs = dict.fromkeys(self.agents, truncated and not terminated)
        infos = self._infos()
        obs = {a: obs[a] for a in self.agents}
        infos = {a: infos[a] for a in self.agents}
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos



def parallel_env(**kwargs: Any) -> MultiLeaderEnv:
    """The ParallelEnv (the native form)."""
    return MultiLeaderEnv(**kwargs)


def raw_env(**kwargs: Any):
    """The AEC form, order-enforced (PettingZoo's ``parallel_to_aec``)."""
    return parallel_to_aec(MultiLeaderEnv(**kwargs))


env = raw_env
