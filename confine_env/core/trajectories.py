"""Target trajectories gamma(theta), theta = t / T in [0, 1].

A trajectory maps the normalised time ``theta`` to a position ``gamma(theta)`` and gives its
derivative ``dgamma/dtheta``. The target's velocity in physical time is ``dgamma/dtheta / T``
(the ``delta * gammadot(delta t)`` term of eq:MainContr, with ``delta = 1 / T``).

Every method takes ``theta`` as an array of shape ``(B,)`` and returns ``(2, B)``, so that a batch
of episodes at different times is evaluated in one call.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np
from scipy.interpolate import CubicSpline

_jit = numba.njit(cache=True)

__all__ = [
    "Trajectory",
    "Series",
    "NO_SERIES",
    "eval_series",
    "TrigSeries",
    "Circle",
    "Case2Curve",
    "Line",
    "Waypoints",
    "FunctionTrajectory",
]


class Trajectory:
    """Interface: ``position(theta)`` and ``derivative(theta)``, both ``(B,) -> (2, B)``."""

    def position(self, theta: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def derivative(self, theta: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def series(self) -> Series | None:
        """The trajectory's :class:`Series` coefficients, or ``None`` if it has none.

        Trajectories with a series are evaluated inside the compiled step; the others are called
        from Python once per step.
        """
        return None


class Series(NamedTuple):
    """Coefficients of ``gamma_c(theta) = offset_c + slope_c theta + sum_j (C_cj cos(w_j theta) +
    S_cj sin(w_j theta))`` (a named tuple, so compiled code reads it by name)."""

    offset: np.ndarray  # (2,)
    slope: np.ndarray  # (2,)
    cos_amp: np.ndarray  # C, (2, J)
    sin_amp: np.ndarray  # S, (2, J)
    freq: np.ndarray  # w, (J,)


@_jit
def eval_series(theta, series, pos, vel):
    """Positions and ``d gamma / d theta`` ``(2, B)`` of a :class:`Series` at ``theta`` ``(B,)``."""
    for b in range(theta.shape[0]):
        th = theta[b]
        px = series.offset[0] + series.slope[0] * th
        py = series.offset[1] + series.slope[1] * th
        vx, vy = series.slope[0], series.slope[1]
        for j in range(series.freq.shape[0]):
            w = series.freq[j]
            co = math.cos(w * th)  # shared by both axes: the trigonometry is most of the cost
            si = math.sin(w * th)
            px += series.cos_amp[0, j] * co + series.sin_amp[0, j] * si
            py += series.cos_amp[1, j] * co + series.sin_amp[1, j] * si
            vx += w * (series.sin_amp[0, j] * co - series.cos_amp[0, j] * si)
            vy += w * (series.sin_amp[1, j] * co - series.cos_amp[1, j] * si)
        pos[0, b], pos[1, b] = px, py
        vel[0, b], vel[1, b] = vx, vy


class TrigSeries(Trajectory):
    """Base of the analytic trajectories: a line plus a sum of sinusoids, per axis.

    ``gamma_c(theta) = offset_c + slope_c theta + sum_j (C_cj cos(w_j theta) + S_cj sin(w_j theta))``.
    Subclasses define :meth:`series`; this class evaluates it (the one evaluator, compiled).
    """

    def series(self) -> Series:
        raise NotImplementedError

    def evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        th = np.ascontiguousarray(theta, dtype=float).reshape(-1)
        pos = np.empty((2, th.shape[0]))
        vel = np.empty((2, th.shape[0]))
        eval_series(th, self.series(), pos, vel)
        return pos, vel

    def position(self, theta: np.ndarray) -> np.ndarray:
        return self.evaluate(theta)[0]

    def derivative(self, theta: np.ndarray) -> np.ndarray:
        return self.evaluate(theta)[1]


def _series(offset, slope, cos_amp=(), sin_amp=(), freq=()) -> Series:
    return Series(np.asarray(offset, dtype=float), np.asarray(slope, dtype=float),
                  np.asarray(cos_amp, dtype=float).reshape(2, -1), np.asarray(sin_amp, dtype=float).reshape(2, -1),
                  np.asarray(freq, dtype=float).reshape(-1))


NO_SERIES = _series((0.0, 0.0), (0.0, 0.0))  # stands in where a trajectory has no series


@dataclass(frozen=True)
class Circle(TrigSeries):
    """``gamma(theta) = center + radius [cos(2 pi turns theta + phase), sin(...)]``.

    Case 1 of the paper is ``Circle(radius=2, turns=1)``; the Pheeno experiment's gamma_E is
    ``Circle(radius=67, turns=w_p T / (2 pi))``.
    """

    radius: float = 2.0
    turns: float = 1.0
    center: tuple[float, float] = (0.0, 0.0)
    phase: float = 0.0

    def series(self) -> Series:
        c, s = self.radius * math.cos(self.phase), self.radius * math.sin(self.phase)
        return _series(self.center, (0.0, 0.0), [[c], [s]], [[-s], [c]], [2.0 * math.pi * self.turns])


@dataclass(frozen=True)
class Case2Curve(TrigSeries):
    """The paper's Case 2: ``gamma(theta) = (amplitude cos(2 pi turns theta), 2 pi theta)``."""

    amplitude: float = 10.0
    turns: float = 2.0

    def series(self) -> Series:
        return _series((0.0, 0.0), (0.0, 2.0 * math.pi), [[self.amplitude], [0.0]], [[0.0], [0.0]],
                       [2.0 * math.pi * self.turns])


