"""Named presets and keyword overrides.

``make_scenario(name, **overrides)`` returns a frozen :class:`~confine_env.core.params.Scenario`.
Every parameter is a flat keyword (``make_scenario("case1", alpha=8, dt=0.01, rtol=1e-12,
robot_heading_kp=4.0)``), whichever sub-dataclass holds it; an unknown keyword is a
``TypeError``. This is the one table of defaults (the ``robot_*`` rows are the robot model each
preset uses with ``follower_model="unicycle"``); ``tests/core/test_params.py`` checks it (and its
copy in the docs) against the code.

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
| leash_factor | - | - | inf | inf | inf |
| leash_penalty | - | - | 0 | 0 | 0 |
| keepout_margin | - | - | 0 | 0 | 0 |
| keepout_margin_penalty | - | - | 0 | 0 | 0 |
| shaping_weight | w | - | 0 | 0 | 0 |
| shaping_gamma | - | - | 0.99 | 0.99 | 0.99 |
| rtol | - | - | 1e-10 | 1e-10 | 1e-10 |
| atol | - | length | 1e-10 | 1e-10 | 1e-10 |
| max_substeps | - | - | 200000 | 200000 | 200000 |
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
``A = R_L^(2 alpha - 1)``, ``R_L = 38`` cm (docs: notes on the paper, erratum 6). The speed bounds leave about
50% above the paper's leader (``omega * rho + |gamma'| / T``: 10.15, 20.6 and 77.7).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from confine_env.core.params import Integrator, Leader, Physics, RewardOptions, Robot, Scenario
from confine_env.core.trajectories import Case2Curve, Circle, FunctionTrajectory, Trajectory

__all__ = ["SCENARIOS", "ROBOTS", "make_scenario", "scenario_names", "flat_parameters", "FOLLOWER_MODELS"]

FOLLOWER_MODELS = ("point", "unicycle")
_ROBOT_PREFIX = "robot_"
# flat keyword -> (sub-dataclass field of Scenario, its field name)
# the leader's flat keywords: its fields, named as a user of the env types them
LEADER_KEYWORDS = {"omega": "omega", "leader_max_speed": "max_speed", "leader_start_phase": "start_phase",
                   "residual": "residual", "residual_scale": "residual_scale", "keepout_filter": "keepout_filter",
                   "n_leaders": "count"}
_GROUPED: dict[str, tuple[str, str]] = {
    **{f.name: ("physics", f.name) for f in dataclasses.fields(Physics)},
    **{key: ("leader", name) for key, name in LEADER_KEYWORDS.items()},
    **{f.name: ("integrator", f.name) for f in dataclasses.fields(Integrator)},
    **{f.name: ("reward", f.name) for f in dataclasses.fields(RewardOptions)},
    **{_ROBOT_PREFIX + f.name: ("robot", f.name) for f in dataclasses.fields(Robot)},
}
_GROUPS = {"physics": Physics, "leader": Leader, "integrator": Integrator, "reward": RewardOptions, "robot": Robot}
_TOP_LEVEL = frozenset(f.name for f in dataclasses.fields(Scenario))
ACCEPTED = tuple(sorted(_TOP_LEVEL | set(_GROUPED) | {"follower_model"}))


def _case1() -> Scenario:
    return Scenario(
        name="case1",
        physics=Physics(A=1.0, k=0.05, alpha=10.0, R=1.0),
        trajectory=Circle(radius=2.0, turns=1.0),
        T=40.0 * math.pi,
        dt=0.02,
        n_followers=3,
        init_radius=0.125,
        leader=Leader(omega=10.0, max_speed=15.0),
    )


def _case2() -> Scenario:
    return Scenario(
        name="case2",
        physics=Physics(A=1.0, k=0.03, alpha=5.0, R=1.0),
        trajectory=Case2Curve(amplitude=10.0, turns=2.0),
        T=80.0 * math.pi,
        dt=0.01,
        n_followers=3,
        init_radius=0.5,
        leader=Leader(omega=20.0, max_speed=30.0),
    )


def _pheeno() -> Scenario:
    r_l, alpha = 38.0, 4.0
    return Scenario(
        name="pheeno",
        physics=Physics(A=r_l ** (2 * alpha - 1), k=1.0, alpha=alpha, R=r_l),
        trajectory=Circle(radius=67.0, turns=1.0),
        T=2.0 * math.pi / 0.02,
        dt=0.1,
        n_followers=1,
        init_radius=10.0,
        leader=Leader(omega=2.0, max_speed=120.0),
    )


SCENARIOS: dict[str, Callable[[], Scenario]] = {"case1": _case1, "case2": _case2, "pheeno": _pheeno}
# The robot model each preset uses when ``follower_model="unicycle"`` (the presets' followers are
# point masses): the experiment's 3 Hz sensing and 2 cm/s deadband for pheeno.
ROBOTS: dict[str, Robot] = {"case1": Robot(), "case2": Robot(),
                            "pheeno": Robot(sensing_period=1.0 / 3.0, min_speed=2.0)}


def scenario_names() -> tuple[str, ...]:
    return tuple(SCENARIOS)


def flat_parameters(scenario: Scenario, robot: Robot | None = None) -> dict[str, object]:
    """Every parameter of ``scenario`` under its flat keyword (``rtol``, ``robot_heading_kp``,
    ...). The robot fields come from ``scenario.robot`` or, for a point-mass scenario, from
    ``robot`` (default ``Robot()``): the values ``follower_model="unicycle"`` would use."""
    out: dict[str, object] = {f.name: getattr(scenario, f.name) for f in dataclasses.fields(Scenario)
                              if f.name not in _GROUPS}
    for key, (group, name) in _GROUPED.items():
        obj = getattr(scenario, group)
        if obj is None:
            obj = robot if robot is not None else Robot()
        out[key] = getattr(obj, name)
    return out


def _as_trajectory(value) -> Trajectory:
    if isinstance(value, Trajectory):
        return value
    if isinstance(value, tuple) and len(value) == 2 and all(callable(f) for f in value):
        return FunctionTrajectory(position_fn=value[0], derivative_fn=value[1])
    raise ValueError(
        "trajectory must be a Trajectory or a pair of callables (position, derivative), "
        f"got {type(value).__name__}"
    )


def _base_robot(base: Scenario, preset: str | None) -> Robot:
    if base.robot is not None:
        return base.robot
    return ROBOTS.get(preset or base.name, Robot())


def make_scenario(scenario: str | Scenario = "case1", *, caller: str = "make_scenario", **overrides) -> Scenario:
    """Build a preset (or take a ``Scenario``) and apply keyword overrides.

    Overrides are flat keywords: any field of :class:`~confine_env.core.params.Scenario`, of
    :class:`~confine_env.core.params.Physics` (``A``, ``alpha``, ``graph``, ...), of
    :class:`~confine_env.core.params.Leader` (``omega``, ``leader_max_speed``, ``n_leaders``, ...), of
    :class:`~confine_env.core.params.Integrator` (``rtol``, ``atol``, ``max_substeps``), of
    :class:`~confine_env.core.params.RewardOptions` (``tracking_penalty``, ...), ``robot_`` plus a field
    of :class:`~confine_env.core.params.Robot` (``robot_heading_kp``), or ``follower_model``
    (``"point"`` or ``"unicycle"``). A ``robot_*`` keyword selects the robot model.

    Raises:
        TypeError: an unknown keyword (Python's wording, with the accepted names appended).
        ValueError: unknown preset, or a value out of its accepted range.
    """
    preset = None
    if isinstance(scenario, Scenario):
        base = scenario
    elif isinstance(scenario, str) and scenario in SCENARIOS:
        base, preset = SCENARIOS[scenario](), scenario
    else:
        raise ValueError(f"scenario must be one of {sorted(SCENARIOS)} or a Scenario, got {scenario!r}")
    for key in overrides:
        if key not in ACCEPTED:
            raise TypeError(f"{caller}() got an unexpected keyword argument {key!r}; accepted: {', '.join(ACCEPTED)}")
    model = overrides.pop("follower_model", None)
    if model is not None and model not in FOLLOWER_MODELS:
        raise ValueError(f"follower_model must be one of {FOLLOWER_MODELS}, got {model!r}")
    groups: dict[str, dict] = {}
    for key in [k for k in overrides if k in _GROUPED]:
        group, name = _GROUPED[key]
        groups.setdefault(group, {})[name] = overrides.pop(key)
    robot_kw = groups.pop("robot", None)
    if model == "point":
        if robot_kw:
            raise ValueError(f"{sorted(_ROBOT_PREFIX + k for k in robot_kw)} configure the robot model: "
                             "they need follower_model='unicycle', not 'point'")
        overrides["robot"] = None
    elif model == "unicycle" or robot_kw is not None or base.robot is not None:
        robot = overrides.get("robot") or _base_robot(base, preset)
        overrides["robot"] = dataclasses.replace(robot, **(robot_kw or {}))
    for group, kw in groups.items():
        overrides[group] = dataclasses.replace(overrides.get(group, getattr(base, group)), **kw)
    if "trajectory" in overrides:
        overrides["trajectory"] = _as_trajectory(overrides["trajectory"])
    return dataclasses.replace(base, **overrides)
