"""``ConfineSB3VecEnv``: stable-baselines3's ``VecEnv`` over the native batch, one row per agent.

SB3 does not accept Gymnasium ``VectorEnv``s, and ``DummyVecEnv``/``SubprocVecEnv`` step one
Python env at a time. This adapter steps all B episodes in one engine call
(:class:`~confine_env.core.episodes.EpisodeBatch`, SAME_STEP autoreset) and speaks SB3's protocol:
autoreset in the same step, ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` for episodes that end (so PPO bootstraps truncated episodes),
``seed()`` applied at the next ``reset()``, and ``get_attr``/``set_attr``/``env_method`` on the
episode batch (the same object for every index).

With ``n_leaders=M`` the rows are the ``B x M`` agents, row ``b * M + j`` being leader j of
episode b: its own observation (the multi-leader env's, :mod:`confine_env.core.observations`), the
episode's team reward and the episode's end. One SB3 policy trained on it is a policy shared by
all leaders (parameter sharing, as in independent PPO with shared weights), with no per-episode
Python loop. With M = 1 the rows are the episodes of the single-leader env.

Requires the ``train`` extra (``pip install "confine-env[train]"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as error:  # the module's one framework: say which extra brings it
    raise ModuleNotFoundError(f'{__name__} needs stable-baselines3: pip install "confine-env[train]" ({error})',
                              name="stable_baselines3") from error

from confine_env.core.engine import action_space, check_action, reason_name
from confine_env.core.episodes import EpisodeBatch
from confine_env.core.scenarios import make_scenario

__all__ = ["ConfineSB3VecEnv", "ConcatSB3VecEnv", "RandomizedSB3VecEnv", "make_sb3_vec_env"]


class _CheckedRows:
    """SB3's ``indices`` as a list of rows in ``0 .. num_envs - 1``: negative rows count from the end,
    as in ``DummyVecEnv``, and a row outside the env is an ``IndexError`` rather than ignored."""

    num_envs: int

    def _get_indices(self, indices) -> list[int]:
        out = []
        for i in super()._get_indices(indices):  # SB3's reading of None / an int / a list
            if not -self.num_envs <= int(i) < self.num_envs:
                raise IndexError(f"row index {i} is out of range for a VecEnv of num_envs={self.num_envs} rows")
            out.append(int(i) % self.num_envs)
        return out


class ConfineSB3VecEnv(_CheckedRows, VecEnv):
    """SB3 ``VecEnv`` with ``num_envs`` native episodes of ``n_leaders`` leaders each, so
    ``num_envs * n_leaders`` rows; other keywords are the env's (``scenario``, overrides,
    ``observation_encoding``, ``num_threads``). With ``render_mode="rgb_array"``, ``get_images``
    gives each row its episode's frame, so SB3's ``render()`` and ``VecVideoRecorder`` work."""

    _renderer = None

    def __init__(self, num_envs: int = 1, n_leaders: int = 1, scenario="case1", observation_encoding: str = "plain",
                 num_threads: int = 1, max_followers: int | None = None, render_mode: str | None = None,
                 **overrides: Any):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array' for ConfineSB3VecEnv, got {render_mode!r}")
        self._render_mode, self._renderer = render_mode, None  # SB3's VecEnv.__init__ asks get_attr for it
        sc = make_scenario(scenario, caller="ConfineSB3VecEnv.__init__", n_leaders=n_leaders, **overrides)
        self.episodes = EpisodeBatch(sc, num_envs, observation_encoding, num_threads, AutoresetMode.SAME_STEP,
                                     max_followers)
        self.n_episodes, self.n_leaders = self.episodes.num_envs, sc.leader.count
        super().__init__(self.n_episodes * self.n_leaders, self.episodes.engine.observation_space(), action_space())
        self._actions: np.ndarray | None = None

    @property
    def scenario(self):
        return self.episodes.engine.scenario

    def _rows(self, per_lane: np.ndarray) -> np.ndarray:
        """A per-episode array repeated for each of its leaders' rows."""
        return np.repeat(per_lane, self.n_leaders, axis=0)

    def reset(self) -> np.ndarray:
        # SB3's seed() numbers the rows seed + i; the episodes (one per lane) are seeded seed + b, so
        # with one leader lane b gets exactly the seed SB3 gave row b
        first = self._seeds[0] if self._seeds else None
        options = self._options[0] if self._options and self._options[0] else None
        obs, _ = self.episodes.reset(first, options)
        if self._renderer is not None:
            self._renderer.clear()
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = check_action(np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 2),
                                     (self.num_envs, 2)).reshape(self.n_episodes, self.n_leaders, 2)

    def step_wait(self):
        out = self.episodes.step(self._actions)
        dones = self._rows(out.ended)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for lane in np.flatnonzero(out.ended):
            truncated = bool(out.truncated[lane] and not out.terminated[lane])
            for j in range(self.n_leaders):
                infos[lane * self.n_leaders + j] = {
                    "terminal_observation": out.final_obs[lane, j],
                    "TimeLimit.truncated": truncated,
                    "confined": bool(out.final_info["confined"][lane]),
                    "termination_reason": int(out.final_info["termination_reason"][lane]),
                    "termination_name": reason_name(out.final_info["termination_reason"][lane]),
                }
        return out.obs.reshape(self.num_envs, -1), self._rows(out.reward).astype(np.float32), dones, infos

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        if attr_name == "render_mode":  # SB3 asks at construction
            return [self._render_mode for _ in self._get_indices(indices)]
        target = self if attr_name == "scenario" else self.episodes
        return [getattr(target, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        self._get_indices(indices)  # the rows share one episode batch, but a bad row is still an error
        setattr(self.episodes, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        method = getattr(self.episodes, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> list[np.ndarray | None]:
        if self._render_mode is None:
            return [None for _ in range(self.num_envs)]
        if self._renderer is None:
            from confine_env.core.rendering import RENDER_FPS, Renderer

            self._renderer = Renderer(self.scenario, self._render_mode, RENDER_FPS)
        frames = self._renderer.frames(self.episodes.engine)
        return [frame for frame in frames for _ in range(self.n_leaders)]


class ConcatSB3VecEnv(_CheckedRows, VecEnv):
    """Several :class:`ConfineSB3VecEnv` side by side as one SB3 ``VecEnv``: the rows of the first,
    then those of the second, and so on. Its use is training one policy on several follower
    counts (or initial balls) at once: with ``observation_encoding="set"`` and a common ``max_followers`` every part
    has the same observation space (:func:`make_sb3_vec_env` builds it from a list of counts).

    ``seed(s)`` seeds row i with ``s + i`` across the parts, as for a single ``ConfineSB3VecEnv``.
    """

    def __init__(self, parts: list[ConfineSB3VecEnv]):
        if not parts:
            raise ValueError("ConcatSB3VecEnv needs at least one part")
        space = parts[0].observation_space
        for part in parts[1:]:
            if part.observation_space != space:
                raise ValueError(f"every part needs the same observation space (observation_encoding='set' with "
                                 f"one max_followers), got {space.shape} and {part.observation_space.shape}")
        self.parts = parts
        self._starts = np.cumsum([0] + [p.num_envs for p in parts])
        super().__init__(int(self._starts[-1]), space, parts[0].action_space)

    def _split(self, rows: np.ndarray) -> list[np.ndarray]:
        return [rows[a:b] for a, b in zip(self._starts[:-1], self._starts[1:])]

    def _located(self, indices) -> list[tuple[ConfineSB3VecEnv, int]]:
        rows = self._get_indices(indices)
        return [(self.parts[k], i - self._starts[k]) for i in rows
                for k in [int(np.searchsorted(self._starts, i, side="right")) - 1]]

    def seed(self, seed: int | None = None):
        return [s for start, part in zip(self._starts, self.parts)
                for s in part.seed(None if seed is None else seed + int(start))]

    def set_options(self, options=None) -> None:
        for part in self.parts:
            part.set_options(options)

    def reset(self) -> np.ndarray:
        obs = np.concatenate([part.reset() for part in self.parts])
        self.reset_infos = [info for part in self.parts for info in part.reset_infos]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        for part, rows in zip(self.parts, self._split(np.asarray(actions))):
            part.step_async(rows)

    def step_wait(self):
        results = [part.step_wait() for part in self.parts]
        obs, rewards, dones, infos = zip(*results)
        return np.concatenate(obs), np.concatenate(rewards), np.concatenate(dones), [i for part in infos for i in part]

    def close(self) -> None:
        for part in self.parts:
            part.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [part.get_attr(attr_name, [row])[0] for part, row in self._located(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for part, row in self._located(indices):
            part.set_attr(attr_name, value, [row])

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [part.env_method(method_name, *method_args, indices=[row], **method_kwargs)[0]
                for part, row in self._located(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> list[np.ndarray | None]:
        return [image for part in self.parts for image in part.get_images()]


def _even_split(total: int, parts: int) -> list[int]:
    """``total`` lanes in ``parts`` parts as even as possible, the first parts taking the remainder."""
    share, extra = divmod(int(total), int(parts))
    return [share + (k < extra) for k in range(int(parts))]


class RandomizedSB3VecEnv(ConcatSB3VecEnv):
    """Domain randomisation for training: ``groups`` groups of lanes, each playing a scenario drawn
    with :func:`confine_env.core.randomization.draw_scenario` (its own N, physics, target path and
    initial ball). Every ``redraw_every`` steps every group gets a new scenario: the episodes then
    running end as truncated (SB3 bootstraps them), and the lanes restart in the new scenarios.

    The observation is the set encoding with ``max_followers`` slots (default the largest N the
    ranges allow). ``seed(s)`` makes the whole sequence of scenarios and episodes reproducible.
    Other keywords are scenario options applied before the draw (``residual``, ``horizon``,
    ``tracking_penalty``, ...); those the draw sets are refused.

    With ``curriculum=`` (a :class:`~confine_env.core.curriculum.Curriculum` or a dict of its
    fields) instead of ``randomization=``, the groups draw from the curriculum's current level, and
    at a redraw the next level begins once the current one is passed
    (:class:`~confine_env.core.curriculum.CurriculumProgress`, in ``self.progress``).
    """

    def __init__(self, num_envs: int = 16, groups: int = 8, redraw_every: int = 1500, randomization=None,
                 scenario="case1", max_followers: int | None = None, observation_encoding: str = "set",
                 curriculum=None, **overrides: Any):
        from confine_env.core.curriculum import Curriculum, CurriculumProgress
        from confine_env.core.params import check_range
        from confine_env.core.randomization import Randomization, randomized_slots

        check_range("groups", groups, 1, num_envs, integer=True)
        check_range("redraw_every", redraw_every, 1, None, integer=True)
        self.progress = None
        if curriculum is not None:
            if randomization not in (None, False):
                raise ValueError("give randomization= or curriculum= (whose levels are randomisations), not both")
            self.progress = CurriculumProgress(Curriculum.from_options(curriculum))
            self.randomization = self.progress.randomization
            max_followers = max_followers or self.progress.curriculum.max_followers
        else:
            self.randomization = Randomization.from_options(randomization if randomization is not None else True)
        self.max_followers = randomized_slots(self.randomization, overrides, observation_encoding, max_followers)
        self.base = make_scenario(scenario, caller="RandomizedSB3VecEnv.__init__", **overrides)
        self.redraw_every = int(redraw_every)
        self._sizes = _even_split(num_envs, groups)
        self._rng = np.random.default_rng()
        super().__init__(self._draw_parts())

    def _draw_parts(self) -> list[ConfineSB3VecEnv]:
        from confine_env.core.randomization import draw_scenario

        parts = []
        for size in self._sizes:
            scenario = draw_scenario(self.base, self.randomization, self._rng)
            part = ConfineSB3VecEnv(size, scenario=scenario, observation_encoding="set",
                                    max_followers=self.max_followers)
            part.seed(int(self._rng.integers(2**31)))  # its lanes' streams follow from this env's seed
            parts.append(part)
        return parts

    def seed(self, seed: int | None = None):
        self._rng = np.random.default_rng(seed)
        return [seed] * self.num_envs

    def reset(self) -> np.ndarray:
        self.parts = self._draw_parts()
        self._steps = 0  # steps since this reset (the parts refuse a step before the first reset)
        return super().reset()

    def step_wait(self):
        obs, rewards, dones, infos = super().step_wait()
        self._steps += 1
        if self.progress is not None:  # each ended episode once (its first leader's row)
            rows = np.flatnonzero(dones)
            rows = rows[rows % self.base.leader.count == 0]
            self.progress.record(len(rows), sum(bool(infos[row].get("confined")) for row in rows))
        if self._steps % self.redraw_every == 0:  # new scenarios: every running episode ends here
            if self.progress is not None and self.progress.advance():
                self.randomization = self.progress.randomization
            for row in np.flatnonzero(~dones):
                infos[row] = {"terminal_observation": obs[row], "TimeLimit.truncated": True}
            dones = np.ones_like(dones)
            self.parts = self._draw_parts()
            obs = np.concatenate([part.reset() for part in self.parts])
        return obs, rewards, dones, infos


_MIXTURE_KEYWORDS = ("init_radius", "horizon")  # a list splits the episodes over its values


def make_sb3_vec_env(num_envs: int = 1, n_followers: int | list[int] | None = None, **kwargs: Any) -> VecEnv:
    """A :class:`ConfineSB3VecEnv`; with a list ``n_followers=[1, 3, 5, 10]``, a
    :class:`ConcatSB3VecEnv` with ``num_envs`` episodes split as evenly as possible over those
    counts (the first parts take the remainder), set-encoded with ``max_followers`` (default
    the largest count); with a list ``init_radius=[0.1, 0.2, 0.4]``, likewise a
    :class:`ConcatSB3VecEnv` with the episodes split over those initial balls (a mixture of start
    difficulties, for training), and likewise with a list ``horizon=[2.0, 30.0]`` (short episodes
    beside full ones: more starts per step of training, bootstrapped at their truncation); with
    ``randomization=`` (``True`` or a dict of
    :class:`~confine_env.core.randomization.Randomization` fields), a :class:`RandomizedSB3VecEnv`
    (``randomization_groups``, at most ``num_envs``, and ``redraw_every`` are its ``groups`` and
    ``redraw_every``); likewise with ``curriculum=``
    (:class:`~confine_env.core.curriculum.Curriculum`)."""
    if kwargs.get("curriculum") is None:
        kwargs.pop("curriculum", None)
    if kwargs.get("randomization") not in (None, False) or "curriculum" in kwargs:
        if n_followers is not None:
            raise ValueError("with randomization= the follower count is drawn: set randomization={'n_followers': "
                             "[low, high]} instead of n_followers")
        groups = min(int(kwargs.pop("randomization_groups", 8)), int(num_envs))  # a small env: one lane per group
        return RandomizedSB3VecEnv(num_envs, groups=groups, **kwargs)
    mixed = [key for key in _MIXTURE_KEYWORDS if isinstance(kwargs.get(key), (list, tuple))]
    if len(mixed) > 1:
        raise ValueError(f"only one of {', '.join(_MIXTURE_KEYWORDS)} can be a list, got lists for {mixed}")
    if mixed:
        key = mixed[0]
        if isinstance(n_followers, (list, tuple)):
            raise ValueError(f"{key} and n_followers cannot both be lists")
        values = [float(v) for v in kwargs[key]]
        if not values or num_envs < len(values):
            raise ValueError(f"{key} as a list needs 1 to num_envs={num_envs} values, got {kwargs[key]!r}")
        extra = {} if n_followers is None else {"n_followers": n_followers}
        rest = {k: v for k, v in kwargs.items() if k != key}
        return ConcatSB3VecEnv([ConfineSB3VecEnv(size, **{key: v}, **extra, **rest)
                                for size, v in zip(_even_split(num_envs, len(values)), values)])
    if not isinstance(n_followers, (list, tuple)):
        extra = {} if n_followers is None else {"n_followers": n_followers}
        return ConfineSB3VecEnv(num_envs, **extra, **kwargs)
    counts = [int(n) for n in n_followers]
    if not counts or num_envs < len(counts):
        raise ValueError(f"n_followers as a list needs 1 to num_envs={num_envs} counts, got {n_followers!r}")
    kwargs.setdefault("observation_encoding", "set")
    kwargs.setdefault("max_followers", max(counts))
    if kwargs["observation_encoding"] != "set":
        raise ValueError("n_followers as a list needs observation_encoding='set', "
                         f"got {kwargs['observation_encoding']!r}")
    return ConcatSB3VecEnv([ConfineSB3VecEnv(size, n_followers=n, **kwargs)
                            for size, n in zip(_even_split(num_envs, len(counts)), counts)])
