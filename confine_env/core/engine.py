"""``BatchEngine``: B independent episodes of one scenario, stepped together.

This is the one engine surface of the project. The single env is ``BatchEngine(num_envs=1)``,
the vector env uses ``num_envs=B``, the multi-leader env is one lane with M leaders, and the
analysis tools drive the engine directly. Each env only adapts what the engine returns to its
API: the observations (:mod:`confine_env.core.observations`), the batched ``info`` arrays
(:meth:`BatchEngine.infos`), the action box (:func:`action_space`) and the reward
(:mod:`confine_env.core.rewards`). The physics is in :mod:`confine_env.core.kernels`.

``info["termination_reason"]`` is an integer code, the index into :data:`TERMINATION_REASONS`:

| code | name | meaning |
|---|---|---|
| 0 | ``none`` | the episode goes on (or was truncated) |
| 1 | ``follower_escaped`` | a follower is farther than ``escape_factor * R`` from the target |
| 2 | ``integration_failed`` | the integrator could not meet its tolerance; the state is the step's start |
| 3 | ``confinement_violated`` | ``terminate_on_violation=True`` and the Definition was violated |
| 4 | ``leader_left_leash`` | ``terminate_on_leash=True`` and a leader is beyond ``leash_factor * R`` (training) |
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from gymnasium import spaces

from confine_env.core import kernels, rewards
from confine_env.core.keepout_filter import filter_keepout
from confine_env.core.observations import (
    ObservationScales,
    encode_agents_into,
    encode_state_into,
    observation_scales,
    observation_size,
    observation_space,
    state_size,
)
from confine_env.core.params import Scenario, as_finite, check_range
from confine_env.core.trajectories import NO_SERIES, Series, eval_series

__all__ = ["BatchEngine", "StepResult", "TERMINATION_REASONS", "INFO_KEYS", "action_space", "check_action",
           "reason_name", "sample_followers"]

TERMINATION_REASONS = ("none", "follower_escaped", "integration_failed", "confinement_violated", "leader_left_leash")
REASON_NONE, REASON_ESCAPED, REASON_INTEGRATION, REASON_VIOLATED, REASON_LEASH = range(len(TERMINATION_REASONS))
# The keys of every info, in every env, on every step and after every reset.
INFO_KEYS = ("t", "followers", "leader", "leader_velocity", "target", "confined", "cost", "leader_distance",
             "termination_reason", "substeps")
RESET_OPTIONS = ("followers", "leader", "init_radius")


def action_space() -> spaces.Box:
    """Each leader's action: its velocity divided by ``leader_max_speed``, per component.

    float64, because the paper's open-loop chords clear the keep-out circle by about 1e-9 R:
    rounded to float32 they cut into it within 10 steps of Case 1, and the Definition fails. A
    float32 action (any SB3 policy's) is in the space too, since it casts to float64 exactly."""
    return spaces.Box(-1.0, 1.0, (2,), dtype=np.float64)


def reason_name(code: int) -> str:
    """The name of a ``termination_reason`` code (see :data:`TERMINATION_REASONS`)."""
    return TERMINATION_REASONS[int(code)]


def check_action(action, shape: tuple[int, ...], name: str = "action") -> np.ndarray:
    """The action as float64 of ``shape``; ``ValueError`` naming ``name`` if its shape is wrong or it
    is not finite. Every env checks its actions here."""
    return as_finite(action, shape, name)


@dataclass
class StepResult:
    """Per-lane results of one batched step (all arrays of leading size B)."""

    obs: np.ndarray  # (B, M, D): every agent's observation
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    cost: np.ndarray
    reason: np.ndarray
    leader_distance: np.ndarray
    leader_cost: np.ndarray  # (M, B): each leader's keep-out cost


class _StepArrays(NamedTuple):
    """The arrays of a :class:`StepResult` that the compiled step writes."""

    obs: np.ndarray
    reward: np.ndarray
    cost: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    reason: np.ndarray
    leader_distance: np.ndarray
    leader_cost: np.ndarray


class _Lanes(NamedTuple):
    """The episode state the compiled step reads and updates in place."""

    fol: np.ndarray  # (4, N, B)
    leader: np.ndarray  # (2, M, B)
    leader_vel: np.ndarray  # (2, M, B)
    t: np.ndarray
    steps: np.ndarray
    h: np.ndarray
    confined: np.ndarray
    substeps: np.ndarray
    target_pos: np.ndarray  # (2, B)
    target_vel: np.ndarray


class _StepConfig(NamedTuple):
    dt: float
    T: float
    max_steps: int
    max_substeps: int
    use_series: bool
    series: Series
    kernel: tuple  # kernels.kernel_args(...)
    reward: rewards.RewardParams
    scales: ObservationScales


def sample_followers(rngs: Sequence[np.random.Generator], n: int, radius: float, center: np.ndarray) -> np.ndarray:
    """``(K, N, 4)`` absolute states, lane k drawn from ``rngs[k]`` uniformly from the 4-ball of
    ``radius`` about ``(center, 0, 0)`` (docs: notes on the paper, errata 4 and 5)."""
    g = np.empty((len(rngs), n, 4))
    u = np.empty((len(rngs), n))
    for k, rng in enumerate(rngs):  # each lane's own generator, in its own order: the seeding contract
        g[k] = rng.standard_normal((n, 4))
        u[k] = rng.random(n)
    g /= np.linalg.norm(g, axis=2, keepdims=True)
    states = g * (radius * u**0.25)[..., None]
    states[..., 0:2] += center
    return states


class BatchEngine:
    """Batched state, reset and step. Not a Gymnasium env itself: the envs wrap it."""

    def __init__(self, scenario: Scenario, num_envs: int = 1, encoding: str = "plain", num_threads: int = 1,
                 max_followers: int | None = None):
        check_range("num_envs", num_envs, 1, None, integer=True)
        check_range("num_threads", num_threads, 1, 256, integer=True)
        self.num_threads = int(num_threads)
        self.scenario = scenario
        self.encoding = encoding
        self.max_followers = max_followers
        self.num_envs = b = int(num_envs)
        self.n_followers = n = scenario.n_followers
        self.n_leaders = m = scenario.leader.count
        scales = observation_scales(scenario, encoding, max_followers)
        self.obs_size = observation_size(n, m, scales.slots)
        self.state_size = state_size(n, m)
        integrator = scenario.integrator
        self.kernel_args = kernels.kernel_args(scenario.physics, n, integrator.rtol, integrator.atol, integrator.method)
        series = scenario.trajectory.series()
        self._python_target = series is None  # a Python trajectory: evaluated outside the compiled step
        self._config = _StepConfig(float(scenario.dt), float(scenario.T), int(scenario.max_steps),
                                   int(scenario.integrator.max_substeps), not self._python_target,
                                   NO_SERIES if series is None else series, self.kernel_args,
                                   rewards.reward_params(scenario), scales)
        self.fol = np.zeros((4, n, b))
        self.leader = np.zeros((2, m, b))  # (x, y) of each leader j in each lane
        self.leader_vel = np.zeros((2, m, b))
        self.t = np.zeros(b)
        self.steps = np.zeros(b, dtype=np.int64)
        self.h = np.full(b, scenario.dt)
        self.confined = np.ones(b, dtype=bool)
        self.substeps = np.zeros(b, dtype=np.int64)
        self.target_pos = np.zeros((2, b))
        self.target_vel = np.zeros((2, b))
        # the last step's outcome per lane, reported in infos
        self.cost = np.zeros(b)
        self.reason = np.zeros(b, dtype=np.int8)
        self.leader_distance = np.zeros(b)
        self.leader_cost = np.zeros((m, b))
        self.robot = None
        if scenario.robot is not None:
            from confine_env.core import unicycle

            self._robot_args = unicycle.robot_args(scenario, self.kernel_args)
            self.robot = np.zeros((unicycle.ROBOT_STATE, n, b))
            self.robot_held = np.zeros((2, b))  # the leader position the robot last received
            self.robot_next_sample = np.zeros(b)
        self._entry_points = {}  # call site -> compiled code for this engine's argument types (_compiled)
        self._base_actions = np.zeros((0, m, 2))
        if scenario.leader.residual is not None:
            from confine_env.core.open_loop_path import open_loop_actions

            # the phased open-loop leaders (leader j at phase phi + 2 pi j / M): (steps, M, 2)
            phases = scenario.leader.start_phase + 2.0 * math.pi * np.arange(m) / m
            direction = scenario.leader.residual
            self._base_actions = np.stack([open_loop_actions(scenario, phase=float(p), direction=direction)
                                           for p in phases], axis=1)

    # Everything that makes up an episode's state, lane last (arrays) or lane-indexed (vectors):
    # followers, leaders, time, step count, the integrator's step size, the last outcome, the robot.
    _LANE_ARRAYS = ("fol", "leader", "leader_vel", "target_pos", "target_vel", "leader_cost")
    _LANE_VECTORS = ("t", "steps", "h", "confined", "substeps", "cost", "reason", "leader_distance")
    _ROBOT_ARRAYS = ("robot", "robot_held")
    _ROBOT_VECTORS = ("robot_next_sample",)

    def _state_names(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        if self.robot is None:
            return self._LANE_ARRAYS, self._LANE_VECTORS
        return self._LANE_ARRAYS + self._ROBOT_ARRAYS, self._LANE_VECTORS + self._ROBOT_VECTORS

    def snapshot(self, lanes=None) -> dict[str, np.ndarray]:
        """A copy of the full simulator state of ``lanes`` (default all): restore it with
        :meth:`restore`, into the same or other lanes, of this engine or one of the same scenario."""
        idx = np.arange(self.num_envs) if lanes is None else np.atleast_1d(np.asarray(lanes, dtype=np.int64))
        arrays, vectors = self._state_names()
        snap = {name: np.ascontiguousarray(getattr(self, name)[..., idx]) for name in arrays}
        snap.update({name: getattr(self, name)[idx].copy() for name in vectors})
        return snap

    def restore(self, snap: dict[str, np.ndarray], lanes=None) -> None:
        """Put a :meth:`snapshot` back, lane for lane, into ``lanes`` (default all); a snapshot of
        one lane restored into K lanes clones it K times."""
        idx = np.arange(self.num_envs) if lanes is None else np.atleast_1d(np.asarray(lanes, dtype=np.int64))
        arrays, vectors = self._state_names()
        for name in arrays:
            getattr(self, name)[..., idx] = snap[name]
        for name in vectors:
            getattr(self, name)[idx] = snap[name]

    def take(self, lanes: np.ndarray) -> BatchEngine:
        """A new engine holding only ``lanes`` (same scenario), their states copied."""
        lanes = np.asarray(lanes, dtype=np.int64)
        new = BatchEngine(self.scenario, max(1, len(lanes)), self.encoding, self.num_threads, self.max_followers)
        new.restore(self.snapshot(lanes))
        return new

    # ----------------------------------------------------------------- target
    def target(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Target position and velocity ``(2, B)`` at times ``t``."""
        sc = self.scenario
        theta = t / sc.T
        return sc.trajectory.position(theta), sc.trajectory.derivative(theta) / sc.T

    # ------------------------------------------------------------------ reset
    def draw_initial_states(self, rngs: Sequence[np.random.Generator],
                            options: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Initial followers ``(K, N, 4)`` and leaders ``(K, M, 2)`` for K lanes, lane k drawn from
        ``rngs[k]`` (or taken from ``options``). Leader j starts on the orbit at phase
        ``leader_start_phase + 2 pi j / M`` (random phase if ``None``)."""
        sc = self.scenario
        options = {} if options is None else dict(options)
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; accepted: {list(RESET_OPTIONS)}")
        radius = options.get("init_radius", sc.init_radius)
        check_range("options['init_radius']", radius, 0.0, None)
        center = sc.trajectory.position(np.zeros(1))[:, 0]
        followers = sample_followers(rngs, self.n_followers, float(radius), center)
        phase = np.full(len(rngs), 0.0 if sc.leader.start_phase is None else sc.leader.start_phase)
        if sc.leader.start_phase is None:
            phase = np.array([rng.uniform(0.0, 2.0 * math.pi) for rng in rngs])
        phases = phase[:, None] + 2.0 * math.pi * np.arange(self.n_leaders) / self.n_leaders  # (K, M)
        leaders = center + sc.orbit_radius * np.stack([np.cos(phases), np.sin(phases)], axis=2)
        if options.get("followers") is not None:
            followers[:] = as_finite(options["followers"], (self.n_followers, 4), "options['followers']")
        if options.get("leader") is not None:
            shape = (2,) if self.n_leaders == 1 else (self.n_leaders, 2)
            leaders[:] = as_finite(options["leader"], shape, "options['leader']").reshape(self.n_leaders, 2)
        gaps = followers[:, :, None, 0:2] - leaders[:, None, :, :]
        if np.any(np.hypot(gaps[..., 0], gaps[..., 1]) <= 0.0):
            raise ValueError("options: a follower may not start exactly on a leader")
        return followers, leaders

    def reset_lanes(self, lanes: np.ndarray, followers: np.ndarray, leaders: np.ndarray) -> None:
        """Start episodes in ``lanes`` (K indices) from ``followers (K, N, 4)`` and ``leaders (K, M, 2)``."""
        lanes = np.asarray(lanes, dtype=np.int64)
        if lanes.size == 0:
            return
        followers = np.asarray(followers, dtype=float)
        leaders = np.asarray(leaders, dtype=float).reshape(len(lanes), self.n_leaders, 2)
        self.fol[:, :, lanes] = followers.transpose(2, 1, 0)
        self.leader[:, :, lanes] = leaders.transpose(2, 1, 0)
        if self.robot is not None:  # heading away from the leader, PI integrator empty
            from confine_env.core.unicycle import robot_velocity

            away = followers[:, :, 0:2] - leaders[:, 0:1, :]
            self.robot[0:4, :, lanes] = followers.transpose(2, 1, 0)
            self.robot[4, :, lanes] = np.arctan2(away[..., 1], away[..., 0])  # (K, N): numpy puts the lane axis first
            self.robot[5, :, lanes] = 0.0
            self.robot_held[:, lanes] = leaders[:, 0].T
            self.robot_next_sample[lanes] = 0.0
            self.fol[2:4, :, lanes] = robot_velocity(np.ascontiguousarray(self.robot[:, :, lanes]), self._robot_args)
        self.leader_vel[:, :, lanes] = 0.0
        self.t[lanes] = 0.0
        self.steps[lanes] = 0
        self.h[lanes] = self.scenario.dt
        self.substeps[lanes] = 0
        pos, vel = self.target(np.zeros(1))
        self.target_pos[:, lanes] = pos
        self.target_vel[:, lanes] = vel
        R = self.scenario.physics.R
        d = np.hypot(followers[..., 0] - pos[0, 0], followers[..., 1] - pos[1, 0])  # (K, N)
        keep_out = np.hypot(leaders[..., 0] - pos[0, 0], leaders[..., 1] - pos[1, 0])  # (K, M)
        self.confined[lanes] = np.all(d < R, axis=1) & np.all(keep_out >= R, axis=1)
        self.cost[lanes] = 0.0
        self.reason[lanes] = REASON_NONE
        self.leader_distance[lanes] = keep_out.min(axis=1)
        self.leader_cost[:, lanes] = 0.0

    def reset(self, lanes: np.ndarray, rngs: Sequence[np.random.Generator], options: dict | None = None) -> None:
        """Draw and start episodes in ``lanes``, lane ``lanes[k]`` from ``rngs[k]``."""
        followers, leaders = self.draw_initial_states(rngs, options)
        self.reset_lanes(lanes, followers, leaders)

    # ------------------------------------------------------------------- step
    def step(self, action: np.ndarray) -> StepResult:
        """Advance every lane by one control interval. ``action`` is ``(B, M, 2)`` (or ``(B, 2)`` for
        one leader); components are clipped to [-1, 1] (the nearest admissible action), +-inf
        included. A NaN anywhere raises ``ValueError`` naming its lanes, and no lane is stepped."""
        sc = self.scenario
        b, m = self.num_envs, self.n_leaders
        vel = np.empty((2, m, b))
        action = np.asarray(action).reshape(b, m, 2)
        if _leader_velocity(action, self._base_actions, self.steps, sc.leader.residual_scale, sc.leader.max_speed, vel):
            raise ValueError(_nan_action_message(action))
        pre_pos = pre_vel = self.target_pos  # unused by _advance unless the target is a Python trajectory
        if self._python_target or sc.leader.keepout_filter is not None:  # the target at the step's end, evaluated once
            theta = (self.t + sc.dt) / sc.T
            pre_pos = np.ascontiguousarray(sc.trajectory.position(theta), dtype=np.float64)
            if self._python_target:
                pre_vel = np.ascontiguousarray(sc.trajectory.derivative(theta), dtype=np.float64)
        if sc.leader.keepout_filter is not None:
            keepout = (1.0 + sc.leader.keepout_filter) * sc.physics.R
            filter_keepout(vel, self.leader, self.target_pos, pre_pos, sc.dt, keepout, sc.leader.max_speed)
        res = StepResult(np.empty((b, m, self.obs_size), dtype=np.float32), np.empty(b), np.empty(b, dtype=bool),
                         np.empty(b, dtype=bool), self.cost, self.reason, self.leader_distance, self.leader_cost)
        status = np.zeros(b, dtype=np.int8)
        phi0 = np.zeros(b)  # the shaping potential at the step's start, before any follower moves
        if self._config.reward.shaping_weight > 0.0:  # off by default
            rewards.potentials_into(self.fol, self.target_pos, self._config.reward, phi0)
        threaded = self.robot is None and self.num_threads > 1
        if threaded:  # the same kernel, its lane blocks shared among threads (opt-in)
            status, substeps = kernels.integrate_interval(self.fol, self.leader, vel, sc.dt, self.h,
                                                          self.kernel_args, self._config.max_substeps,
                                                          threads=self.num_threads)
            self.substeps[:] = substeps  # in place: the lane arrays keep their types (see _compiled)
        if self.robot is not None:
            status = self._integrate_robots(vel)
        lanes = _Lanes(self.fol, self.leader, self.leader_vel, self.t, self.steps, self.h, self.confined,
                       self.substeps, self.target_pos, self.target_vel)
        integrate = self.robot is None and not threaded
        out = _StepArrays(res.obs, res.reward, res.cost, res.terminated, res.truncated, res.reason,
                          res.leader_distance, res.leader_cost)
        self._compiled(_advance, ("advance", integrate), integrate, status, lanes, vel, self._config, pre_pos,
                       pre_vel, phi0, out)
        return res

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_entry_points": {}}  # compiled entry points do not pickle; found again

    def _compiled(self, dispatcher, slot, *args):
        """``dispatcher(*args)``, through its compiled entry point after the first call.

        numba's dispatcher types every argument on every call, and for the nested named tuples
        of the step (its configuration, the lane arrays) that costs about 8 microseconds, more
        than the step itself for one lane. The arguments' types are fixed for an engine and a
        call site (``slot``): its own arrays, fresh arrays of fixed dtypes, contiguous targets.
        So after the first call, which compiles or loads the code, the engine calls the compiled
        overload for those types directly.
        """
        fast = self._entry_points.get(slot)
        if fast is not None:
            return fast(*args)
        out = dispatcher(*args)
        if hasattr(dispatcher, "overloads"):  # a plain function under NUMBA_DISABLE_JIT=1
            self._entry_points[slot] = dispatcher.overloads[tuple(numba.typeof(a) for a in args)].entry_point
        return out

    def _integrate_robots(self, vel: np.ndarray) -> np.ndarray:
        """The unicycle's own integrator (the rest of the step is shared); returns the lane status."""
        from confine_env.core.unicycle import integrate_robots, robot_velocity

        status = np.zeros(self.num_envs, dtype=np.int8)
        before = (self.robot.copy(), self.robot_held.copy(), self.robot_next_sample.copy())
        integrate_robots(self.robot, np.ascontiguousarray(self.leader[:, 0]), np.ascontiguousarray(vel[:, 0]),
                         self.t, self.scenario.dt, self.robot_held, self.robot_next_sample, self._robot_args)
        bad = ~np.all(np.isfinite(self.robot), axis=(0, 1))
        if bad.any():  # fixed-step RK4 overflowed: keep the lane's state, end its episode
            self.robot[..., bad], self.robot_held[:, bad] = before[0][..., bad], before[1][:, bad]
            self.robot_next_sample[bad] = before[2][bad]
            status[bad] = kernels.STATUS_FAILED
        self.fol[0:2] = self.robot[0:2]
        self.fol[2:4] = robot_velocity(self.robot, self._robot_args)
        return status

    # ------------------------------------------------------------ read-outs
    def observation_space(self) -> spaces.Box:
        """One agent's observation space for this engine's encoding."""
        return observation_space(self.n_followers, self.n_leaders, self._config.scales.slots)

    def observe(self) -> np.ndarray:
        """Every agent's observation, ``(B, M, D)`` float32 (agent 0 is the single env's)."""
        out = np.empty((self.num_envs, self.n_leaders, self.obs_size), dtype=np.float32)
        self._compiled(encode_agents_into, "observe", self.fol, self.leader, self.leader_vel, self.target_pos,
                       self.target_vel, self._config.scales, out)
        return out

    def state(self) -> np.ndarray:
        """The global state of each lane, ``(B, S)`` float32 (see :mod:`confine_env.core.observations`)."""
        out = np.empty((self.num_envs, self.state_size), dtype=np.float32)
        encode_state_into(self.fol, self.leader, self.leader_vel, self.target_pos, self.target_vel,
                          self._config.scales, out)
        return out

    def infos(self, lane: int | None = None) -> dict:
        """The ``info`` of every lane (fresh arrays, leading size B) or, for ``lane``, of that lane
        alone (arrays without the lane axis, Python scalars). Keys :data:`INFO_KEYS`: raw physical
        state, the Definition's status and the last step's outcome."""
        if lane is not None:
            return self.lane_info(lane)
        leader, leader_vel = (self.leader[:, 0], self.leader_vel[:, 0]) if self.n_leaders == 1 else \
            (self.leader, self.leader_vel)
        return {
            "t": self.t.copy(),
            "followers": self.fol.T.copy(),  # (B, N, 4), absolute [x, y, vx, vy]
            "leader": leader.T.copy(),
            "leader_velocity": leader_vel.T.copy(),
            "target": self.target_pos.T.copy(),
            "confined": self.confined.copy(),
            "cost": self.cost.copy(),
            "leader_distance": self.leader_distance.copy(),
            "termination_reason": self.reason.astype(np.int64),
            "substeps": self.substeps.copy(),
        }

    def lane_info(self, lane: int) -> dict:
        """The ``info`` of one lane (the single env's, on every step: written out key by key, it
        costs a fifth less than slicing the batch's)."""
        one = self.n_leaders == 1
        return {
            "t": self.t[lane].item(),
            "followers": self.fol[:, :, lane].T.copy(),  # (N, 4), absolute [x, y, vx, vy]
            "leader": self.leader[:, 0, lane].copy() if one else self.leader[:, :, lane].T.copy(),
            "leader_velocity": self.leader_vel[:, 0, lane].copy() if one else self.leader_vel[:, :, lane].T.copy(),
            "target": self.target_pos[:, lane].copy(),
            "confined": self.confined[lane].item(),
            "cost": self.cost[lane].item(),
            "leader_distance": self.leader_distance[lane].item(),
            "termination_reason": int(self.reason[lane]),
            "substeps": self.substeps[lane].item(),
        }


@numba.njit(cache=True, nogil=True)
def _leader_velocity(action, base, steps, residual_scale, vmax, vel):
    """Applied leader velocities ``(2, M, B)`` from actions ``(B, M, 2)``: clipped to [-1, 1] (the
    nearest admissible action) and, in residual mode (``base`` ``(steps, M, 2)`` non-empty), added
    to the open-loop action of each lane's step and clipped again; then scaled by ``leader_max_speed``.
    Returns the number of NaN entries of ``action`` (a NaN has no nearest admissible action: the
    caller refuses it; +-inf clip to the bound)."""
    last = base.shape[0] - 1
    nan = 0
    for b in range(action.shape[0]):
        for j in range(action.shape[1]):
            for c in range(2):
                x = action[b, j, c]
                nan += x != x
                a = min(1.0, max(-1.0, x))
                if last >= 0:
                    a = min(1.0, max(-1.0, base[min(steps[b], last), j, c] + residual_scale * a))
                vel[c, j, b] = a * vmax
    return nan


def _nan_action_message(action: np.ndarray) -> str:
    lanes = np.flatnonzero(np.isnan(action).any(axis=(1, 2)))
    return (f"action has NaN in {lanes.size} of {action.shape[0]} lanes (the first: {lanes[:8].tolist()}); a NaN "
            "has no nearest admissible action (+-inf are clipped to the speed bound): nothing was stepped")


@numba.njit(cache=True, nogil=True)
def _advance(integrate, status, lanes, vel, config, pre_pos, pre_vel, phi0, out):  # noqa: PLR0913 (compiled: flat arguments)
    """One control step for every lane: physics, then target, outcome and observation, fused,
    into ``out`` (:class:`_StepArrays`); ``phi0`` is the shaping potential at the step's start."""
    fol, leader, t, T = lanes.fol, lanes.leader, lanes.t, config.T
    B = fol.shape[2]
    M = leader.shape[1]
    rel0 = np.empty((2, M, B))
    for j in range(M):
        for b in range(B):
            rel0[0, j, b] = leader[0, j, b] - lanes.target_pos[0, b]
            rel0[1, j, b] = leader[1, j, b] - lanes.target_pos[1, b]
    if integrate:  # point-mass followers (eq:MainSys); a unicycle was integrated by the caller
        kernels.integrate_into(kernels.IntervalArrays(fol, leader, vel, lanes.h, status, lanes.substeps), config.dt,
                               config.kernel, config.max_substeps)
    theta = np.empty(B)
    for b in range(B):
        if status[b] == kernels.STATUS_OK:
            t[b] += config.dt
            for j in range(M):
                for c in range(2):
                    leader[c, j, b] += vel[c, j, b] * config.dt
                    lanes.leader_vel[c, j, b] = vel[c, j, b]
        lanes.steps[b] += 1
        theta[b] = t[b] / T
    pos, tv = pre_pos, pre_vel
    if config.use_series:
        pos = np.empty((2, B))
        tv = np.empty((2, B))
        eval_series(theta, config.series, pos, tv)
    for b in range(B):
        if status[b] == kernels.STATUS_OK:
            for c in range(2):
                lanes.target_pos[c, b] = pos[c, b]
                lanes.target_vel[c, b] = tv[c, b] / T
    escaped = np.empty(B, dtype=np.bool_)
    outside = np.empty(B, dtype=np.bool_)
    leashed = np.empty(B, dtype=np.bool_)
    rewards.step_outcome(fol, rel0, leader, lanes.target_pos, config.reward,
                         rewards.OutcomeArrays(out.reward, out.cost, lanes.confined, escaped, outside,
                                               out.leader_distance, out.leader_cost, leashed))
    stop_at_keepout = config.reward.terminate_on_keepout
    for b in range(B):
        if status[b] != kernels.STATUS_OK:
            out.reason[b] = REASON_INTEGRATION
        elif escaped[b]:
            out.reason[b] = REASON_ESCAPED
        elif config.reward.terminate_on_violation and (not lanes.confined[b] if stop_at_keepout else outside[b]):
            out.reason[b] = REASON_VIOLATED
        elif config.reward.terminate_on_leash and leashed[b]:
            out.reason[b] = REASON_LEASH
        else:
            out.reason[b] = REASON_NONE
        out.terminated[b] = out.reason[b] != REASON_NONE
        out.truncated[b] = lanes.steps[b] >= config.max_steps
        if config.reward.shaping_weight > 0.0:  # gamma Phi(s') - Phi(s), with Phi = 0 where the episode terminates
            phi1 = 0.0 if out.terminated[b] else rewards.lane_potential(fol, lanes.target_pos, b, config.reward)
            out.reward[b] += config.reward.shaping_gamma * phi1 - phi0[b]
    encode_agents_into(fol, leader, lanes.leader_vel, lanes.target_pos, lanes.target_vel, config.scales, out.obs)
