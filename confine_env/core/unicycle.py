"""The differential-drive (unicycle) follower of the paper's robot experiment (Pheeno).

Modelling choices (the paper leaves them open; all are parameters of
:class:`~confine_env.core.params.Scenario`, ``robot_*``):

* **Sensing.** The robot receives the leader's position every ``robot_sensing_period`` (3 Hz in
  the paper) and holds it in between; its own pose is known continuously (a 30 FPS camera).
* **Desired velocity.** The robot runs the holonomic follower law, eq:MainSys, on a virtual
  velocity ``w``: ``dw/dt = A (p - p_l) / |p - p_l|^(2 alpha) - k w`` with its measured position p
  and the held leader position p_l.
* **Heading.** A PI controller turns the robot towards a reference heading ``theta_ref``:
  ``dtheta/dt = clip(Kp e + Ki I, +-robot_max_turn_rate)``, ``e = wrap(theta_ref - theta)``,
  ``dI/dt = e``. ``robot_heading_reference="away_from_leader"`` (the paper's: pointing away
  from the leader) or ``"desired_velocity"`` (pointing along ``w``). Only the second makes the
  robot holonomic in the limit of a fast heading loop: pointing away from the leader, it can
  only move along the leader-robot line.
* **Forward speed.** The projection of ``w`` on the heading, ``u = w . (cos theta, sin theta)``
  (negative: reversing), clipped to ``robot_max_speed``; the motors do not move the robot below
  ``robot_min_speed`` (2 cm/s in the paper): ``|u| < robot_min_speed`` gives ``u = 0``.
* **Gains.** ``Kp = 8 / s``, ``Ki = 16 / s^2``. The heading integrates the turn rate, so with
  the PI the loop ``s^2 + Kp s + Ki`` has a double pole at -4 / s: critically damped (no
  overshoot), a bandwidth twice the fastest rate at which the reference turns (the leader's
  orbit, 2 rad/s in the experiment), and, being type 2, no steady lag behind a reference that
  turns at a constant rate.

State per follower: ``(x, y, w_x, w_y, theta, I)``. The right-hand side is not smooth (deadband,
clipping, sample-and-hold), so it is integrated with fixed-step RK4, ``robot_substeps`` steps per
control interval; the leader sample is refreshed at substep starts. The repulsion is
:func:`confine_env.core.dynamics.repulsion`, the point-mass followers' own (eq:MainSys).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from confine_env.core.dynamics import Force, KernelParams, repulsion

__all__ = ["ROBOT_STATE", "RobotParams", "robot_args", "integrate_robots", "robot_velocity"]

ROBOT_STATE = 6  # x, y, w_x, w_y, theta, I
_jit = numba.njit(cache=True, error_model="numpy", nogil=True)


@numba.njit(inline="always")
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(inline="always")
def _forward_speed(wx, wy, th, min_speed, max_speed):
    u = wx * math.cos(th) + wy * math.sin(th)
    if abs(u) < min_speed:
        return 0.0
    return max(-max_speed, min(max_speed, u))


class RobotParams(NamedTuple):
    """The robot kernel's parameters (scalars only, so the inlined right-hand side takes them freely)."""

    substeps: int  # RK4 steps per control interval
    sensing_period: float  # s between leader samples; <= 0: continuous sensing
    force: Force  # eq:MainSys on the virtual velocity
    heading_kp: float
    heading_ki: float
    max_turn: float  # rad/s (inf: unbounded)
    min_speed: float  # m/s: the motors' deadband
    max_speed: float  # m/s (inf: unbounded)
    toward_w: bool  # heading reference: along w (True) or away from the leader


@numba.njit(inline="always", error_model="numpy")
def _robot_rhs(s, lx, ly, P, out):
    x, y, wx, wy, th, integ = s[0], s[1], s[2], s[3], s[4], s[5]
    F = P.force
    gx, gy = repulsion(x, y, lx, ly, F, F.power_mode)
    ref = math.atan2(wy, wx) if P.toward_w else math.atan2(y - ly, x - lx)
    e = _wrap(ref - th)
    u = _forward_speed(wx, wy, th, P.min_speed, P.max_speed)
    out[0] = u * math.cos(th)
    out[1] = u * math.sin(th)
    out[2] = gx - F.k * wx
    out[3] = gy - F.k * wy
    out[4] = max(-P.max_turn, min(P.max_turn, P.heading_kp * e + P.heading_ki * integ))
    out[5] = e


