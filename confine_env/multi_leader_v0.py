"""Several leaders confine the followers together: a PettingZoo environment.

| | |
|---|---|
| Agents | ``leader_0 .. leader_{M-1}`` (``n_leaders``, default 2) |
| Action Shape | ``(2,)`` per agent: its velocity / ``leader_max_speed``, ``Box(-1, 1)`` |
| Observation Shape | ``(6 + 4 (M - 1) + 4 N,)`` per agent |
| State Shape | ``(4 M + 2 + 4 N,)`` |
| Creation | ``from confine_env import multi_leader_v0; env = multi_leader_v0.parallel_env()`` |

Every follower feels the sum of all leaders' repulsions (eq:MainSys with one term per leader),
integrated by the same kernel as the single-leader env. The confinement reward of
:mod:`confine_env.rewards` is shared by all agents; each agent's own keep-out cost (it came
within R of the target during the step) is ``infos[agent]["cost"]``. All agents end together:
terminated when a follower escapes (or the integrator fails), truncated at the horizon or after
``max_cycles`` steps.

## Observation (agent j, float32, all relative to the target, clipped like the single env)
own position / R (2), own last velocity / leader_max_speed (2), target velocity /
leader_max_speed (2), then the other leaders in the order j+1, j+2, ... (mod M), each position / R
and velocity / leader_max_speed (4 each), then every follower's position / R and velocity /
velocity_scale (4 each). The cyclic order makes the observation the same function for every
agent, so one shared policy serves them all.

## State
All leaders (position / R, velocity / leader_max_speed), the target velocity, and the followers.

## Starting State
As the single env; leader j starts on the orbit at phase ``leader_start_phase + 2 pi j / M``.
``reset(options=...)`` takes ``"followers"`` (N, 4), ``"leader"`` (M, 2) and ``"init_radius"``;
other keys are ignored.

## Arguments
``parallel_env(n_leaders=2, scenario="case1", render_mode=None, max_cycles=None, **overrides)``;
``overrides`` as for ``confine_env/Confine-v0``; ``residual=+1|-1`` makes each agent's action a
correction to its phased open-loop leader. The unicycle follower is single-leader only.

## Version History
* v0: initial release.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from confine_env.engine import BatchEngine, _as_finite
from confine_env.observations import OBS_CLIP
from confine_env.params import check_range
from confine_env.rendering import RenderingMixin
from confine_env.scenarios import make_scenario

__all__ = ["env", "parallel_env", "raw_env", "MultiLeaderEnv"]


class MultiLeaderEnv(RenderingMixin, ParallelEnv):
    """See the module docstring."""

    metadata = {"render_modes": ["human", "rgb_array"], "name": "multi_leader_v0", "is_parallelizable": True,
                "render_fps": 30}

    def __init__(self, n_leaders: int = 2, scenario="case1", render_mode: str | None = None,
                 max_cycles: int | None = None, **overrides: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if max_cycles is not None:
            check_range("max_cycles", max_cycles, 1, None, integer=True)
        self.scenario = make_scenario(scenario, n_leaders=n_leaders, **overrides)
        self.engine = BatchEngine(self.scenario, 1)
        self.render_mode = render_mode
        self.max_cycles = None if max_cycles is None else int(max_cycles)
        m, n = self.scenario.n_leaders, self.scenario.n_followers
        self.possible_agents = [f"leader_{j}" for j in range(m)]
        self.agents: list[str] = []
        self._obs_size = 6 + 4 * (m - 1) + 4 * n
        self._state_size = 4 * m + 2 + 4 * n
        self._rng = seeding.np_random(None)[0]
        self._renderer = None
        self._last = np.zeros(m)

    # ----------------------------------------------------------------------- spaces (cached)
    @functools.cache  # noqa: B019 - one env, a handful of agents
    def observation_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-OBS_CLIP, OBS_CLIP, (self._obs_size,), dtype=np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)

    @functools.cached_property
    def state_space(self) -> spaces.Box:
        return spaces.Box(-OBS_CLIP, OBS_CLIP, (self._state_size,), dtype=np.float32)

    # ------------------------------------------------------------------------------- encoding
    def _parts(self):
        e, sc = self.engine, self.scenario
        target = e.target_pos[:, 0]
        lead = (e.leader[:, :, 0].T - target) / sc.physics.R  # (M, 2)
        lead_v = e.leader_vel[:, :, 0].T / sc.leader_max_speed
        fol = np.concatenate([(e.fol[0:2, :, 0].T - target) / sc.physics.R, e.fol[2:4, :, 0].T / sc.velocity_scale],
                             axis=1)  # (N, 4)
        target_v = e.target_vel[:, 0] / sc.leader_max_speed
        return lead, lead_v, fol, target_v

    def _observations(self) -> dict[str, np.ndarray]:
        lead, lead_v, fol, target_v = self._parts()
        m = self.scenario.n_leaders
        out = {}
        for j, agent in enumerate(self.possible_agents):
            others = [(j + d) % m for d in range(1, m)]
            obs = np.concatenate([lead[j], lead_v[j], target_v,
                                  np.concatenate([lead[others], lead_v[others]], axis=1).ravel(), fol.ravel()])
            out[agent] = np.clip(obs, -OBS_CLIP, OBS_CLIP).astype(np.float32)
        return out

    def state(self) -> np.ndarray:
        lead, lead_v, fol, target_v = self._parts()
        state = np.concatenate([np.concatenate([lead, lead_v], axis=1).ravel(), target_v, fol.ravel()])
        return np.clip(state, -OBS_CLIP, OBS_CLIP).astype(np.float32)

    def _infos(self, costs: np.ndarray, reason: str | None) -> dict[str, dict]:
        e = self.engine
        return {agent: {"cost": float(costs[j]), "confined": bool(e.confined[0]), "t": float(e.t[0]),
                        "termination_reason": reason} for j, agent in enumerate(self.possible_agents)}

    # ----------------------------------------------------------------------------- API
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = seeding.np_random(seed)[0]
        # The engine's options ("followers", "leader" (M, 2), "init_radius"); others are ignored,
        # as PettingZoo's API test expects of reset(options=...).
        known = {k: v for k, v in (options or {}).items() if k in ("followers", "leader", "init_radius")}
        followers, leaders = self.engine.initial_state(self._rng, known)
        self.engine.reset_lane(0, followers, leaders)
        self.agents = list(self.possible_agents)
        if self._renderer is not None:
            self._renderer.clear()
        if self.render_mode == "human":
            self.render()
        return self._observations(), self._infos(np.zeros(self.scenario.n_leaders), None)

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise ValueError("step() called on a finished episode; call reset() first")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for unknown or finished agents {sorted(unknown)}; agents are {self.agents}")
        joint = np.zeros((1, self.scenario.n_leaders, 2))
        for j, agent in enumerate(self.possible_agents):
            if agent in actions:
                joint[0, j] = _as_finite(actions[agent], (2,), f"actions[{agent!r}]")
        res = self.engine.step(joint)
        from confine_env.engine import REASONS

        reason = REASONS[int(res.reason[0])]
        terminated = bool(res.terminated[0])
        truncated = bool(res.truncated[0]) or (self.max_cycles is not None and self.engine.steps[0] >= self.max_cycles)
        obs = self._observations()
        rewards = dict.fromkeys(self.agents, float(res.reward[0]))
        terms = dict.fromkeys(self.agents, terminated)
        truncs = dict.fromkeys(self.agents, truncated and not terminated)
        infos = self._infos(res.leader_cost[:, 0], reason)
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

    if "confine_env/multi_leader-v0" not in parallel_registry:
        register("parallel", "confine_env/multi_leader-v0", entry_point="confine_env.multi_leader_v0:parallel_env")
    if "confine_env/multi_leader-v0" not in aec_registry:
        register("aec", "confine_env/multi_leader-v0", entry_point="confine_env.multi_leader_v0:raw_env")


_register()
