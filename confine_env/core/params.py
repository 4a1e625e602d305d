"""Frozen parameter dataclasses. Every parameter of the project is defined here, once.

A :class:`Scenario` is the task itself (the target path, the timing, the followers' number and
initial ball) with its parts grouped by meaning: :class:`Physics` (eq:MainSys and the Remark),
:class:`Leader` (speed bound, open-loop orbit, residual mode, keep-out filter, number of leaders),
:class:`RewardOptions` (reward and episode end), :class:`Integrator` (error control) and
:class:`Robot` (the experiment's robot, or ``None`` for the point mass).
Every field is also a flat keyword of ``gym.make`` and :func:`confine_env.core.scenarios.make_scenario`.
The table of defaults for each named preset lives in :mod:`confine_env.core.scenarios` (and is copied
into the docs); ``tests/core/test_params.py`` keeps both tables equal to these dataclasses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from confine_env.core.tableaus import METHODS
from confine_env.core.trajectories import Circle, Trajectory

__all__ = ["Physics", "Integrator", "Leader", "RewardOptions", "Robot", "Scenario", "GRAPH_NAMES", "check_range",
           "as_finite", "named_graph", "orbit_radius"]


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


_CHECKED_IN_PYTHON = 16  # as_finite checks arrays up to this size element by element


def as_finite(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``value`` as a float64 array of ``shape``; ``ValueError`` naming ``name`` otherwise."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a float array of shape {shape}, got {value!r}") from exc
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {arr.shape}")
    # np.isfinite(arr).all() costs about 1.5 us at any size; a single env's action has 2 numbers
    if arr.size <= _CHECKED_IN_PYTHON:
        finite = all(map(math.isfinite, arr.ravel().tolist()))
    else:
        finite = bool(np.isfinite(arr).all())
    if not finite:
        raise ValueError(f"{name} must be finite (no NaN or inf), got {arr}")
    return arr


GRAPH_NAMES = ("none", "ring", "complete")


def named_graph(name: str, n: int) -> tuple[tuple[int, int], ...]:
    """Edges of a named follower graph on ``n`` followers: ``"none"``, ``"ring"`` or ``"complete"``."""
    if name == "none":
        return ()
    if name == "ring":
        return tuple((i, (i + 1) % n) for i in range(n)) if n > 2 else ((0, 1),) if n == 2 else ()
    if name == "complete":
        return tuple((i, j) for i in range(n) for j in range(i + 1, n))
    raise ValueError(f"graph must be one of {GRAPH_NAMES} or edges ((i, j), ...), got {name!r}")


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
        graph: undirected follower graph of the Remark: edges ``((i, j), ...)`` or a name in
            ``GRAPH_NAMES`` (``"ring"``, ``"complete"``, ``"none"``), resolved for the scenario's N;
            empty or ``"none"`` means no coupling.
    """

    A: float = 1.0
    k: float = 0.05
    alpha: float = 10.0
    R: float = 1.0
    consensus_position_gain: float = 0.0
    consensus_velocity_gain: float = 0.0
    graph: tuple[tuple[int, int], ...] | str = ()

    def __post_init__(self) -> None:
        check_range("A", self.A, 0.0, None, low_open=True)
        check_range("k", self.k, 0.0, None)
        check_range("alpha", self.alpha, 1.0, 50.0, low_open=True)
        check_range("R", self.R, 0.0, None, low_open=True)
        check_range("consensus_position_gain", self.consensus_position_gain, 0.0, None)
        check_range("consensus_velocity_gain", self.consensus_velocity_gain, 0.0, None)
        if isinstance(self.graph, str):
            named_graph(self.graph, 0)  # validates the name
            return
        try:
            edges = tuple(tuple(int(v) for v in e) for e in self.graph)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"graph must be one of {GRAPH_NAMES} or edges ((i, j), ...), got {self.graph!r}") from exc
        for e in edges:
            if len(e) != 2 or e[0] == e[1] or min(e) < 0:
                raise ValueError(f"graph edges must be pairs (i, j) of distinct indices >= 0, got {e}")
        object.__setattr__(self, "graph", edges)

    def edges(self, n_followers: int) -> tuple[tuple[int, int], ...]:
        """The graph's edges on ``n_followers`` followers (a named graph resolved for that N)."""
        return named_graph(self.graph, n_followers) if isinstance(self.graph, str) else self.graph

    def laplacian(self, n_followers: int) -> np.ndarray:
        """Graph Laplacian ``L`` of the Remark, shape ``(N, N)``."""
        lap = np.zeros((n_followers, n_followers))
        for i, j in self.edges(n_followers):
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
        return self.graph not in ((), "none") and (self.consensus_position_gain > 0 or self.consensus_velocity_gain > 0)

    @property
    def natural_frequency(self) -> float:
        """``sqrt(A (alpha - 1)) / R^alpha`` [1 / time]: the Lemma's averaged-system frequency."""
        return math.sqrt(self.A * (self.alpha - 1.0)) / self.R**self.alpha


