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
control interval; the leader sample is refreshed at substep starts. The repulsion is the one of
:mod:`confine_env.core.kernels` (its ``inv_pow``), not a copy.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from confine_env.core.kernels import R2_FLOOR, KernelParams, inv_pow

__all__ = ["ROBOT_STATE", "robot_args", "integrate_robots", "robot_velocity"]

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


@numba.njit(inline="always", error_model="numpy")
def _robot_rhs(s, lx, ly, A, k, mode, n, alpha, kp, ki, max_turn, min_speed, max_speed, toward_w, out):
    x, y, wx, wy, th, integ = s[0], s[1], s[2], s[3], s[4], s[5]
    dx, dy = x - lx, y - ly
    r2 = max(dx * dx + dy * dy, R2_FLOOR)
    g = A * inv_pow(r2, mode, n, alpha)
    ref = math.atan2(wy, wx) if toward_w else math.atan2(dy, dx)
    e = _wrap(ref - th)
    u = _forward_speed(wx, wy, th, min_speed, max_speed)
    out[0] = u * math.cos(th)
    out[1] = u * math.sin(th)
    out[2] = g * dx - k * wx
    out[3] = g * dy - k * wy
    out[4] = max(-max_turn, min(max_turn, kp * e + ki * integ))
    out[5] = e


@_jit
def _integrate_robots(state, lpos, lvel, t0, dt, held, next_sample, substeps, period,
                      A, k, mode, n, alpha, kp, ki, max_turn, min_speed, max_speed, toward_w):
    N, B = state.shape[1], state.shape[2]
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
                _robot_rhs(s, lx, ly, A, k, mode, n, alpha, kp, ki, max_turn, min_speed, max_speed, toward_w, k1)
                mx, my = lx, ly
                if period <= 0.0:
                    mx, my = lx + lvel[0, b] * 0.5 * h, ly + lvel[1, b] * 0.5 * h
                for c in range(ROBOT_STATE):
                    tmp[c] = s[c] + 0.5 * h * k1[c]
                _robot_rhs(tmp, mx, my, A, k, mode, n, alpha, kp, ki, max_turn, min_speed, max_speed, toward_w, k2)
                for c in range(ROBOT_STATE):
                    tmp[c] = s[c] + 0.5 * h * k2[c]
                _robot_rhs(tmp, mx, my, A, k, mode, n, alpha, kp, ki, max_turn, min_speed, max_speed, toward_w, k3)
                ex, ey = lx, ly
                if period <= 0.0:
                    ex, ey = lx + lvel[0, b] * h, ly + lvel[1, b] * h
                for c in range(ROBOT_STATE):
                    tmp[c] = s[c] + h * k3[c]
                _robot_rhs(tmp, ex, ey, A, k, mode, n, alpha, kp, ki, max_turn, min_speed, max_speed, toward_w, k4)
                for c in range(ROBOT_STATE):
                    state[c, i, b] = s[c] + h / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c])
                state[4, i, b] = _wrap(state[4, i, b])


def robot_args(scenario, kernel_args: KernelParams) -> tuple:
    """The robot kernel's parameters: the physics from ``kernel_args``, the robot's from ``scenario``."""
    p = kernel_args
    A, k, mode, n, alpha = p.A, p.k, p.power_mode, p.power_n, p.alpha
    robot = scenario.robot
    inf = np.inf
    return (int(robot.substeps), float(robot.sensing_period), A, k, mode, n, alpha,
            float(robot.heading_kp), float(robot.heading_ki),
            inf if robot.max_turn_rate is None else float(robot.max_turn_rate),
            float(robot.min_speed),
            inf if robot.max_speed is None else float(robot.max_speed),
            robot.heading_reference == "desired_velocity")


def integrate_robots(state, leader_pos, leader_vel, t0, dt, held, next_sample, args) -> None:
    """Advance robot states ``(6, N, B)`` over one control interval, in place."""
    _integrate_robots(state, leader_pos, leader_vel, t0, float(dt), held, next_sample, *args)


@_jit
def _velocity_into(state, min_speed, max_speed, out):
    for i in range(state.shape[1]):
        for b in range(state.shape[2]):
            u = _forward_speed(state[2, i, b], state[3, i, b], state[4, i, b], min_speed, max_speed)
            out[0, i, b] = u * math.cos(state[4, i, b])
            out[1, i, b] = u * math.sin(state[4, i, b])


def robot_velocity(state: np.ndarray, args: tuple) -> np.ndarray:
    """The robots' actual velocities ``(2, N, B)``: forward speed along the heading."""
    out = np.empty((2, state.shape[1], state.shape[2]))
    _velocity_into(state, args[10], args[11], out)
    return out
