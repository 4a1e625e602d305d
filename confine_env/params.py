"""Frozen parameter dataclasses. Every parameter of the project is defined here, once.

The table of defaults for each named preset lives in :mod:`confine_env.scenarios` (and is copied
into the README); ``tests/test_params.py`` keeps both tables equal to these dataclasses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from confine_env.trajectories import Circle, Trajectory

__all__ = ["Physics", "Scenario", "check_range", "named_graph"]


def check_range(name: str, value, low=None, high=None, *, low_open=False, high_open=False,
                integer=False) -> None:
    """Raise ``ValueError`` naming ``name`` and the accepted range unless ``value`` lies in it."""
    lo_b = "(" if low_open else "["
    hi_b = ")" if high_open else "]"
    rng = f"{lo_b}{'-inf' if low is None else low}, {'inf' if high is None else high}{hi_b}"
    kind = "an integer" if integer else "a finite number"
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if ok and integer:
        ok = float(value) == int(value)
    if ok:
        v = float(value)
        ok = math.isfinite(v)
        ok = ok and (low is None or (v > low if low_open else v >= low))
        ok = ok and (high is None or (v < high if high_open else v <= high))
    if not ok:
        raise ValueError(f"{name} must be {kind} in {rng}, got {value!r}")


def named_graph(name: str, n: int) -> tuple[tuple[int, int], ...]:
    """Edges of a named follower graph on ``n`` followers: ``"none"``, ``"ring"`` or ``"complete"``."""
    if name == "none":
        return ()
    if name == "ring":
        return tuple((i, (i + 1) % n) for i in range(n)) if n > 2 else ((0, 1),) if n == 2 else ()
    if name == "complete":
        return tuple((i, j) for i in range(n) for j in range(i + 1, n))
    raise ValueError(f"graph name must be none, ring or complete, got {name!r}")


@dataclass(frozen=True)
class Physics:
    """Follower dynamics of eq:MainSys, with the Remark's optional consensus coupling.

    ``dv_i/dt = A (p_i - p_l) / |p_i - p_l|^(2 alpha) - k v_i
    - c_p sum_{j in N(i)} (p_i - p_j) - c_v sum_{j in N(i)} (v_i - v_j)``

    Attributes:
        A: repulsion gain ``A`` of eq:MainSys [length^(2 alpha) / time^2]. The force magnitude at
            distance r is ``A r^(1 - 2 alpha)``.
        k: linear damping ``k`` of eq:MainSys [1 / time].
        alpha: repulsion exponent ``alpha`` of eq:MainSys [-]; the Lemma needs ``alpha > 1``.
        R: confinement radius ``R`` of the Definition [length].
        consensus_position_gain: position coupling gain of the Remark [1 / time^2] (the Remark
            uses 1); 0 disables it.
        consensus_velocity_gain: velocity coupling gain ``gamma`` of the Remark [1 / time].
        graph: undirected follower graph of the Remark as edges ``((i, j), ...)``; empty means no
            coupling.
    """

    A: float = 1.0
    k: float = 0.05
    alpha: float = 10.0
    R: float = 1.0
    consensus_position_gain: float = 0.0
    consensus_velocity_gain: float = 0.0
    graph: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        check_range("A", self.A, 0.0, None, low_open=True)
        check_range("k", self.k, 0.0, None)
        check_range("alpha", self.alpha, 1.0, 50.0, low_open=True)
        check_range("R", self.R, 0.0, None, low_open=True)
        check_range("consensus_position_gain", self.consensus_position_gain, 0.0, None)
        check_range("consensus_velocity_gain", self.consensus_velocity_gain, 0.0, None)
        edges = tuple(tuple(int(v) for v in e) for e in self.graph)
        for e in edges:
            if len(e) != 2 or e[0] == e[1] or min(e) < 0:
                raise ValueError(f"graph edges must be pairs (i, j) of distinct indices >= 0, got {e}")
        object.__setattr__(self, "graph", edges)

    def laplacian(self, n_followers: int) -> np.ndarray:
        """Graph Laplacian ``L`` of the Remark, shape ``(N, N)``."""
        lap = np.zeros((n_followers, n_followers))
        for i, j in self.graph:
            if max(i, j) >= n_followers:
                raise ValueError(f"graph edge {(i, j)} names a follower >= n_followers={n_followers}")
            if lap[i, j] == 0:
                lap[i, j] = lap[j, i] = -1.0
                lap[i, i] += 1.0
                lap[j, j] += 1.0
        return lap

    @property
    def coupled(self) -> bool:
        """Whether the consensus term is active."""
        return bool(self.graph) and (self.consensus_position_gain > 0 or self.consensus_velocity_gain > 0)

    @property
    def natural_frequency(self) -> float:
        """``sqrt(A (alpha - 1)) / R^alpha`` [1 / time]: the Lemma's averaged-system frequency."""
        return math.sqrt(self.A * (self.alpha - 1.0)) / self.R**self.alpha


