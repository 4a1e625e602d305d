"""Several leaders confine the followers together: a PettingZoo environment.

| | |
|---|---|
| Agents | ``leader_0 .. leader_{M-1}`` (``n_leaders``, default 2) |
| Action Shape | ``(2,)`` per agent: its velocity / ``leader_max_speed``, ``Box(-1, 1)`` |
| Observation Shape | ``(6 + 4 (M - 1) + 4 N,)`` per agent |
| State Shape | ``(4 M + 2 + 4 N,)`` |
| Creation | ``from confine_env import multi_leader_v1; env = multi_leader_v1.parallel_env()`` |

Every follower feels the sum of all leaders' repulsions (eq:MainSys with one term per leader),
integrated by the same kernel as the single-leader env. The confinement reward of
:mod:`confine_env.rewards` is shared by all agents; each agent's own keep-out cost (it came
within R of the target during the step) is ``infos[agent]["cost"]``. All agents end together:
terminated when a follower escapes (or the integrator fails), truncated at the horizon or after
``max_cycles`` steps.

## Observation (agent j, float32, all relative to the target, clipped to the space's bounds)
The single env's layout seen from leader j, with the other leaders inserted before the
followers: own position / R (2), target velocity / leader_max_speed (2), own last velocity /
leader_max_speed (2), then the other leaders in the order j+1, j+2, ... (mod M), each position
/ R and velocity / leader_max_speed (4 each), then every follower's position / R and velocity /
velocity_scale (4 each). The table with the bounds is in :mod:`confine_env.observations`. The
cyclic order makes the observation the same function for every agent, so one shared policy
serves them all; with M = 1 it is exactly the single env's observation.

## State
All leaders in label order (position / R, velocity / leader_max_speed), the target velocity,
and the followers.

## Info
Each agent's info has the single env's keys and dtypes on every step and after every reset
(``termination_reason`` an integer code), with ``"cost"`` that agent's own keep-out cost and
``"leader"`` / ``"leader_velocity"`` every leader's ``(M, 2)``.

## Starting State
As the single env; leader j starts on the orbit at phase ``leader_start_phase + 2 pi j / M``.
``reset(options=...)`` takes ``"followers"`` (N, 4), ``"leader"`` (M, 2) and ``"init_radius"``;
other keys are ignored.

## Arguments
``parallel_env(n_leaders=2, scenario="case1", render_mode=None, max_cycles=None, **overrides)``;
``overrides`` as for ``confine_env/Confine-v0``; ``residual=+1|-1`` makes each agent's action a
correction to its phased open-loop leader; ``keepout_filter=m`` filters each leader's velocity so
that it keeps ``(1 + m) R`` from the target, or does not come closer inside that band
(:mod:`confine_env.keepout_filter`). The unicycle follower is single-leader only.

## Version History
* v1: the observation follows the single env's order (own position, target velocity, own
  velocity, then the others), every entry is clipped to the bounds its space declares (leader
  velocities to +-1), the state space declares per-entry bounds, and infos have fixed keys and
  numeric dtypes. Encoded by the same compiled encoder as the single env.
* v0: initial release.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from confine_env.engine import BatchEngine, action_space
from confine_env.observations import state_space
from confine_env.params import as_finite, check_range
from confine_env.rendering import RenderingMixin
from confine_env.scenarios import make_scenario

__all__ = ["env", "parallel_env", "raw_env", "MultiLeaderEnv"]

ENV_ID = "confine_env/multi_leader-v1"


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
        m, n = self.scenario.n_leaders, self.scenario.n_followers
        self.possible_agents = [f"leader_{j}" for j in range(m)]
        self.agents: list[str] = []
        self._observation_space = self.engine.observation_space()
        self._action_space = action_space()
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
        joint = np.zeros((1, self.scenario.n_leaders, 2))
        for j, agent in enumerate(self.possible_agents):
            if agent in actions:
                joint[0, j] = as_finite(actions[agent], (2,), f"actions[{agent!r}]")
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


def _register() -> None:
    try:
        from pettingzoo import register
    except ImportError:  # older PettingZoo: no registry
        return
    from pettingzoo import aec_registry, parallel_registry

    if ENV_ID not in parallel_registry:
        register("parallel", ENV_ID, entry_point="confine_env.multi_leader_v1:parallel_env")
    if ENV_ID not in aec_registry:
        register("aec", ENV_ID, entry_point="confine_env.multi_leader_v1:raw_env")


_register()
