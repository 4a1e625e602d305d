"""The env's own episode length on its ``spec``, where Gymnasium's time-aware wrappers read it.

The envs end their episodes themselves after ``scenario.max_steps`` control steps, because that
count depends on ``horizon``, ``dt`` and the scenario, which ``gym.make``'s keywords may change;
a registered ``max_episode_steps`` would be wrong for every override. ``gym.make`` gives the env a
spec with ``max_episode_steps=None`` (and puts any ``TimeLimit`` of its own outside). The setter
here writes the true length into it, so ``env.spec.max_episode_steps`` is the number of steps an
episode has, for ``TimeAwareObservation``, sb3-contrib's ``TimeFeatureWrapper`` and anyone else.
"""

from __future__ import annotations

import dataclasses

from gymnasium.envs.registration import EnvSpec

__all__ = ["EpisodeLengthSpec"]


class EpisodeLengthSpec:
    """A ``spec`` property for an env with ``scenario``: whatever spec it is given, it reports
    ``max_episode_steps = scenario.max_steps`` (or a shorter limit the spec already has)."""

    _spec: EnvSpec | None = None

    @property
    def spec(self) -> EnvSpec | None:
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        if value is not None:
            own = int(self.scenario.max_steps)
            given = value.max_episode_steps
            value = dataclasses.replace(value, max_episode_steps=own if given is None else min(int(given), own))
        self._spec = value
