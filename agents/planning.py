"""``PlanningLeader``: policy-guided predictive sampling on the batched engine.

Every ``period`` control steps, for every episode it plans for, the planner

1. snapshots the episode (:meth:`BatchEngine.snapshot`) and clones it into ``candidates`` lanes
   of a separate rollout engine (the real episode is only read, never stepped);
2. gives candidate k the base policy's own actions plus a perturbation ``eps_k`` over the next
   ``period`` steps (candidate 0 has none: it *is* the base policy), then lets the base policy
   alone continue each candidate out to ``horizon``;
3. scores each rollout with :class:`agents.planning_cost.RolloutCost` (a failure of the
   Definition, earlier is worse, plus a margin term) and keeps the cheapest perturbation.

Between replans the executed action is ``clip(base(obs) + eps_best[step], -1, 1)``: the base
policy stays in the loop, the plan only corrects it. With ``lazy=True`` (the default) the
search is skipped when the base policy's own rollout stays untroubled (confined, every follower
within ``margin_radius * R``), which is most of an episode once the group is gathered.

Without a base policy (``base=None``) the planner is plain random shooting: the leader stands
still except for the perturbation, which then spans the whole horizon.

The rollouts may use a looser integrator tolerance than the real env (``rtol``, default 1e-6
against the env's 1e-10): the chosen plan is then executed in the exact model.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from agents.numpy_policy import NumpyMlpPolicy
from agents.open_loop import OpenLoopLeader, PhasedOpenLoopLeaders
from agents.planning_cost import PlanCost, RolloutCost
from confine_env.core.engine import BatchEngine
from confine_env.core.params import Scenario, check_range
from confine_env.core.policy import leader_actions, observation_options

__all__ = ["PlanningLeader", "PlannerOptions", "PERTURBATIONS", "parse_planner_options"]

PERTURBATIONS = ("constant", "smooth", "knots", "pulse")


@dataclass(frozen=True)
class PlannerOptions:
    """The planner's settings. Defaults are the measured ones of ``docs/planning.md``.

    Attributes:
        candidates: rollouts per replan, the base policy's own included [-].
        horizon: how far each rollout looks ahead [time].
        period: control steps between replans; the perturbation acts over them [-].
        noise_scale: size of the perturbation, in action units (the box is [-1, 1]) [-].
        noise: perturbation family: ``constant`` (one uniform draw held over the period),
            ``smooth`` (Gaussian noise through a first-order filter of time constant ``period/2``
            steps), ``knots`` (linear between uniform draws every ``period / 2`` steps) or
            ``pulse`` (a uniform draw over the first half of the period, its negative over the
            second: the leader ends the period where the base policy alone would have put it,
            which an open-loop base needs, since it never corrects a displacement).
        cost: the rollout cost's weights.
        rtol: the rollouts' integrator tolerance; ``None`` uses the env's.
        lazy: skip the search where the base policy's own rollout is untroubled.
        seed: the perturbations' random seed.
        temperature: ``0`` keeps the cheapest candidate; above 0 the plan is the MPPI average of
            the candidates, weighted ``exp(-(c_k - c_min) / temperature)`` [cost units].
    """

    candidates: int = 32
    horizon: float = 4.0
    period: int = 10
    noise_scale: float = 0.5
    noise: str = "pulse"
    cost: PlanCost = field(default_factory=PlanCost)
    rtol: float | None = 1e-6
    lazy: bool = True
    seed: int = 0
    temperature: float = 0.0

    def __post_init__(self) -> None:
        check_range("candidates", self.candidates, 1, 100_000, integer=True)
        check_range("horizon", self.horizon, 0.0, None, low_open=True)
        check_range("period", self.period, 1, 100_000, integer=True)
        check_range("noise_scale", self.noise_scale, 0.0, 2.0)
        if self.noise not in PERTURBATIONS:
            raise ValueError(f"noise must be one of {PERTURBATIONS}, got {self.noise!r}")
        if not isinstance(self.cost, PlanCost):
            raise ValueError(f"cost must be a agents.planning_cost.PlanCost, got {type(self.cost).__name__}")
        if self.rtol is not None:
            check_range("rtol", self.rtol, 1e-14, 1e-2)
        check_range("temperature", self.temperature, 0.0, None)


def parse_planner_options(items: list[str] | None) -> dict:
    """``["horizon=6", "noise=knots"]`` (the command line's ``--planner KEY=VALUE``) as the keyword
    arguments of :class:`PlannerOptions`, each converted to its field's type.

    Raises:
        ValueError: an item without ``=``, an unknown key (listing the accepted ones) or a bad value.
    """
    defaults = PlannerOptions()
    fields = {f.name for f in dataclasses.fields(PlannerOptions) if f.name != "cost"}
    cost_fields = {f.name for f in dataclasses.fields(PlanCost)}
    out, cost = {}, {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"planner option {item!r}: expected KEY=VALUE")
        if key in fields:
            current = getattr(defaults, key)
            if key == "rtol":
                out[key] = None if value == "none" else float(value)
            elif isinstance(current, bool):
                if value not in ("true", "false"):
                    raise ValueError(f"planner option {key}: expected true or false, got {value!r}")
                out[key] = value == "true"
            else:
                out[key] = type(current)(value)
        elif key in cost_fields:
            cost[key] = float(value)
        else:
            raise ValueError(f"unknown planner option {key!r}; accepted: {sorted(fields | cost_fields)}")
    if cost:
        out["cost"] = PlanCost(**cost)
    return out


class PlanningLeader:
    """A planning leader with SB3's ``predict`` protocol, planning in the engine it is bound to.

    ``predict(obs, state, episode_start)`` returns the actions of every lane of the bound engine
    and a recurrent ``state`` (each lane's plan and its position in it): pass it back, as with
    any recurrent SB3 policy. ``obs`` must be the bound engine's current observation (checked).

    Args:
        base: the policy it corrects (anything with ``predict``: a loaded SB3 model, the open-loop
            leader), or ``None`` for random shooting.
        scenario: the task; rollouts run on a copy with the options' ``rtol``.
        options: :class:`PlannerOptions`; keyword arguments override single fields.
        engine: the engine to plan in (or call :meth:`bind`, or use :meth:`from_env`).
    """

    acts_for_all_leaders = True  # it plans every leader of a lane together (confine_env.core.policy.leader_actions)

    def __init__(self, base, scenario: Scenario, options: PlannerOptions | None = None,
                 engine: BatchEngine | None = None, **overrides):
        self.options = opts = dataclasses.replace(options or PlannerOptions(), **overrides)
        self.base = base
        self.scenario = scenario
        self.model_scenario = scenario if opts.rtol is None else dataclasses.replace(
            scenario, integrator=dataclasses.replace(scenario.integrator, rtol=opts.rtol))
        self.horizon_steps = max(1, int(round(opts.horizon / scenario.dt)))
        # steps over which a candidate's perturbation acts: the period, or all of it without a base
        self.perturb_steps = self.horizon_steps if base is None else min(opts.period, self.horizon_steps)
        # the rollouts call the base a few hundred times per replan: a numpy copy of an SB3 MLP
        self.rollout_base = (NumpyMlpPolicy.from_sb3(base) if hasattr(base, "model") else None) or base
        self.rng = np.random.default_rng(opts.seed)
        # the base reads its own observation (a set-encoded model): the rollouts and the real env give it that
        self.observation_options = dict(getattr(base, "observation_options", None) or {})
        self.engine = engine
        self.active = None
        self.searches = 0  # replans that searched over the candidates (the rest were lazy)
        self.replans = 0
        # seconds spent in: rollout engine steps, rollout policy calls, all planning, the real step's base call
        self.seconds = {"engine": 0.0, "policy": 0.0, "total": 0.0, "base": 0.0}

    @classmethod
    def from_env(cls, env, base, options: PlannerOptions | None = None, **overrides) -> PlanningLeader:
        """Plan in a ``ConfineEnv`` (wrapped or not) or a ``ConfineVectorEnv``."""
        engine = getattr(env, "engine", None) or env.unwrapped.engine
        return cls(base, engine.scenario, options, engine, **overrides)

    def bind(self, engine: BatchEngine, active: np.ndarray | None = None) -> None:
        """Plan in ``engine`` from now on; ``active`` (bool, per lane) limits the search to those lanes."""
        self.engine = engine
        self.active = None if active is None else np.asarray(active, dtype=bool)

    # ----------------------------------------------------------------- predict
    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        engine, obs = self._checked_engine(observation)
        b, m, period = engine.num_envs, engine.n_leaders, self.options.period
        if state is None:
            position = np.full(b, period, dtype=np.int64)
            plans = np.zeros((b, period, m, 2))
        else:
            state = np.asarray(state, dtype=np.float64).reshape(b, -1)
            position, plans = state[:, 0].astype(np.int64), state[:, 1:].reshape(b, period, m, 2).copy()
        if episode_start is not None:
            position[np.asarray(episode_start, bool).reshape(b)] = period
        due = position >= period
        if self.active is not None:
            plans[due & ~self.active] = 0.0  # a finished episode: its base policy alone, no search
            due &= self.active
        if due.any():
            lanes = np.flatnonzero(due)
            start = time.perf_counter()
            plans[lanes] = self._plan(engine, lanes)
            self.seconds["total"] += time.perf_counter() - start
            position[lanes] = 0
        step = np.minimum(position, period - 1)
        t0 = time.perf_counter()
        base = self._actions(self.base, engine, obs)
        self.seconds["base"] += time.perf_counter() - t0
        action = np.clip(base + plans[np.arange(b), step], -1.0, 1.0)
        new_state = np.concatenate([(position + 1)[:, None].astype(np.float64), plans.reshape(b, -1)], axis=1)
        if m == 1:
            action = action[:, 0]
        return (action if np.ndim(observation) == 2 else action[0]), new_state

    def _checked_engine(self, observation) -> tuple[BatchEngine, np.ndarray]:
        """The bound engine and every agent's observation in it, ``(B, M, D)``, which ``observation`` must match."""
        engine = self.engine
        if engine is None:
            raise ValueError("PlanningLeader has no engine to plan in: build it with PlanningLeader.from_env(env, "
                             "base) or call bind(engine)")
        obs = np.asarray(observation, dtype=np.float32).reshape(-1, engine.obs_size)
        current = engine.observe()
        if obs.shape[0] != engine.num_envs or not np.array_equal(obs, current[:, 0]):
            raise ValueError("PlanningLeader: the observation is not the current state of the engine it plans in "
                             f"({engine.num_envs} lanes); bind it to the env that produced the observation, "
                             "without observation wrappers (VecNormalize) in between")
        return engine, current

    # ---------------------------------------------------------------- planning
    def _plan(self, engine: BatchEngine, lanes: np.ndarray) -> np.ndarray:
        """The chosen perturbations ``(len(lanes), period, M, 2)`` for ``lanes`` of ``engine``."""
        opts = self.options
        self.replans += len(lanes)
        snap = engine.snapshot(lanes)
        chosen = np.zeros((len(lanes), opts.period, engine.n_leaders, 2))
        search = np.arange(len(lanes))
        if opts.lazy and self.base is not None:  # first the base policy alone
            cost = self._rollout(snap, np.zeros((len(lanes), 1, self.perturb_steps, engine.n_leaders, 2)))
            search = np.flatnonzero(~cost.untroubled)
        if len(search) == 0 or opts.candidates == 1:
            return chosen
        self.searches += len(search)
        sub = {name: value[..., search] for name, value in snap.items()}
        eps = self._perturbations(len(search), engine.n_leaders)
        cost = self._rollout(sub, eps).total.reshape(len(search), opts.candidates)
        if opts.temperature > 0.0:  # MPPI: the candidates' average, the cheaper ones weighted more
            weights = np.exp(-(cost - cost.min(axis=1, keepdims=True)) / opts.temperature)
            weights /= weights.sum(axis=1, keepdims=True)
            chosen[search] = np.einsum("nk,nk...->n...", weights, eps[:, :, :opts.period])
        else:
            best = cost.argmin(axis=1)  # ties: the lowest index, the base policy
            chosen[search] = eps[np.arange(len(search)), best, :opts.period]
        return chosen

    def _perturbations(self, n: int, m: int) -> np.ndarray:
        """``(n, K, perturb_steps, M, 2)``; candidate 0 of each lane is zero."""
        opts = self.options
        k, steps = opts.candidates, self.perturb_steps
        if opts.noise == "constant":
            eps = np.repeat(self.rng.uniform(-1.0, 1.0, (n, k, 1, m, 2)), steps, axis=2)
        elif opts.noise == "smooth":
            white = self.rng.standard_normal((n, k, steps, m, 2))
            eps = np.empty_like(white)
            a = 1.0 / max(1.0, opts.period / 2.0)
            eps[:, :, 0] = white[:, :, 0]
            for s in range(1, steps):  # first-order low-pass with unit stationary variance
                eps[:, :, s] = (1.0 - a) * eps[:, :, s - 1] + np.sqrt(a * (2.0 - a)) * white[:, :, s]
            eps = np.clip(eps / 2.0, -1.0, 1.0)
        elif opts.noise == "pulse":  # +u then -u: the leader ends the period where the base would have it
            u = self.rng.uniform(-1.0, 1.0, (n, k, 1, m, 2))
            half = np.where(np.arange(steps) < max(1, min(opts.period, steps) // 2), 1.0, -1.0)
            half[min(opts.period, steps):] = 0.0
            eps = u * half[None, None, :, None, None]
        else:  # knots
            spacing = max(1, opts.period // 2)
            knots = self.rng.uniform(-1.0, 1.0, (n, k, steps // spacing + 2, m, 2))
            s = np.arange(steps) / spacing
            i = s.astype(np.int64)
            frac = (s - i)[None, None, :, None, None]
            eps = knots[:, :, i] * (1.0 - frac) + knots[:, :, i + 1] * frac
        eps *= opts.noise_scale
        eps[:, 0] = 0.0
        return eps

    def _rollout(self, snap: dict, eps: np.ndarray) -> RolloutCost:
        """Roll out every (lane, candidate) pair of ``eps (n, K, steps, M, 2)`` from ``snap``."""
        n, k = eps.shape[0], eps.shape[1]
        engine = BatchEngine(self.model_scenario, n * k, **observation_options(self))
        engine.restore({name: np.repeat(value, k, axis=-1) for name, value in snap.items()})
        eps = eps.reshape(n * k, *eps.shape[2:])
        cost = RolloutCost(self.options.cost, n * k, self.horizon_steps, self.scenario.physics.R)
        obs = engine.observe()
        clock, seconds = time.perf_counter, self.seconds
        for s in range(self.horizon_steps):
            t0 = clock()
            action = self._actions(self.rollout_base, engine, obs)
            t1 = clock()
            if s < eps.shape[1]:
                action = action + eps[:, s]
            res = engine.step(action)
            seconds["policy"] += t1 - t0
            seconds["engine"] += clock() - t1
            cost.add_step(s, engine.fol, engine.target_pos, engine.confined, res.terminated)
            if not cost.alive.any():
                break
            obs = res.obs
        return cost

    @staticmethod
    def _actions(policy, engine: BatchEngine, obs: np.ndarray) -> np.ndarray:
        """The policy's actions ``(B, M, 2)`` in the lanes of ``engine``, zero for no policy."""
        b, m = obs.shape[0], obs.shape[1]
        if policy is None:
            return np.zeros((b, m, 2))
        if isinstance(policy, (OpenLoopLeader, PhasedOpenLoopLeaders)):  # its state is the step count
            action, _ = policy.predict(obs[:, 0], state=engine.steps.copy())
            return np.asarray(action, dtype=np.float64).reshape(b, m, 2)
        return leader_actions(policy, obs, None, np.zeros(b, dtype=bool))[0]
