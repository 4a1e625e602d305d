"""``ConfineVectorEnv``: B episodes stepped natively in one engine call (no subprocesses, no copies).

``gym.make_vec("confine_env/Confine-v0", num_envs=4096, vectorization_mode="vector_entry_point")``
returns it. It runs the same :class:`~confine_env.engine.BatchEngine` as the single env, so
episode i, seeded with ``seed + i``, is bit-identical to ``ConfineEnv`` reset with that seed and
given the same actions, across autoresets.

Autoreset follows Gymnasium 1.x: ``metadata["autoreset_mode"]`` is ``NEXT_STEP`` by default (the
step after an episode ends returns the reset observation with reward 0 and no termination);
``autoreset_mode=AutoresetMode.SAME_STEP`` resets in the same step and puts the last observation
and info in ``infos["final_obs"]`` / ``infos["final_info"]`` (masked by ``infos["_final_obs"]``).

``infos`` holds arrays for every env (each key ``k`` with a mask ``_k``): ``t``, ``followers``
(B, N, 4), ``leader``, ``leader_velocity``, ``target`` (B, 2), ``confined``, ``cost``,
``leader_distance``, ``termination_reason`` (strings, ``""`` while running) and ``substeps``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from confine_env.engine import REASONS, BatchEngine, check_action
from confine_env.observations import observation_space
from confine_env.scenarios import make_scenario

__all__ = ["ConfineVectorEnv"]

_REASON_NAMES = np.array([REASONS[i] or "" for i in sorted(REASONS)])


class ConfineVectorEnv(VectorEnv):
    """Native vector version of :class:`~confine_env.env.ConfineEnv` (same arguments, plus
    ``num_envs``, ``autoreset_mode`` and ``num_threads``: integrate the batch on this many threads,
    opt-in, bit-identical to one thread). See the module docstring."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, scenario="case1", observation_encoding: str = "plain",
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, render_mode: str | None = None,
                 num_threads: int = 1, **overrides: Any):
        if render_mode is not None:
            raise ValueError(f"render_mode must be None for the vector env (render a ConfineEnv), got {render_mode!r}")
        mode = AutoresetMode(autoreset_mode) if isinstance(autoreset_mode, str) else autoreset_mode
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {autoreset_mode!r}")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.scenario = make_scenario(scenario, **overrides)
        self.engine = BatchEngine(self.scenario, num_envs, observation_encoding, num_threads)
        self.num_envs = self.engine.num_envs
        self.render_mode = None
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.single_observation_space = observation_space(self.scenario.n_followers)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._cost = np.zeros(self.num_envs)
        self._reason = np.zeros(self.num_envs, dtype=np.int8)
        self._leader_distance = np.zeros(self.num_envs)

    # --------------------------------------------------------------------------------- reset
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        options = {} if options is None else dict(options)
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, bool)), dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), got {mask.shape}")
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int or a list of {self.num_envs} seeds, got {len(seeds)}")
        for lane in np.flatnonzero(mask):
            if seeds[lane] is not None:
                self._rngs[lane] = seeding.np_random(seeds[lane])[0]
        self._reset_lanes(mask, options)
        self._autoreset[mask] = False
        return self.engine.observe(), self._infos()

    def _reset_lanes(self, mask: np.ndarray, options: dict | None = None) -> None:
        for lane in np.flatnonzero(mask):
            followers, leader = self.engine.initial_state(self._rngs[lane], options)
            self.engine.reset_lane(int(lane), followers, leader)
        self._cost[mask] = 0.0
        self._reason[mask] = 0
        gaps = self.engine.leader[:, :, mask] - self.engine.target_pos[:, None, mask]
        self._leader_distance[mask] = np.min(np.hypot(gaps[0], gaps[1]), axis=0)

    # ---------------------------------------------------------------------------------- step
    def step(self, actions):
        act = check_action(actions, (self.num_envs, 2))
        res = self.engine.step(act)
        self._cost, self._reason, self._leader_distance = res.cost, res.reason, res.leader_distance
        done = res.terminated | res.truncated
        obs, reward, terminated, truncated = res.obs, res.reward, res.terminated, res.truncated
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            again = self._autoreset
            if again.any():
                self._reset_lanes(again)
                obs[again] = self.engine.observe()[again]
                reward[again] = 0.0
                terminated[again] = truncated[again] = False
                done = done & ~again
            self._autoreset = done.copy()
            return obs, reward, terminated, truncated, self._infos()
        infos = {}
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for lane in np.flatnonzero(done):
                final_obs[lane] = obs[lane].copy()
            infos = {"final_obs": final_obs, "_final_obs": done.copy(), "final_info": self._infos(),
                     "_final_info": done.copy()}
            self._reset_lanes(done)
            obs[done] = self.engine.observe()[done]
        infos.update(self._infos())
        return obs, reward, terminated, truncated, infos

    def _infos(self) -> dict[str, np.ndarray]:
        e = self.engine
        values = {
            "t": e.t.copy(),
            "followers": e.fol.transpose(2, 1, 0).copy(),
            "leader": (e.leader[:, 0].T if e.n_leaders == 1 else e.leader.transpose(2, 1, 0)).copy(),
            "leader_velocity": (e.leader_vel[:, 0].T if e.n_leaders == 1 else e.leader_vel.transpose(2, 1, 0)).copy(),
            "target": e.target_pos.T.copy(),
            "confined": e.confined.copy(),
            "cost": np.array(self._cost, dtype=float),
            "leader_distance": np.array(self._leader_distance, dtype=float),
            "termination_reason": _REASON_NAMES[self._reason],
            "substeps": e.substeps.copy(),
        }
        every = np.ones(self.num_envs, dtype=bool)
        return {**values, **{f"_{k}": every for k in values}}

    def close_extras(self, **kwargs: Any) -> None:
        pass
