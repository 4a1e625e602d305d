"""``BatchEngine``: B independent episodes of one scenario, stepped together.

The single env is ``BatchEngine(num_envs=1)``, the vector env uses ``num_envs=B`` and the
analysis tools drive it directly. The physics is in :mod:`confine_env.kernels`, the observation
in :mod:`confine_env.observations` and the reward in :mod:`confine_env.rewards`; this class only
holds the state and calls them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from confine_env import kernels, rewards
from confine_env.observations import ENCODINGS, encode_into, encoding_constants, observation_size
from confine_env.params import Scenario, check_range
from confine_env.trajectories import _eval_series

__all__ = ["BatchEngine", "StepResult", "REASONS", "check_action", "sample_followers"]

REASON_NONE, REASON_ESCAPED, REASON_INTEGRATION, REASON_VIOLATED = 0, 1, 2, 3
REASONS = {REASON_NONE: None, REASON_ESCAPED: "follower_escaped", REASON_INTEGRATION: "integration_failed",
           REASON_VIOLATED: "confinement_violated"}
_OPTION_KEYS = ("followers", "leader", "init_radius")


@dataclass
class StepResult:
    """Per-lane results of one batched step (all arrays of leading size B)."""

    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    cost: np.ndarray
    reason: np.ndarray
    leader_distance: np.ndarray
    leader_cost: np.ndarray  # (M, B): each leader's keep-out cost


def sample_followers(rng: np.random.Generator, n: int, radius: float, center: np.ndarray) -> np.ndarray:
    """``(N, 4)`` absolute states drawn uniformly from the 4-ball of ``radius`` about
    ``(center, 0, 0)`` (PAPER-NOTES, errata 4 and 5)."""
    g = rng.standard_normal((n, 4))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    r = radius * rng.random(n) ** 0.25
    states = g * r[:, None]
    states[:, 0:2] += center
    return states


class BatchEngine:
    """Batched state, reset and step. Not a Gymnasium env itself: the envs wrap it."""

    def __init__(self, scenario: Scenario, num_envs: int = 1, encoding: str = "plain", num_threads: int = 1):
        if encoding not in ENCODINGS:
            raise ValueError(f"observation_encoding must be one of {ENCODINGS}, got {encoding!r}")
        check_range("num_envs", num_envs, 1, None, integer=True)
        check_range("num_threads", num_threads, 1, 256, integer=True)
        self.num_threads = int(num_threads)
        self.scenario = scenario
        self.encoding = encoding
        self.num_envs = int(num_envs)
        n, b = scenario.n_followers, self.num_envs
        self.n_followers = n
        self.obs_size = observation_size(n)
        self.kernel_args = kernels.kernel_args(scenario.physics, n, scenario.rtol, scenario.atol)
        self.fol = np.zeros((4, n, b))
        self.n_leaders = m = scenario.n_leaders
        self.leader = np.zeros((2, m, b))  # (x, y) of each leader j in each lane
        self.leader_vel = np.zeros((2, m, b))
        self.t = np.zeros(b)
        self.steps = np.zeros(b, dtype=np.int64)
        self.h = np.full(b, scenario.dt)
        self.confined = np.ones(b, dtype=bool)
        self.substeps = np.zeros(b, dtype=np.int64)
        self.target_pos = np.zeros((2, b))
        self.target_vel = np.zeros((2, b))
        self._series = scenario.trajectory.series()
        self._no_series = (np.zeros(2), np.zeros(2), np.zeros((2, 0)), np.zeros((2, 0)), np.zeros(0))
        self._empty = np.zeros((2, b))
        self._reward_args = (float(scenario.physics.R), float(scenario.outside_penalty),
                             float(scenario.keepout_penalty), float(scenario.escape_factor),
                             float(scenario.tracking_penalty), bool(scenario.terminate_on_violation))
        self._obs_args = (*encoding_constants(scenario), encoding == "sorted")
        self.robot = None
        if scenario.follower_model == "unicycle":
            from confine_env import unicycle

            self._robot_args = unicycle.robot_args(scenario, self.kernel_args)
            self.robot = np.zeros((unicycle.ROBOT_STATE, n, b))
            self.robot_held = np.zeros((2, b))  # the leader position the robot last received
            self.robot_next_sample = np.zeros(b)
        self._base_actions = None
        self._no_base = np.zeros((0, scenario.n_leaders, 2))
        self._max_steps = scenario.max_steps
        if scenario.residual is not None:
            from confine_env.open_loop import open_loop_actions

            # the phased open-loop leaders (leader j at phase phi + 2 pi j / M): (steps, M, 2)
            phases = scenario.leader_start_phase + 2.0 * math.pi * np.arange(self.n_leaders) / self.n_leaders
            self._base_actions = np.stack([open_loop_actions(scenario, phase=float(p), direction=scenario.residual)
                                           for p in phases], axis=1)

    def take(self, lanes: np.ndarray) -> BatchEngine:
        """A new engine holding only ``lanes`` (same scenario), their states copied."""
        lanes = np.asarray(lanes, dtype=np.int64)
        new = BatchEngine(self.scenario, max(1, len(lanes)), self.encoding, self.num_threads)
        new._base_actions = self._base_actions
        for name in ("fol", "leader", "leader_vel", "target_pos", "target_vel"):
            setattr(new, name, np.ascontiguousarray(getattr(self, name)[..., lanes]))
        for name in ("t", "steps", "h", "confined", "substeps"):
            setattr(new, name, getattr(self, name)[lanes].copy())
        if self.robot is not None:
            new.robot = np.ascontiguousarray(self.robot[..., lanes])
            new.robot_held = np.ascontiguousarray(self.robot_held[:, lanes])
            new.robot_next_sample = self.robot_next_sample[lanes].copy()
        return new

    # ----------------------------------------------------------------- target
    def target(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Target position and velocity ``(2, B)`` at times ``t``."""
        sc = self.scenario
        theta = t / sc.T
        return sc.trajectory.position(theta), sc.trajectory.derivative(theta) / sc.T

    # ------------------------------------------------------------------ reset
    def initial_state(self, rng: np.random.Generator, options: dict | None) -> tuple[np.ndarray, np.ndarray]:
        """Draw (or take from ``options``) one episode's ``(N, 4)`` followers and its leaders,
        ``(2,)`` for one and ``(M, 2)`` for several (leader j at phase ``leader_start_phase + 2 pi
        j / M`` on the orbit)."""
        sc = self.scenario
        options = {} if options is None else dict(options)
        unknown = set(options) - set(_OPTION_KEYS)
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; accepted: {list(_OPTION_KEYS)}")
        center = sc.trajectory.position(np.zeros(1))[:, 0]
        radius = options.get("init_radius", sc.init_radius)
        check_range("options['init_radius']", radius, 0.0, None)
        followers = sample_followers(rng, self.n_followers, float(radius), center)
        phase = sc.leader_start_phase
        if phase is None:
            phase = rng.uniform(0.0, 2.0 * math.pi)
        phases = phase + 2.0 * math.pi * np.arange(self.n_leaders) / self.n_leaders
        leader = center + sc.orbit_radius * np.stack([np.cos(phases), np.sin(phases)], axis=1)
        if options.get("followers") is not None:
            followers = _as_finite(options["followers"], (self.n_followers, 4), "options['followers']").copy()
        if options.get("leader") is not None:
            shape = (2,) if self.n_leaders == 1 else (self.n_leaders, 2)
            leader = _as_finite(options["leader"], shape, "options['leader']").reshape(self.n_leaders, 2).copy()
        gaps = followers[:, None, 0:2] - leader[None, :, :]
        if np.any(np.hypot(gaps[..., 0], gaps[..., 1]) <= 0.0):
            raise ValueError("options: a follower may not start exactly on a leader")
        return followers, (leader[0] if self.n_leaders == 1 else leader)

    def reset_lane(self, lane: int, followers: np.ndarray, leader: np.ndarray) -> None:
        leader = np.asarray(leader, dtype=float).reshape(self.n_leaders, 2)
        self.fol[:, :, lane] = followers.T
        self.leader[:, :, lane] = leader.T
        if self.robot is not None:  # heading away from the leader, PI integrator empty
            away = followers[:, 0:2] - leader[0]
            self.robot[0:4, :, lane] = followers.T
            self.robot[4, :, lane] = np.arctan2(away[:, 1], away[:, 0])
            self.robot[5, :, lane] = 0.0
            self.robot_held[:, lane] = leader[0]
            self.robot_next_sample[lane] = 0.0
            from confine_env.unicycle import robot_velocity

            self.fol[2:4, :, lane] = robot_velocity(self.robot[:, :, lane : lane + 1], self._robot_args)[:, :, 0]
        self.leader_vel[:, :, lane] = 0.0
        self.t[lane] = 0.0
        self.steps[lane] = 0
        self.h[lane] = self.scenario.dt
        self.substeps[lane] = 0
        pos, vel = self.target(self.t[lane : lane + 1])
        self.target_pos[:, lane] = pos[:, 0]
        self.target_vel[:, lane] = vel[:, 0]
        R = self.scenario.physics.R
        d = np.hypot(*(followers[:, 0:2] - pos[:, 0]).T)
        keep_out = np.hypot(*(leader - pos[:, 0]).T)
        self.confined[lane] = bool(np.all(d < R) and np.all(keep_out >= R))

    # ------------------------------------------------------------------- step
    def step(self, action: np.ndarray) -> StepResult:
        """Advance every lane by one control interval. ``action`` is ``(B, 2)`` and finite;
        components are clipped to [-1, 1] (the nearest admissible action)."""
        sc = self.scenario
        b = self.num_envs
        vel = np.empty((2, self.n_leaders, b))
        base = self._no_base if self._base_actions is None else self._base_actions
        _leader_velocity(np.asarray(action).reshape(b, self.n_leaders, 2), base, self.steps, sc.residual_scale,
                         sc.leader_max_speed, vel)
        res = StepResult(np.empty((b, self.obs_size), dtype=np.float32), np.empty(b), np.empty(b, dtype=bool),
                         np.empty(b, dtype=bool), np.empty(b), np.empty(b, dtype=np.int8), np.empty(b),
                         np.empty((self.n_leaders, b)))
        if self._series is None:  # a Python trajectory: evaluate it at the step's end first
            theta = (self.t + sc.dt) / sc.T
            pre_pos, pre_vel = sc.trajectory.position(theta), sc.trajectory.derivative(theta)
        else:
            pre_pos = pre_vel = self._empty
        series = self._series or self._no_series
        status = np.zeros(b, dtype=np.int8)
        threaded = self.robot is None and self.num_threads > 1
        if threaded:  # the same kernel, its lane blocks shared among threads (opt-in)
            status, self.substeps = kernels.integrate_interval(self.fol, self.leader, vel, sc.dt, self.h,
                                                               self.kernel_args, threads=self.num_threads)
        if self.robot is not None:  # the unicycle's own integrator; the rest of the step is shared
            from confine_env.unicycle import integrate_robots, robot_velocity

            before = (self.robot.copy(), self.robot_held.copy(), self.robot_next_sample.copy())
            integrate_robots(self.robot, np.ascontiguousarray(self.leader[:, 0]), np.ascontiguousarray(vel[:, 0]),
                             self.t, sc.dt, self.robot_held,
                             self.robot_next_sample, self._robot_args)
            bad = ~np.all(np.isfinite(self.robot), axis=(0, 1))
            if bad.any():  # fixed-step RK4 overflowed: keep the lane's state, end its episode
                self.robot[..., bad], self.robot_held[:, bad] = before[0][..., bad], before[1][:, bad]
                self.robot_next_sample[bad] = before[2][bad]
                status[bad] = kernels.STATUS_FAILED
            self.fol[0:2] = self.robot[0:2]
            self.fol[2:4] = robot_velocity(self.robot, self._robot_args)
        _advance(self.robot is None and not threaded, status, self.fol, self.leader, self.leader_vel, vel, self.t,
                 self.steps,
                 self.h, self.confined, self.target_pos, self.target_vel, self.substeps,
                 sc.dt, self._max_steps, self.kernel_args, self._series is not None, series, sc.T,
                 pre_pos, pre_vel, self._reward_args, self._obs_args,
                 res.obs, res.reward, res.cost, res.terminated, res.truncated, res.reason, res.leader_distance,
                 res.leader_cost)
        return res

    def observe(self) -> np.ndarray:
        out = np.empty((self.num_envs, self.obs_size), dtype=np.float32)
        encode_into(self.fol, self.leader[:, 0], self.leader_vel[:, 0], self.target_pos, self.target_vel,
                    *self._obs_args, out)
        return out

    def lane_info(self, lane: int, cost: float = 0.0, reason: int = REASON_NONE,
                  leader_distance: float | None = None) -> dict:
        """The ``info`` dict of one lane: raw physical state and the Definition's status."""
        if leader_distance is None:
            gaps = self.leader[:, :, lane] - self.target_pos[:, lane : lane + 1]
            leader_distance = float(np.min(np.hypot(gaps[0], gaps[1])))
        leader = self.leader[:, :, lane].T.copy()  # (M, 2); (2,) for one leader
        leader_vel = self.leader_vel[:, :, lane].T.copy()
        if self.n_leaders == 1:
            leader, leader_vel = leader[0], leader_vel[0]
        return {
            "t": float(self.t[lane]),
            "followers": self.fol[:, :, lane].T.copy(),
            "leader": leader,
            "leader_velocity": leader_vel,
            "target": self.target_pos[:, lane].copy(),
            "confined": bool(self.confined[lane]),
            "cost": float(cost),
            "leader_distance": float(leader_distance),
            "termination_reason": REASONS[int(reason)],
            "substeps": int(self.substeps[lane]),
        }


