"""A success-threshold curriculum over the randomisation's ranges, advanced by the learner's own success.

A :class:`Curriculum` is an ordered list of levels, each a
:class:`~confine_env.core.randomization.Randomization` (the ranges the scenarios of that level are
drawn from: a slow target first, for instance, then Case 1's speed). Training starts at level 0.
:class:`CurriculumProgress` counts the training episodes that end while a level is played. When at
least ``min_episodes`` have ended and the fraction of the last ``min_episodes`` of them that ended
confined (the Definition held to the episode's end) reaches ``threshold``, the next level begins
at the next redraw of the scenarios. The window is the learner's recent success: early failures at
a level do not hold back a learner that has since learnt it. The last level is kept once it is
reached. Episodes cut short by a redraw count for nothing: they neither succeeded nor failed.

:class:`~confine_env.wrappers.sb3.RandomizedSB3VecEnv` takes ``curriculum=`` and plays it in the
batched engine (its groups of lanes draw from the current level); ``confine train`` takes it as an
env option. Model selection and evaluation use the scenario they are given, never a level.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from confine_env.core.params import check_range
from confine_env.core.randomization import Randomization

__all__ = ["Curriculum", "CurriculumProgress"]


@dataclass(frozen=True)
class Curriculum:
    """Levels and the rule that advances them.

    Attributes:
        levels: the levels, easiest first, each a :class:`Randomization` (or a dict of its fields) [-].
        threshold: the fraction of a level's last ``min_episodes`` ended episodes that must have
            ended confined to advance [-].
        min_episodes: the ended episodes a level needs before the fraction is read, and the
            window it is read over [-].
    """

    levels: tuple[Randomization, ...]
    threshold: float = 0.5
    min_episodes: int = 64

    def __post_init__(self) -> None:
        levels = tuple(Randomization.from_options(level) for level in self.levels)
        if not levels or any(level is None for level in levels):
            raise ValueError(f"curriculum levels must be a non-empty list of Randomization fields, got {self.levels!r}")
        object.__setattr__(self, "levels", levels)
        check_range("threshold", self.threshold, 0.0, 1.0)
        check_range("min_episodes", self.min_episodes, 1, None, integer=True)

    @classmethod
    def from_options(cls, options: Curriculum | dict | None) -> Curriculum | None:
        """``None``: no curriculum; a mapping: the fields (``levels`` a list of dicts)."""
        if options is None or isinstance(options, cls):
            return options
        if isinstance(options, dict):
            unknown = set(options) - {"levels", "threshold", "min_episodes"}
            if unknown:
                raise ValueError(f"curriculum takes levels, threshold and min_episodes, got {sorted(unknown)}")
            return cls(**{**options, "levels": tuple(options.get("levels") or ())})
        raise ValueError(f"curriculum must be None, a dict of Curriculum fields or a Curriculum, got {options!r}")

    @property
    def max_followers(self) -> int:
        """The largest N any level draws (the set encoding's slots)."""
        return max(level.n_followers[1] for level in self.levels)


@dataclass
class CurriculumProgress:
    """Where training is in a :class:`Curriculum`, and the episodes counted at the current level."""

    curriculum: Curriculum
    level: int = 0
    episodes: int = 0
    confined: int = 0
    history: list[tuple[int, int, int]] = field(default_factory=list)  # (level, episodes, confined) of each level left
    recent: deque = field(init=False)  # the last min_episodes outcomes at this level

    def __post_init__(self) -> None:
        self.recent = deque(maxlen=self.curriculum.min_episodes)

    @property
    def randomization(self) -> Randomization:
        return self.curriculum.levels[self.level]

    def record(self, ended: int, confined: int) -> None:
        """``ended`` episodes ended at the current level, ``confined`` of them confined."""
        self.episodes += int(ended)
        self.confined += int(confined)
        self.recent.extend([True] * int(confined) + [False] * (int(ended) - int(confined)))

    def advance(self) -> bool:
        """Move to the next level if the current one is passed (at a redraw); whether it moved."""
        c = self.curriculum
        passed = len(self.recent) == c.min_episodes and sum(self.recent) >= c.threshold * c.min_episodes
        if not passed or self.level == len(c.levels) - 1:
            return False
        self.history.append((self.level, self.episodes, self.confined))
        self.level, self.episodes, self.confined = self.level + 1, 0, 0
        self.recent.clear()
        return True
