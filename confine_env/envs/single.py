"""``ConfineEnv``: the single-leader Gymnasium environment, a batch of one over the engine."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from confine_env.core.engine import BatchEngine, action_space, check_action
from confine_env.core.randomization import Randomization, draw_scenario, randomized_slots
from confine_env.core.rendering import RENDER_FPS, RenderingMixin
from confine_env.core.scenarios import make_scenario
from confine_env.envs.episode_length import EpisodeLengthSpec

__all__ = ["ConfineEnv"]


class ConfineEnv(EpisodeLengthSpec, RenderingMixin, gym.Env):
    """One repulsive leader confines N damped double-integrator followers about a moving target.

    ## Description
    Elamvazhuthi, Wilson and Berman, "Confinement Control of Double Integrators using Partially
    Periodic Leader Trajectories". Followers obey eq:MainSys,
    ``dv_i/dt = A (p_i - p_l) / |p_i - p_l|^(2 alpha) - k v_i``; the leader can only push. The
    task is the paper's Definition of R-confinement about ``gamma(t/T)``: keep every follower
    strictly within R of the target while the leader stays at least R away from it. The action
    is the leader's velocity, held over each control interval ``dt``; the followers are
    integrated with an error-controlled Dormand-Prince 5(4) scheme (local tolerance 1e-10,
    agreement with DOP853 at rtol 1e-12 to better than 1e-6 over a whole Case 1 episode).

    ## Action Space
    ``Box(-1, 1, (2,), float64)``: the leader velocity divided by ``leader_max_speed``. Finite
    actions outside the box act as the nearest admissible action (component-wise clip). NaN,
    inf or a wrong shape raise ``ValueError``. float64 because the paper's open-loop chords clear
    the keep-out circle by about 1e-9 R, which float32 rounding undoes; float32 actions (those of
    SB3 policies) are in the space as well.

    ## Observation Space
    ``Box(low, high, (6 + 4N,), float32)``, all relative to the target:

    | Num | Observation | Min | Max |
    |---|---|---|---|
    | 0, 1 | leader position minus target, / R | -10 | 10 |
    | 2, 3 | target velocity gamma'(t/T) / T, / leader_max_speed | -10 | 10 |
    | 4, 5 | leader velocity applied in the last step, / leader_max_speed | -1 | 1 |
    | 6 + 4i, 7 + 4i | follower i position minus target, / R | -10 | 10 |
    | 8 + 4i, 9 + 4i | follower i velocity, / velocity_scale | -10 | 10 |

    ``velocity_scale = R sqrt(A (alpha - 1)) / R^alpha``. Values beyond the bounds are clipped.
    There is no clock in the observation: the task is the same at every time.
    ``observation_encoding="sorted"`` lists followers by decreasing distance from the target
    (invariant to follower labels). ``observation_encoding="set"`` with ``max_followers=K``
    (default N) gives ``Box(low, high, (6 + 5K,), float32)``: each of K slots holds a follower's
    four entries and a presence flag (1, or 0 and all zeros for a padding slot), so one policy
    serves every N up to K (:mod:`confine_env.core.observations`, and
    :class:`agents.set_features.FollowerSetExtractor` for a permutation-invariant SB3 policy).

    ## Rewards
    Per step, with ``d_i`` the follower-target distances after the step:
    ``r = mean_i 1[d_i < R] - outside_penalty * mean_i min(max(0, d_i/R - 1), escape_factor - 1)
    - tracking_penalty * mean_i min(d_i/R, escape_factor) - keepout_penalty * cost
    - leash_penalty * min(max(0, e/R - leash_factor), 1)
    - keepout_margin_penalty * min(max(0, 1 - (a/R - 1) / keepout_margin), 1)``, with ``e`` the
    leader-target distance and ``a`` the leader's closest approach to the target in the step.
    ``shaping_weight=w > 0`` (off by default) adds ``shaping_gamma * Phi(s') - Phi(s)`` with the
    potential ``Phi = -w * mean_i min(d_i/R, escape_factor)`` (0 where the episode terminates):
    potential-based shaping, which keeps the optimal policies.
    ``info["cost"]`` is 1 when the leader came closer than R to the
    target at any time during the step (exact on the step's chord), else 0: the constrained-RL
    convention. ``keepout_penalty`` defaults to 0.

    ## Starting State
    Followers are drawn uniformly from the 4-ball of radius ``init_radius`` about
    ``(gamma(0), 0, 0)`` in ``(x, y, v_x, v_y)`` (docs: notes on the paper, errata 4 and 5). The leader starts on
    its orbit circle of radius ``rho = R / cos(omega dt / 2)`` about gamma(0), at angle
    ``leader_start_phase`` (random if ``None``). ``reset(options=...)`` accepts ``"followers"``
    ((N, 4) absolute states), ``"leader"`` ((2,)) and ``"init_radius"``.

    ## Episode End
    Termination: a follower is farther than ``escape_factor * R`` from the target, or the
    integrator could not meet its tolerance (the state is left at the start of the step and no
    NaN is ever returned), or, with ``terminate_on_violation=True``, as soon as the Definition is
    violated. ``info["termination_reason"]`` says which, as an integer code:

    | code | name | meaning |
    |---|---|---|
    | 0 | none | not terminated |
    | 1 | follower_escaped | a follower is beyond ``escape_factor * R`` |
    | 2 | integration_failed | the integrator could not meet its tolerance |
    | 3 | confinement_violated | ``terminate_on_violation`` and the Definition was violated |
    | 4 | leader_left_leash | ``terminate_on_leash`` and the leader is beyond ``leash_factor * R`` |

    (``confine_env.core.engine.TERMINATION_REASONS[code]`` is the name.) Truncation: after
    ``ceil(horizon / dt)`` steps; ``horizon`` defaults to the scenario's T (the paper's final
    time). The env truncates itself because the step count depends on ``dt`` and the scenario;
    ``env.spec.max_episode_steps`` is that count for every scenario and override (the registered
    spec has none), so time-aware wrappers see the true length. Re-making from a made env's spec
    with another ``horizon`` or ``dt`` keeps that spec's ``TimeLimit``: pass
    ``max_episode_steps=-1`` to ``gym.make`` then.

    ``info`` has the same keys and dtypes after every reset and step: ``"t"``, ``"followers"``
    ((N, 4) absolute ``[x, y, vx, vy]``), ``"leader"`` (2,), ``"leader_velocity"`` (2,, physical
    units), ``"target"`` (2,), ``"confined"`` (whether the Definition has held at every control
    instant and on every leader chord so far), ``"cost"``, ``"leader_distance"`` (the leader's
    closest approach to the target during the step), ``"termination_reason"`` (int) and
    ``"substeps"``.

    ## Arguments
    ``gym.make("confine_env/Confine-v0", scenario="case1", render_mode=None,
    observation_encoding="plain", max_followers=None, randomization=None, **overrides)``.
    ``scenario`` is ``"case1"``, ``"case2"``, ``"pheeno"`` or a :class:`~confine_env.core.params.Scenario`.
    ``overrides`` are any field of
    :class:`~confine_env.core.params.Physics` (``A``, ``k``, ``alpha``, ``R``, consensus gains, ``graph``:
    edges or ``"ring"``/``"complete"``), :class:`~confine_env.core.params.Scenario` (``n_followers``,
    ``init_radius``, ``dt``, ``horizon``, ``trajectory``), its groups
    :class:`~confine_env.core.params.Leader` (``omega``, ``leader_max_speed``, ``residual``, ...),
    :class:`~confine_env.core.params.RewardOptions` (``tracking_penalty``, ...),
    :class:`~confine_env.core.params.Integrator` (``method``, ``rtol``, ``atol``, ``max_substeps``) and
    :class:`~confine_env.core.params.Robot` (``robot_heading_kp``, ...; with ``follower_model="unicycle"``).
    Their defaults are the table in :mod:`confine_env.core.scenarios`. An unknown keyword raises
    ``TypeError``; a value out of range raises ``ValueError`` naming the parameter and its range.

    ``gym.make("confine_env/ConfineResidual-v0", ...)`` is the same env with ``residual=-1,
    residual_scale=0.5`` (the policy corrects the paper's clockwise open loop): the id the shipped
    single-leader models are played on, which their model cards name (``env_id``).

    ``randomization=True`` (or a dict of :class:`~confine_env.core.randomization.Randomization`
    fields) draws a new scenario at every reset from the env's generator: the target path, A, k,
    alpha, N and the initial ball (reproducible with ``reset(seed=...)``); it needs
    ``observation_encoding="set"``, with ``max_followers`` defaulting to the largest N drawn.

    ## Version History
    * v0: initial release.

    ## Example
    >>> import gymnasium as gym
    >>> import numpy as np
    >>> import confine_env
    >>> env = gym.make("confine_env/Confine-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["followers"].shape
    ((18,), (3, 4))
    >>> obs, reward, terminated, truncated, info = env.step(np.array([0.0, 0.5]))
    >>> float(reward), terminated, truncated, info["confined"], info["cost"]
    (1.0, False, False, True, 0.0)
    >>> info["leader_velocity"]
    array([0. , 7.5])
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": RENDER_FPS}

    def __init__(self, scenario="case1", render_mode: str | None = None,
                 observation_encoding: str = "plain", max_followers: int | None = None,
                 randomization: Randomization | dict | bool | None = None, **overrides: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.randomization = Randomization.from_options(randomization)
        if self.randomization is not None:
            max_followers = randomized_slots(self.randomization, overrides, observation_encoding, max_followers)
            overrides.setdefault("n_followers", self.randomization.n_followers[1])  # the space's N until a draw
        self.scenario = make_scenario(scenario, caller="ConfineEnv.__init__", **overrides)
        self._base_scenario = self.scenario
        if self.scenario.leader.count != 1:
            raise ValueError(f"n_leaders must be 1 for ConfineEnv (use confine_env.multi_leader_v1), "
                             f"got {self.scenario.leader.count}")
        self.render_mode = render_mode
        self._encoding = (observation_encoding, max_followers)
        self.engine = BatchEngine(self.scenario, 1, observation_encoding, max_followers=max_followers)
        self.action_space = action_space()
        self.observation_space = self.engine.observation_space()
        self._renderer = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self.randomization is not None:  # a new scenario from the env's own generator, then the episode
            self.scenario = draw_scenario(self._base_scenario, self.randomization, self.np_random)
            self.engine = BatchEngine(self.scenario, 1, self._encoding[0], max_followers=self._encoding[1])
        self.engine.reset(np.zeros(1, dtype=np.int64), [self.np_random], options)
        if self._renderer is not None:
            self._renderer.clear()
        if self.render_mode == "human":
            self.render()
        return self.engine.observe()[0, 0], self.engine.lane_info(0)

    def step(self, action):
        res = self.engine.step(check_action(action, (2,)))
        if self.render_mode == "human":
            self.render()
        return (res.obs[0, 0], float(res.reward[0]), bool(res.terminated[0]), bool(res.truncated[0]),
                self.engine.lane_info(0))
