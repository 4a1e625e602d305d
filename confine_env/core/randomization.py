"""Domain randomisation: scenarios drawn per episode from documented ranges, reproducibly.

:func:`draw_scenario` turns a base scenario (Case 1 by default), a :class:`Randomization` and a
generator into a new scenario: the target path from a family (circles of other radii, straight
lines, C2 splines through random waypoints) at a drawn speed, the physics (A, k, alpha scaled or
drawn), the follower count and the initial ball. The same generator state gives the same
scenario, so an env seeded with ``reset(seed=s)`` replays its randomised episodes exactly.

The single env takes ``randomization=`` (:class:`~confine_env.envs.single.ConfineEnv`: a new scenario at
every reset, drawn from ``self.np_random``), and training runs use
:class:`~confine_env.wrappers.sb3.RandomizedSB3VecEnv` (groups of lanes, each group a drawn
scenario, redrawn at a fixed period).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from confine_env.core.params import Scenario, check_range
from confine_env.core.trajectories import Circle, Line, Waypoints

__all__ = ["Randomization", "draw_scenario", "randomized_slots", "TARGET_FAMILIES", "RANDOMIZED_KEYWORDS"]

TARGET_FAMILIES = ("circle", "line", "spline")
RANDOMIZED_KEYWORDS = ("trajectory", "A", "k", "alpha", "n_followers", "init_radius")  # what a draw sets


def _check_interval(name: str, value, low=None, high=None, integer: bool = False) -> tuple:
    if not (isinstance(value, (tuple, list)) and len(value) == 2):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}")
    for v in value:
        check_range(name, v, low, high, integer=integer)
    if value[0] > value[1]:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    return (int(value[0]), int(value[1])) if integer else (float(value[0]), float(value[1]))


@dataclass(frozen=True)
class Randomization:
    """Ranges of the per-episode draws (each uniform on its interval unless said otherwise).

    Attributes:
        target_speed: the target's mean speed as a multiple of the base scenario's
            (Case 1: ``4 pi / (40 pi) = 0.1`` length/time) [-]. 0 is a target at rest.
        families: target path families to draw from, with equal probability: ``"circle"``
            (radius drawn from ``circle_radius``, centred so that it passes through the start),
            ``"line"`` (a random direction), ``"spline"`` (a C2 spline through ``waypoints``
            points, a random walk with turns of at most 90 degrees).
        circle_radius: radius of a drawn circle [length].
        waypoints: number of waypoints of a drawn spline [-].
        A_scale: the repulsion gain A as a multiple of the base scenario's [-].
        k_scale: the damping k as a multiple of the base scenario's [-].
        alpha: the repulsion exponent alpha [-].
        n_followers: the follower count N, an integer uniform on the closed interval [-].
        init_radius: radius r of the initial 4-ball [length, length / time].
    """

    target_speed: tuple[float, float] = (0.0, 4.0)
    families: tuple[str, ...] = TARGET_FAMILIES
    circle_radius: tuple[float, float] = (1.0, 4.0)
    waypoints: int = 6
    A_scale: tuple[float, float] = (0.5, 2.0)
    k_scale: tuple[float, float] = (0.5, 2.0)
    alpha: tuple[float, float] = (6.0, 12.0)
    n_followers: tuple[int, int] = (1, 10)
    init_radius: tuple[float, float] = (0.05, 0.3)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "target_speed", _check_interval("target_speed", self.target_speed, 0.0, 100.0))
        set_(self, "circle_radius", _check_interval("circle_radius", self.circle_radius, 1e-6, None))
        set_(self, "A_scale", _check_interval("A_scale", self.A_scale, 1e-6, None))
        set_(self, "k_scale", _check_interval("k_scale", self.k_scale, 0.0, None))
        set_(self, "alpha", _check_interval("alpha", self.alpha, 1.0 + 1e-9, 50.0))
        set_(self, "n_followers", _check_interval("n_followers", self.n_followers, 1, 10_000, integer=True))
        set_(self, "init_radius", _check_interval("init_radius", self.init_radius, 0.0, None))
        check_range("waypoints", self.waypoints, 2, 1000, integer=True)
        families = tuple(self.families)
        if not families or any(f not in TARGET_FAMILIES for f in families):
            raise ValueError(f"families must be a non-empty subset of {TARGET_FAMILIES}, got {self.families!r}")
        set_(self, "families", families)

    @classmethod
    def from_options(cls, options: Randomization | dict | bool | None) -> Randomization | None:
        """``None``/``False``: no randomisation; ``True``: the defaults; a mapping: fields to change."""
        if options is None or options is False:
            return None
        if options is True:
            return cls()
        if isinstance(options, cls):
            return options
        if isinstance(options, dict):
            return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in options.items()})
        raise ValueError(f"randomization must be None, True, a dict of Randomization fields or a Randomization, "
                         f"got {options!r}")


def randomized_slots(randomization: Randomization, overrides: dict, encoding: str,
                     max_followers: int | None) -> int:
    """The follower slots of a randomised env's observation (``max_followers``, default the largest
    N drawn); ``ValueError`` for an encoding other than ``"set"`` or an override the draw sets."""
    if encoding != "set":
        raise ValueError(f"randomization needs observation_encoding='set' (N is drawn), got {encoding!r}")
    clash = sorted(set(overrides) & set(RANDOMIZED_KEYWORDS))
    if clash:
        raise ValueError(f"{clash} are drawn by the randomisation; set their ranges in randomization= instead")
    return int(max_followers or randomization.n_followers[1])


def _mean_speed(scenario: Scenario) -> float:
    """The base target's mean speed: the mean of |gamma'(theta)| / T (exact for a circle or a line)."""
    theta = (np.arange(1024) + 0.5) / 1024
    return float(np.hypot(*scenario.trajectory.derivative(theta)).mean()) / scenario.T


def _target(r: Randomization, start: np.ndarray, length: float, rng: np.random.Generator):
    family = r.families[int(rng.integers(len(r.families)))]
    heading = rng.uniform(0.0, 2.0 * math.pi)
    if family == "line" or length == 0.0:
        end = start + length * np.array([math.cos(heading), math.sin(heading)])
        return Line(tuple(start), tuple(end))
    if family == "circle":
        radius = rng.uniform(*r.circle_radius)
        center = start - radius * np.array([math.cos(heading), math.sin(heading)])
        direction = 1.0 if rng.random() < 0.5 else -1.0
        return Circle(radius=radius, turns=direction * length / (2.0 * math.pi * radius), center=tuple(center),
                      phase=heading)
    step = length / (r.waypoints - 1)
    points = [start]
    for _ in range(r.waypoints - 1):
        heading += rng.uniform(-0.5 * math.pi, 0.5 * math.pi)
        points.append(points[-1] + step * np.array([math.cos(heading), math.sin(heading)]))
    return Waypoints(points=tuple(tuple(p) for p in points))


def draw_scenario(base: Scenario, randomization: Randomization, rng: np.random.Generator) -> Scenario:
    """A scenario drawn from ``randomization`` about ``base`` with ``rng`` (see the module docstring).

    The draws come in a fixed order (speed, path, A, k, alpha, N, ball), so a given generator
    state always gives the same scenario. The target starts where the base's does.
    """
    r = randomization
    length = rng.uniform(*r.target_speed) * _mean_speed(base) * base.T  # path length over theta in [0, 1]
    start = base.trajectory.position(np.zeros(1))[:, 0]
    trajectory = _target(r, start, length, rng)
    physics = dataclasses.replace(base.physics, A=base.physics.A * rng.uniform(*r.A_scale),
                                  k=base.physics.k * rng.uniform(*r.k_scale), alpha=rng.uniform(*r.alpha))
    n = int(rng.integers(r.n_followers[0], r.n_followers[1] + 1))
    return dataclasses.replace(base, trajectory=trajectory, physics=physics, n_followers=n,
                               init_radius=rng.uniform(*r.init_radius))