@_jit
def _integrate_robots(state, lpos, lvel, t0, dt, held, next_sample, P):
    N, B = state.shape[1], state.shape[2]
    substeps, period = P.substeps, P.sensing_period
    h = dt / substeps
    s = np.empty(ROBOT_STATE)
    tmp = np.empty(ROBOT_STATE)
    k1, k2, k3, k4 = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    for b in range(B):
        for j in range(substeps):
            ts = j * h
            if t0[b] + ts >= next_sample[b] - 1e-12 * dt:  # a new leader sample reaches the robot
                held[0, b] = lpos[0, b] + lvel[0, b] * ts
                held[1, b] = lpos[1, b] + lvel[1, b] * ts
                next_sample[b] = t0[b] + ts + period if period > 0.0 else -np.inf
            lx, ly = held[0, b], held[1, b]
            if period <= 0.0:  # continuous sensing: the leader at the stage times
                lx, ly = lpos[0, b] + lvel[0, b] * ts, lpos[1, b] + lvel[1, b] * ts
            for i in range(N):
                for c in range(ROBOT_STATE):
                    s[c] = state[c, i, b]
                # RK4; with continuous sensing the leader moves within the substep
                _robot_rhs(s, lx, ly, P, k1)
                mx, my = lx, ly
                if period <= 0.0:
                    mx, my = lx + lvel[0, b] * 0.5 * h, ly + lvel[1, b] * 0.5 * h
                for c in range(ROBOT_STATE):
                    tmp[c] = s[c] + 0.5 * h * k1[c]
                _robot_rhs(tmp, mx, my, P, k2)
                for c in range(ROBOT_STATE):
                    tmp[c] = s[c] + 0.5 * h * k2[c]
                _robot_rhs(tmp, mx, my, P, k3)
                ex, ey = lx, ly
                if period <= 0.0:
                    ex, ey = lx + lvel[0, b] * h, ly + lvel[1, b] * h
                for c in range(ROBOT_STATE):
                    tmp[c] = s[c] + h * k3[c]
                _robot_rhs(tmp, ex, ey, P, k4)
                for c in range(ROBOT_STATE):
                    state[c, i, b] = s[c] + h / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c])
                state[4, i, b] = _wrap(state[4, i, b])


def robot_args(scenario, kernel_args: KernelParams) -> RobotParams:
    """The robot kernel's parameters: the physics from ``kernel_args``, the robot's from ``scenario``."""
    p = kernel_args
    robot = scenario.robot
    return RobotParams(substeps=int(robot.substeps), sensing_period=float(robot.sensing_period),
                       force=Force(p.A, p.k, p.power_mode, p.power_n, p.alpha),
                       heading_kp=float(robot.heading_kp), heading_ki=float(robot.heading_ki),
                       max_turn=np.inf if robot.max_turn_rate is None else float(robot.max_turn_rate),
                       min_speed=float(robot.min_speed),
                       max_speed=np.inf if robot.max_speed is None else float(robot.max_speed),
                       toward_w=robot.heading_reference == "desired_velocity")


def integrate_robots(state, leader_pos, leader_vel, t0, dt, held, next_sample, args: RobotParams) -> None:
    """Advance robot states ``(6, N, B)`` over one control interval, in place."""
    _integrate_robots(state, leader_pos, leader_vel, t0, float(dt), held, next_sample, args)


@_jit
def _velocity_into(state, min_speed, max_speed, out):
    for i in range(state.shape[1]):
        for b in range(state.shape[2]):
            u = _forward_speed(state[2, i, b], state[3, i, b], state[4, i, b], min_speed, max_speed)
            out[0, i, b] = u * math.cos(state[4, i, b])
            out[1, i, b] = u * math.sin(state[4, i, b])


def robot_velocity(state: np.ndarray, args: RobotParams) -> np.ndarray:
    """The robots' actual velocities ``(2, N, B)``: forward speed along the heading."""
    out = np.empty((2, state.shape[1], state.shape[2]))
    _velocity_into(state, args.min_speed, args.max_speed, out)
    return out