@dataclass(frozen=True)
class Line(TrigSeries):
    """Straight line from ``start`` (theta = 0) to ``end`` (theta = 1) at constant speed."""

    start: tuple[float, float] = (0.0, 0.0)
    end: tuple[float, float] = (5.0, 0.0)

    def series(self) -> Series:
        s, e = np.asarray(self.start, float), np.asarray(self.end, float)
        return _series(s, e - s)


@dataclass(frozen=True)
class Waypoints(Trajectory):
    """A cubic spline (C2, hence C1) through ``points`` at theta spaced by chord length.

    ``closed=True`` joins the last point to the first with a periodic spline. Beyond [0, 1] the
    spline is extrapolated (periodically when closed).
    """

    points: tuple[tuple[float, float], ...] = ((0.0, 0.0), (2.0, 1.0), (4.0, 0.0))
    closed: bool = False
    _spline: CubicSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2 or not np.all(np.isfinite(pts)):
            raise ValueError(f"points must be a finite (M >= 2, 2) array, got shape {pts.shape}")
        if self.closed:
            pts = np.vstack([pts, pts[:1]])
        chord = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if np.any(chord <= 0):
            raise ValueError("points must not repeat consecutively")
        knots = np.concatenate([[0.0], np.cumsum(chord)]) / chord.sum()
        bc = "periodic" if self.closed else "not-a-knot"
        if not self.closed and len(pts) == 2:
            bc = "natural"
        spline = CubicSpline(knots, pts, axis=0, bc_type=bc, extrapolate="periodic" if self.closed else True)
        object.__setattr__(self, "_spline", spline)

    def position(self, theta: np.ndarray) -> np.ndarray:
        return self._spline(np.asarray(theta, dtype=float)).T

    def derivative(self, theta: np.ndarray) -> np.ndarray:
        return self._spline(np.asarray(theta, dtype=float), 1).T


@dataclass(frozen=True)
class FunctionTrajectory(Trajectory):
    """A user-supplied pair of callables ``position(theta) -> (2,)``, ``derivative(theta) -> (2,)``.

    The callables take a scalar theta. Pass ``vectorized=True`` if they accept a ``(B,)`` array
    and return ``(2, B)``, which is much faster for vector envs.
    """

    position_fn: Callable = field(default=lambda th: (0.0, 0.0))
    derivative_fn: Callable = field(default=lambda th: (0.0, 0.0))
    vectorized: bool = False

    def _call(self, fn: Callable, theta: np.ndarray) -> np.ndarray:
        th = np.asarray(theta, dtype=float)
        if self.vectorized:
            out = np.asarray(fn(th), dtype=float).reshape(2, th.shape[0])
        else:
            out = np.array([np.asarray(fn(float(x)), dtype=float).reshape(2) for x in th]).T
            out = out.reshape(2, th.shape[0])
        if not np.all(np.isfinite(out)):
            raise ValueError("trajectory callable returned a non-finite value")
        return out

    def position(self, theta: np.ndarray) -> np.ndarray:
        return self._call(self.position_fn, theta)

    def derivative(self, theta: np.ndarray) -> np.ndarray:
        return self._call(self.derivative_fn, theta)