@dataclass(frozen=True)
class Scenario:
    """A complete task: physics, target trajectory, timing, leader bound and reward weights.

    Attributes:
        name: preset name, for display.
        physics: the follower dynamics (:class:`Physics`).
        trajectory: target trajectory ``gamma(theta)``, ``theta = t / T``.
        T: duration ``T`` over which gamma is traversed [time]; ``delta = 1 / T`` in eq:MainContr.
        omega: angular frequency ``omega`` of the paper's open-loop leader, eq:MainContr [rad / time].
        dt: control interval: the leader's velocity is held over it [time].
        horizon: episode length [time]; ``None`` means ``T``.
        n_followers: number of followers ``N``.
        init_radius: radius ``r`` of the 4-ball ``|(x - gamma_x(0), y - gamma_y(0), v_x, v_y)| <= r``
            from which followers start (PAPER-NOTES erratum 5) [length, length / time].
        leader_max_speed: the leader's speed bound; the action is ``u / leader_max_speed``
            [length / time].
        leader_start_phase: angle of the leader on its orbit circle about gamma(0) at reset [rad];
            ``None`` draws it uniformly.
        escape_factor: a follower farther than ``escape_factor * R`` from the target ends the
            episode [-].
        outside_penalty: reward weight on ``max(0, d_i / R - 1)``, averaged over followers [-].
        keepout_penalty: reward weight on the leader's keep-out cost [-].
        tracking_penalty: reward weight on the mean follower-target distance / R (dense shaping) [-].
        terminate_on_violation: end the episode as soon as the Definition is violated (a follower
            at R or beyond, or the leader inside R), so that the return measures confinement time.
        rtol: relative error tolerance per integrator substep [-].
        atol: absolute error tolerance per integrator substep [length, length / time].
        residual: residual mode: ``None`` (off), ``+1`` or ``-1``. When set, the applied action is
            ``clip(a_ol + residual_scale * clip(a, -1, 1), -1, 1)``, with ``a_ol`` the paper's
            open-loop leader in that orbit direction (``omega``, ``leader_start_phase``): the
            policy learns a correction to the paper's controller, within the same speed bound.
        residual_scale: weight of the policy's action in residual mode [-].
        n_leaders: number of leaders ``M``; every follower feels the sum of their repulsions. The
            single-agent env needs 1; the PettingZoo env takes more (in residual mode each leader
            corrects its own phased open-loop leader, phase ``phi + 2 pi j / M``).
        follower_model: ``"point"`` (eq:MainSys, the default) or ``"unicycle"``, the
            differential-drive robot of the experiment (:mod:`confine_env.unicycle`).
        robot_substeps: fixed RK4 substeps per control interval for the unicycle [-].
        robot_sensing_period: period at which the robot receives the leader's position; 0 means
            continuously [time] (1/3 s, i.e. 3 Hz, in the experiment).
        robot_min_speed: motor deadband: no motion below this forward speed [length / time]
            (2 cm/s in the experiment).
        robot_max_speed: bound on the forward speed; ``None`` for none [length / time].
        robot_max_turn_rate: bound on the turn rate; ``None`` for none [rad / time].
        robot_heading_kp: proportional gain of the heading PI controller [1 / time].
        robot_heading_ki: integral gain of the heading PI controller [1 / time^2].
        robot_heading_reference: ``"away_from_leader"`` (the paper's) or ``"desired_velocity"``.
    """

    name: str = "case1"
    physics: Physics = field(default_factory=Physics)
    trajectory: Trajectory = field(default_factory=lambda: Circle(radius=2.0, turns=1.0))
    T: float = 40.0 * math.pi
    omega: float = 10.0
    dt: float = 0.02
    horizon: float | None = None
    n_followers: int = 3
    init_radius: float = 0.125
    leader_max_speed: float = 15.0
    leader_start_phase: float | None = 0.0
    escape_factor: float = 3.0
    outside_penalty: float = 1.0
    keepout_penalty: float = 0.0
    tracking_penalty: float = 0.0
    terminate_on_violation: bool = False
    rtol: float = 1e-10
    atol: float = 1e-10
    residual: int | None = None
    residual_scale: float = 1.0
    n_leaders: int = 1
    follower_model: str = "point"
    robot_substeps: int = 10
    robot_sensing_period: float = 0.0
    robot_min_speed: float = 0.0
    robot_max_speed: float | None = None
    robot_max_turn_rate: float | None = None
    robot_heading_kp: float = 8.0
    robot_heading_ki: float = 16.0
    robot_heading_reference: str = "away_from_leader"

    def __post_init__(self) -> None:
        if not isinstance(self.physics, Physics):
            raise ValueError(f"physics must be a Physics instance, got {type(self.physics).__name__}")
        if not isinstance(self.trajectory, Trajectory):
            raise ValueError(
                f"trajectory must be a confine_env.trajectories.Trajectory, got {type(self.trajectory).__name__}"
            )
        check_range("T", self.T, 0.0, None, low_open=True)
        check_range("omega", self.omega, 0.0, None)
        check_range("dt", self.dt, 0.0, 10.0 * self.T, low_open=True)
        if self.horizon is not None:
            check_range("horizon", self.horizon, 0.0, None, low_open=True)
        check_range("n_followers", self.n_followers, 1, 10_000, integer=True)
        object.__setattr__(self, "n_followers", int(self.n_followers))
        check_range("init_radius", self.init_radius, 0.0, None)
        check_range("leader_max_speed", self.leader_max_speed, 0.0, None, low_open=True)
        if self.leader_start_phase is not None:
            check_range("leader_start_phase", self.leader_start_phase)
        check_range("escape_factor", self.escape_factor, 1.0, None, low_open=True)
        check_range("outside_penalty", self.outside_penalty, 0.0, None)
        check_range("keepout_penalty", self.keepout_penalty, 0.0, None)
        check_range("tracking_penalty", self.tracking_penalty, 0.0, None)
        if not isinstance(self.terminate_on_violation, (bool, np.bool_)):
            raise ValueError(f"terminate_on_violation must be a bool, got {self.terminate_on_violation!r}")
        check_range("rtol", self.rtol, 1e-14, 1e-2)
        check_range("atol", self.atol, 1e-16, None)
        if self.omega * self.dt >= math.pi:
            raise ValueError(
                f"omega * dt must be < pi so that the orbit is resolved, got omega={self.omega}, dt={self.dt}"
            )
        if self.residual not in (None, 1, -1):
            raise ValueError(f"residual must be None, +1 or -1 (open-loop orbit direction), got {self.residual!r}")
        if self.residual is not None and self.leader_start_phase is None:
            raise ValueError("residual mode needs a fixed leader_start_phase (the open-loop path starts there)")
        check_range("residual_scale", self.residual_scale, 0.0, None)
        check_range("n_leaders", self.n_leaders, 1, 64, integer=True)
        object.__setattr__(self, "n_leaders", int(self.n_leaders))
        if self.n_leaders > 1 and self.follower_model != "point":
            raise ValueError("n_leaders > 1 needs follower_model='point'")
        if self.follower_model not in ("point", "unicycle"):
            raise ValueError(f"follower_model must be 'point' or 'unicycle', got {self.follower_model!r}")
        check_range("robot_substeps", self.robot_substeps, 1, 100_000, integer=True)
        object.__setattr__(self, "robot_substeps", int(self.robot_substeps))
        check_range("robot_sensing_period", self.robot_sensing_period, 0.0, None)
        check_range("robot_min_speed", self.robot_min_speed, 0.0, None)
        for name in ("robot_max_speed", "robot_max_turn_rate"):
            if getattr(self, name) is not None:
                check_range(name, getattr(self, name), 0.0, None, low_open=True)
        check_range("robot_heading_kp", self.robot_heading_kp, 0.0, None)
        check_range("robot_heading_ki", self.robot_heading_ki, 0.0, None)
        if self.robot_heading_reference not in ("away_from_leader", "desired_velocity"):
            raise ValueError("robot_heading_reference must be 'away_from_leader' or 'desired_velocity', "
                             f"got {self.robot_heading_reference!r}")
        self.physics.laplacian(self.n_followers)  # validates graph indices

    @property
    def horizon_time(self) -> float:
        """Episode length [time]: ``horizon`` or, by default, ``T``."""
        return self.T if self.horizon is None else float(self.horizon)

    @property
    def max_steps(self) -> int:
        """Number of control steps after which the episode truncates: ``ceil(horizon / dt)``."""
        return max(1, math.ceil(self.horizon_time / self.dt - 1e-9))

    @property
    def orbit_radius(self) -> float:
        """Radius ``rho`` of the open-loop leader's orbit about the target [length].

        The leader holds each secant velocity for ``dt``, so between control instants it moves on
        a chord that dips ``rho (1 - cos(omega dt / 2))`` inside its circle. ``rho = R / cos(omega
        dt / 2)`` puts the chord's closest point exactly at R (Definition: ``>= R``); a relative
        margin of 1e-9 absorbs rounding.
        """
        return self.physics.R / math.cos(0.5 * self.omega * self.dt) * (1.0 + 1e-9)

    @property
    def escape_radius(self) -> float:
        """Follower-target distance that ends the episode: ``escape_factor * R`` [length]."""
        return self.escape_factor * self.physics.R

    @property
    def velocity_scale(self) -> float:
        """Follower velocity normalisation ``R * natural_frequency`` [length / time]."""
        return self.physics.R * self.physics.natural_frequency

    def field_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in fields(self))