def orbit_radius(R: float, omega: float, dt: float) -> float:
    """Radius ``rho`` of the open-loop leader's orbit about the target [length].

    The leader holds each secant velocity for ``dt``, so between control instants it moves on a
    chord that dips ``rho (1 - cos(omega dt / 2))`` inside its circle (eq:phacon).
    ``rho = R / cos(omega dt / 2)`` puts the chord's closest point exactly at R (Definition:
    ``>= R``); a relative margin of 1e-9 absorbs rounding.
    """
    return R / math.cos(0.5 * omega * dt) * (1.0 + 1e-9)


@dataclass(frozen=True)
class Integrator:
    """The follower integrator: an explicit embedded Runge-Kutta pair with error control per lane
    (:mod:`confine_env.core.kernels`).

    Attributes:
        method: the Runge-Kutta pair, a key of :data:`confine_env.core.tableaus.METHODS`:
            ``"dopri5"`` (Dormand-Prince 5(4)) or ``"dop853"`` (Dormand-Prince 8(5,3)) [-].
        rtol: relative error tolerance per integrator substep [-].
        atol: absolute error tolerance per integrator substep [length, length / time].
        max_substeps: substeps (accepted plus rejected) in one control interval after which the
            lane fails and its episode ends with ``termination_reason`` "integration_failed" [-].
    """

    method: str = "dopri5"
    rtol: float = 1e-10
    atol: float = 1e-10
    max_substeps: int = 200_000

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {sorted(METHODS)}, got {self.method!r}")
        check_range("rtol", self.rtol, 1e-14, 1e-2)
        check_range("atol", self.atol, 1e-16, None)
        check_range("max_substeps", self.max_substeps, 1, 10**9, integer=True)
        object.__setattr__(self, "max_substeps", int(self.max_substeps))