@numba.njit(cache=True, nogil=True)
def _leader_velocity(action, base, steps, residual_scale, vmax, vel):
    """Applied leader velocities ``(2, M, B)`` from actions ``(B, M, 2)``: clipped to [-1, 1] (the
    nearest admissible action) and, in residual mode (``base`` ``(steps, M, 2)`` non-empty), added
    to the open-loop action of each lane's step and clipped again; then scaled by ``leader_max_speed``."""
    last = base.shape[0] - 1
    for b in range(action.shape[0]):
        for j in range(action.shape[1]):
            for c in range(2):
                a = min(1.0, max(-1.0, action[b, j, c]))
                if last >= 0:
                    a = min(1.0, max(-1.0, base[min(steps[b], last), j, c] + residual_scale * a))
                vel[c, j, b] = a * vmax


@numba.njit(cache=True, nogil=True)
def _advance(integrate, status, fol, leader, leader_vel, vel, t, steps, h, confined, target_pos, target_vel, substeps,
             dt, max_steps, kargs, use_series, series, T, pre_pos, pre_vel, reward_args, obs_args,
             obs, reward, cost, terminated, truncated, reason, leader_distance, leader_cost):
    """One control step for every lane: physics, then target, outcome and observation, fused."""
    B = fol.shape[2]
    M = leader.shape[1]
    rel0 = np.empty((2, M, B))
    for j in range(M):
        for b in range(B):
            rel0[0, j, b] = leader[0, j, b] - target_pos[0, b]
            rel0[1, j, b] = leader[1, j, b] - target_pos[1, b]
    if integrate:  # point-mass followers (eq:MainSys); a unicycle was integrated by the caller
        kernels.integrate_into(fol, leader, vel, dt, h, kargs, status, substeps)
    theta = np.empty(B)
    for b in range(B):
        ok = status[b] == kernels.STATUS_OK
        if ok:
            t[b] += dt
            for j in range(M):
                for c in range(2):
                    leader[c, j, b] += vel[c, j, b] * dt
                    leader_vel[c, j, b] = vel[c, j, b]
        steps[b] += 1
        theta[b] = t[b] / T
    if use_series:
        pos = np.empty((2, B))
        tv = np.empty((2, B))
        _eval_series(theta, series[0], series[1], series[2], series[3], series[4], pos, tv)
    else:
        pos = pre_pos
        tv = pre_vel
    for b in range(B):
        if status[b] == kernels.STATUS_OK:
            for c in range(2):
                target_pos[c, b] = pos[c, b]
                target_vel[c, b] = tv[c, b] / T
    escaped = np.empty(B, dtype=np.bool_)
    rewards.step_outcome(fol, rel0, leader, target_pos, reward_args[0], reward_args[1], reward_args[2],
                         reward_args[3], reward_args[4], reward, cost, confined, escaped, leader_distance,
                         leader_cost)
    for b in range(B):
        if status[b] != kernels.STATUS_OK:
            reason[b] = REASON_INTEGRATION
        elif escaped[b]:
            reason[b] = REASON_ESCAPED
        elif reward_args[5] and not confined[b]:
            reason[b] = REASON_VIOLATED
        else:
            reason[b] = REASON_NONE
        terminated[b] = reason[b] != REASON_NONE
        truncated[b] = steps[b] >= max_steps
    encode_into(fol, leader[:, 0], leader_vel[:, 0], target_pos, target_vel, obs_args[0], obs_args[1],
                obs_args[2], obs_args[3], obs)


def _as_finite(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``value`` as a float64 array of ``shape``; ``ValueError`` naming ``name`` otherwise."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a float array of shape {shape}, got {value!r}") from exc
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite (no NaN or inf), got {arr}")
    return arr


def check_action(action, shape: tuple[int, ...]) -> np.ndarray:
    """The action as float64 of ``shape``; ``ValueError`` if its shape is wrong or it is not finite."""
    return _as_finite(action, shape, "action")
