"""Named presets and keyword overrides.

``make_scenario(name, **overrides)`` returns a frozen :class:`~confine_env.params.Scenario`.
Any field of :class:`~confine_env.params.Physics` or :class:`~confine_env.params.Scenario` can
be overridden by keyword (``make_scenario("case1", alpha=8, dt=0.01)``); an unknown keyword is a
``ValueError``. This is the one table of defaults; ``tests/test_params.py`` checks it (and its
copy in the README) against the code.

<!-- parameter-table:begin -->
| parameter | symbol | units | case1 | case2 | pheeno |
|---|---|---|---|---|---|
| A | A | length^(2 alpha)/time^2 | 1 | 1 | 1.14416e+11 (38^7) |
| k | k | 1/time | 0.05 | 0.03 | 1 |
| alpha | alpha | - | 10 | 5 | 4 |
| R | R | length | 1 | 1 | 38 |
| consensus_position_gain | - | 1/time^2 | 0 | 0 | 0 |
| consensus_velocity_gain | gamma | 1/time | 0 | 0 | 0 |
| T | T = 1/delta | time | 125.664 (40 pi) | 251.327 (80 pi) | 314.159 (2 pi / 0.02) |
| omega | omega | rad/time | 10 | 20 | 2 |
| dt | - | time | 0.02 | 0.01 | 0.1 |
| n_followers | N | - | 3 | 3 | 1 |
| init_radius | r | length | 0.125 | 0.5 | 10 |
| leader_max_speed | - | length/time | 15 | 30 | 120 |
| leader_start_phase | phi | rad | 0 | 0 | 0 |
| escape_factor | - | - | 3 | 3 | 3 |
| outside_penalty | - | - | 1 | 1 | 1 |
| keepout_penalty | - | - | 0 | 0 | 0 |
| tracking_penalty | - | - | 0 | 0 | 0 |
| rtol | - | - | 1e-10 | 1e-10 | 1e-10 |
| atol | - | length | 1e-10 | 1e-10 | 1e-10 |
| residual_scale | - | - | 1 | 1 | 1 |
| n_leaders | M | - | 1 | 1 | 1 |
| robot_substeps | - | - | 10 | 10 | 10 |
| robot_sensing_period | - | time | 0 | 0 | 0.333333 (1/3 s: 3 Hz) |
| robot_min_speed | - | length/time | 0 | 0 | 2 |
| robot_heading_kp | - | 1/time | 8 | 8 | 8 |
| robot_heading_ki | - | 1/time^2 | 16 | 16 | 16 |
<!-- parameter-table:end -->

Trajectories: case1 ``Circle(radius=2, turns=1)``; case2 ``Case2Curve(amplitude=10, turns=2)``,
i.e. ``(10 cos 4 pi theta, 2 pi theta)``; pheeno ``Circle(radius=67, turns=1)``, i.e. gamma_E
with ``R_p = 67`` cm at ``w_p = 0.02`` rad/s. ``horizon`` defaults to T in every preset. Units:
case1 and case2 are dimensionless as in the paper; pheeno is in cm and s, with
``A = R_L^(2 alpha - 1)``, ``R_L = 38`` cm (PAPER-NOTES, erratum 6). The speed bounds leave about
50% above the paper's leader (``omega * rho + |gamma'| / T``: 10.15, 20.6 and 77.7).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from confine_env.params import Physics, Scenario
from confine_env.trajectories import Case2Curve, Circle, FunctionTrajectory, Trajectory

__all__ = ["SCENARIOS", "make_scenario", "scenario_names"]

_PHYSICS_FIELDS = frozenset(f.name for f in dataclasses.fields(Physics))
_SCENARIO_FIELDS = frozenset(f.name for f in dataclasses.fields(Scenario)) - {"physics"}


def _case1() -> Scenario:
    return Scenario(
        name="case1",
        physics=Physics(A=1.0, k=0.05, alpha=10.0, R=1.0),
        trajectory=Circle(radius=2.0, turns=1.0),
        T=40.0 * math.pi,
        omega=10.0,
        dt=0.02,
        n_followers=3,
        init_radius=0.125,
        leader_max_speed=15.0,
    )


def _case2() -> Scenario:
    return Scenario(
        name="case2",
        physics=Physics(A=1.0, k=0.03, alpha=5.0, R=1.0),
        trajectory=Case2Curve(amplitude=10.0, turns=2.0),
        T=80.0 * math.pi,
        omega=20.0,
        dt=0.01,
        n_followers=3,
        init_radius=0.5,
        leader_max_speed=30.0,
    )


def _pheeno() -> Scenario:
    r_l, alpha = 38.0, 4.0
    return Scenario(
        name="pheeno",
        physics=Physics(A=r_l ** (2 * alpha - 1), k=1.0, alpha=alpha, R=r_l),
        trajectory=Circle(radius=67.0, turns=1.0),
        T=2.0 * math.pi / 0.02,
        omega=2.0,
        dt=0.1,
        n_followers=1,
        init_radius=10.0,
        leader_max_speed=120.0,
        robot_sensing_period=1.0 / 3.0,
        robot_min_speed=2.0,
    )


SCENARIOS: dict[str, Callable[[], Scenario]] = {"case1": _case1, "case2": _case2, "pheeno": _pheeno}


def scenario_names() -> tuple[str, ...]:
    return tuple(SCENARIOS)


def _as_trajectory(value) -> Trajectory:
    if isinstance(value, Trajectory):
        return value
    if isinstance(value, tuple) and len(value) == 2 and all(callable(f) for f in value):
        return FunctionTrajectory(position_fn=value[0], derivative_fn=value[1])
    raise ValueError(
        "trajectory must be a Trajectory or a pair of callables (position, derivative), "
        f"got {type(value).__name__}"
    )


def make_scenario(scenario: str | Scenario = "case1", **overrides) -> Scenario:
    """Build a preset (or take a ``Scenario``) and apply keyword overrides.

    Raises:
        ValueError: unknown preset, unknown keyword, or a value out of its accepted range.
    """
    if isinstance(scenario, Scenario):
        base = scenario
    elif scenario in SCENARIOS:
        base = SCENARIOS[scenario]()
    else:
        raise ValueError(f"scenario must be one of {sorted(SCENARIOS)} or a Scenario, got {scenario!r}")
    unknown = set(overrides) - _PHYSICS_FIELDS - _SCENARIO_FIELDS - {"physics"}
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {sorted(unknown)}; accepted: {sorted(_PHYSICS_FIELDS | _SCENARIO_FIELDS)}"
        )
    physics = overrides.pop("physics", base.physics)
    phys_kw = {k: overrides.pop(k) for k in list(overrides) if k in _PHYSICS_FIELDS}
    if phys_kw:
        physics = dataclasses.replace(physics, **phys_kw)
    if "trajectory" in overrides:
        overrides["trajectory"] = _as_trajectory(overrides["trajectory"])
    return dataclasses.replace(base, physics=physics, **overrides)