@dataclass(frozen=True)
class RewardOptions:
    """Reward weights and episode-end rules (:mod:`confine_env.core.rewards`).

    Attributes:
        escape_factor: a follower farther than ``escape_factor * R`` from the target ends the
            episode [-].
        outside_penalty: reward weight on ``max(0, d_i / R - 1)``, averaged over followers [-].
        keepout_penalty: reward weight on the leader's keep-out cost [-].
        tracking_penalty: reward weight on the mean follower-target distance / R (dense shaping) [-].
        leash_factor: leaders farther than ``leash_factor * R`` from the target pay ``leash_penalty``
            (a training option; ``inf``, the default, is no leash) [-].
        leash_penalty: reward weight on ``min(max(0, e_j / R - leash_factor), 1)``, averaged over the
            leaders, with ``e_j`` leader j's distance to the target: a leader that flees the followers
            pays for it (shaping for training; the Definition has no such bound) [-].
        keepout_margin: width of a band outside the keep-out, as a fraction of R: a leader whose
            closest approach to the target during a step is within ``(1 + keepout_margin) R`` pays
            ``keepout_margin_penalty`` (a training option; 0, the default, is no band) [-].
        keepout_margin_penalty: reward weight on ``min(max(0, 1 - (a_j / R - 1) / keepout_margin),
            1)``, averaged over the leaders, with ``a_j`` leader j's closest approach: 1 at R, 0 at
            the band's outer edge, so that a leader learns to keep clear of the keep-out instead of
            grazing it (shaping for training; the Definition's keep-out stays R) [-].
        shaping_weight: weight ``w`` of the potential ``Phi(s) = -w mean_i min(d_i / R, escape_factor)``
            (the followers' distance to the target) in the potential-based shaping term
            ``shaping_gamma Phi(s') - Phi(s)`` that is added to every step's reward, with ``Phi = 0``
            at a state where the episode terminates (Ng, Harada and Russell, 1999: the optimal
            policies stay those of the unshaped reward); 0, the default, is no shaping [-].
        shaping_gamma: the discount of the shaping term: the learner's discount, for which the
            optimum is kept (0.99 is SB3's default; the shipped recipes use 0.995) [-].
        terminate_on_violation: end the episode as soon as the Definition is violated (a follower
            at R or beyond, or the leader inside R), so that the return measures confinement time.
        terminate_on_keepout: with ``terminate_on_violation``, whether the leader's keep-out
            violation ends the episode too (the Definition); ``False`` ends it only when a follower
            reaches R, and leaves the keep-out to ``keepout_penalty`` (for training: exploration
            noise about an orbit that grazes R would otherwise end nearly every episode at once).
        terminate_on_leash: end the episode when a leader is beyond ``leash_factor * R`` (for
            training: fleeing the followers then ends the episode instead of paying off).
    """

    escape_factor: float = 3.0
    outside_penalty: float = 1.0
    keepout_penalty: float = 0.0
    tracking_penalty: float = 0.0
    leash_factor: float = math.inf
    leash_penalty: float = 0.0
    keepout_margin: float = 0.0
    keepout_margin_penalty: float = 0.0
    shaping_weight: float = 0.0
    shaping_gamma: float = 0.99
    terminate_on_violation: bool = False
    terminate_on_keepout: bool = True
    terminate_on_leash: bool = False

    def __post_init__(self) -> None:
        check_range("escape_factor", self.escape_factor, 1.0, None, low_open=True)
        check_range("outside_penalty", self.outside_penalty, 0.0, None)
        check_range("keepout_penalty", self.keepout_penalty, 0.0, None)
        check_range("tracking_penalty", self.tracking_penalty, 0.0, None)
        if self.leash_factor != math.inf:  # inf: no leash
            check_range("leash_factor (or inf)", self.leash_factor, 0.0, None, low_open=True)
        check_range("leash_penalty", self.leash_penalty, 0.0, None)
        check_range("keepout_margin", self.keepout_margin, 0.0, None)
        check_range("keepout_margin_penalty", self.keepout_margin_penalty, 0.0, None)
        check_range("shaping_weight", self.shaping_weight, 0.0, None)
        check_range("shaping_gamma", self.shaping_gamma, 0.0, 1.0, low_open=True)
        if self.keepout_margin_penalty > 0.0 and self.keepout_margin == 0.0:
            raise ValueError("keepout_margin_penalty needs a keepout_margin > 0 (the band's width), got 0")
        for name in ("terminate_on_violation", "terminate_on_keepout", "terminate_on_leash"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if self.terminate_on_leash and self.leash_factor == math.inf:
            raise ValueError("terminate_on_leash needs a finite leash_factor, got inf")


ROBOT_HEADING_REFERENCES = ("away_from_leader", "desired_velocity")


@dataclass(frozen=True)
class Robot:
    """The experiment's differential-drive robot as the follower model (:mod:`confine_env.core.unicycle`).

    Each field is also a flat keyword with the prefix ``robot_`` (``robot_heading_kp=4.0``).

    Attributes:
        substeps: fixed RK4 substeps per control interval [-].
        sensing_period: period at which the robot receives the leader's position; 0 means
            continuously [time] (1/3 s, i.e. 3 Hz, in the experiment).
        min_speed: motor deadband: no motion below this forward speed [length / time]
            (2 cm/s in the experiment).
        max_speed: bound on the forward speed; ``None`` for none [length / time].
        max_turn_rate: bound on the turn rate; ``None`` for none [rad / time].
        heading_kp: proportional gain of the heading PI controller [1 / time].
        heading_ki: integral gain of the heading PI controller [1 / time^2].
        heading_reference: ``"away_from_leader"`` (the paper's) or ``"desired_velocity"``.
    """

    substeps: int = 10
    sensing_period: float = 0.0
    min_speed: float = 0.0
    max_speed: float | None = None
    max_turn_rate: float | None = None
    heading_kp: float = 8.0
    heading_ki: float = 16.0
    heading_reference: str = "away_from_leader"

    def __post_init__(self) -> None:  # errors name the flat keyword a user types
        check_range("robot_substeps", self.substeps, 1, 100_000, integer=True)
        object.__setattr__(self, "substeps", int(self.substeps))
        check_range("robot_sensing_period", self.sensing_period, 0.0, None)
        check_range("robot_min_speed", self.min_speed, 0.0, None)
        for name in ("max_speed", "max_turn_rate"):
            if getattr(self, name) is not None:
                check_range(f"robot_{name}", getattr(self, name), 0.0, None, low_open=True)
        check_range("robot_heading_kp", self.heading_kp, 0.0, None)
        check_range("robot_heading_ki", self.heading_ki, 0.0, None)
        if self.heading_reference not in ROBOT_HEADING_REFERENCES:
            raise ValueError(f"robot_heading_reference must be one of {ROBOT_HEADING_REFERENCES}, "
                             f"got {self.heading_reference!r}")


@dataclass(frozen=True)
class Leader:
    """The leader: its speed bound, the paper's open-loop orbit, and how its controller is built.

    Each field is also a flat keyword of ``gym.make`` and
    :func:`~confine_env.core.scenarios.make_scenario` (the name in brackets where it differs).

    Attributes:
        omega: angular frequency ``omega`` of the paper's open-loop leader, eq:MainContr [rad / time].
        max_speed: (``leader_max_speed``) the leader's speed bound; the action is ``u / max_speed``
            [length / time].
        start_phase: (``leader_start_phase``) angle ``phi`` of the leader on its orbit circle about
            gamma(0) at reset [rad]; ``None`` draws it uniformly.
        residual: residual mode: ``None`` (off), ``+1`` or ``-1``. When set, the applied action is
            ``clip(a_ol + residual_scale * clip(a, -1, 1), -1, 1)``, with ``a_ol`` the paper's
            open-loop leader in that orbit direction (``omega``, ``start_phase``): the policy
            learns a correction to the paper's controller, within the same speed bound.
        residual_scale: weight of the policy's action in residual mode [-].
        keepout_filter: ``None`` (off) or a margin ``m > 0`` [-]: a safety filter that cuts the
            inward part of each leader's velocity relative to the target (pushing it outward
            where the speed bound binds) just enough that its closest approach in the step stays
            ``>= min((1 + m) R, its distance now)`` (:mod:`confine_env.core.keepout_filter`); part of
            the leader's controller, applied after residual mode and the speed bound, and
            clipped to the bound again.
        count: (``n_leaders``) number of leaders ``M``; every follower feels the sum of their
            repulsions. The single-agent env needs 1; the PettingZoo env takes more (in residual
            mode each leader corrects its own phased open-loop leader, phase ``phi + 2 pi j / M``).
    """

    omega: float = 10.0
    max_speed: float = 15.0
    start_phase: float | None = 0.0
    residual: int | None = None
    residual_scale: float = 1.0
    keepout_filter: float | None = None
    count: int = 1

    def __post_init__(self) -> None:  # errors name the flat keyword a user types
        check_range("omega", self.omega, 0.0, None)
        check_range("leader_max_speed", self.max_speed, 0.0, None, low_open=True)
        if self.start_phase is not None:
            check_range("leader_start_phase", self.start_phase)
        if self.residual not in (None, 1, -1):
            raise ValueError(f"residual must be None, +1 or -1 (open-loop orbit direction), got {self.residual!r}")
        if self.residual is not None and self.start_phase is None:
            raise ValueError("residual mode needs a fixed leader_start_phase (the open-loop path starts there)")
        check_range("residual_scale", self.residual_scale, 0.0, None)
        if self.keepout_filter is not None:
            check_range("keepout_filter", self.keepout_filter, 0.0, None, low_open=True)
        check_range("n_leaders", self.count, 1, 64, integer=True)
        object.__setattr__(self, "count", int(self.count))


@dataclass(frozen=True)
class Scenario:
    """A complete task: physics, target trajectory, timing, the leader, reward and integrator.

    Attributes:
        name: preset name, for display.
        physics: the follower dynamics (:class:`Physics`).
        trajectory: target trajectory ``gamma(theta)``, ``theta = t / T``.
        T: duration ``T`` over which gamma is traversed [time]; ``delta = 1 / T`` in eq:MainContr.
        dt: control interval: the leader's velocity is held over it [time].
        horizon: episode length [time]; ``None`` means ``T``.
        n_followers: number of followers ``N``.
        init_radius: radius ``r`` of the 4-ball ``|(x - gamma_x(0), y - gamma_y(0), v_x, v_y)| <= r``
            from which followers start (docs: notes on the paper, erratum 5) [length, length / time].
        leader: the leader (:class:`Leader`).
        reward: reward weights and episode-end rules (:class:`RewardOptions`).
        integrator: the integrator's error control (:class:`Integrator`).
        robot: ``None`` for the point-mass follower of eq:MainSys, or the differential-drive robot
            of the experiment (:class:`Robot`).
    """

    name: str = "case1"
    physics: Physics = field(default_factory=Physics)
    trajectory: Trajectory = field(default_factory=lambda: Circle(radius=2.0, turns=1.0))
    T: float = 40.0 * math.pi
    dt: float = 0.02
    horizon: float | None = None
    n_followers: int = 3
    init_radius: float = 0.125
    leader: Leader = field(default_factory=Leader)
    reward: RewardOptions = field(default_factory=RewardOptions)
    integrator: Integrator = field(default_factory=Integrator)
    robot: Robot | None = None

    def __post_init__(self) -> None:
        for name, cls in (("physics", Physics), ("trajectory", Trajectory), ("leader", Leader),
                          ("reward", RewardOptions), ("integrator", Integrator)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__module__}.{cls.__name__}, "
                                 f"got {type(getattr(self, name)).__name__}")
        if self.robot is not None and not isinstance(self.robot, Robot):
            raise ValueError(f"robot must be None or a confine_env.core.params.Robot, got {type(self.robot).__name__}")
        check_range("T", self.T, 0.0, None, low_open=True)
        check_range("dt", self.dt, 0.0, 10.0 * self.T, low_open=True)
        if self.leader.omega * self.dt >= math.pi:
            raise ValueError(
                f"omega * dt must be < pi so that the orbit is resolved, got omega={self.leader.omega}, dt={self.dt}"
            )
        if self.horizon is not None:
            check_range("horizon", self.horizon, 0.0, None, low_open=True)
        check_range("n_followers", self.n_followers, 1, 10_000, integer=True)
        object.__setattr__(self, "n_followers", int(self.n_followers))
        check_range("init_radius", self.init_radius, 0.0, None)
        if self.leader.count > 1 and self.robot is not None:
            raise ValueError("n_leaders > 1 needs follower_model='point' (the robot model has one leader)")
        self.physics.laplacian(self.n_followers)  # validates graph indices

    @property
    def follower_model(self) -> str:
        """``"point"`` (eq:MainSys) or ``"unicycle"`` (the robot)."""
        return "point" if self.robot is None else "unicycle"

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
        """The open-loop leader's orbit radius at the scenario's ``omega`` (:func:`orbit_radius`)."""
        return orbit_radius(self.physics.R, self.leader.omega, self.dt)

    @property
    def escape_radius(self) -> float:
        """Follower-target distance that ends the episode: ``escape_factor * R`` [length]."""
        return self.reward.escape_factor * self.physics.R

    @property
    def velocity_scale(self) -> float:
        """Follower velocity normalisation ``R * natural_frequency`` [length / time]."""
        return self.physics.R * self.physics.natural_frequency

