"""``EpisodeBatch``: B seeded episodes on one engine, with Gymnasium's three autoreset modes.

The vector env (one leader, Gymnasium's ``VectorEnv`` API) and the SB3 adapter (one row per lane
and leader) both run on this class, so seeding, reset masks and autoreset exist once. Lane ``b``
draws its initial states from its own generator, seeded with ``seed + b`` (or a list of seeds),
so lane b is bit-identical to a single env reset with that seed, across autoresets.

Autoreset modes (``gymnasium.vector.AutoresetMode``):

* ``NEXT_STEP``: the step after an episode ends resets that lane instead (reward 0, no
  termination, the reset observation);
* ``SAME_STEP``: a lane that ends is reset in the same step; :class:`BatchStep` carries its last
  observation and info (``final_obs``, ``final_info``, masked by ``ended``);
* ``DISABLED``: lanes are never reset by the batch; stepping a lane that has ended is an error
  until the caller resets it with a mask.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

from confine_env.core.engine import BatchEngine
from confine_env.core.params import Scenario
from confine_env.core.seeding import seeded_generators

__all__ = ["AUTORESET_MODES", "BatchStep", "EpisodeBatch", "as_autoreset_mode", "lane_seeds"]

AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED)


def as_autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """``mode`` as an ``AutoresetMode``; ``ValueError`` naming ``autoreset_mode`` otherwise."""
    try:
        return AutoresetMode(mode)
    except ValueError:
        raise ValueError(f"autoreset_mode must be one of {[m.value for m in AUTORESET_MODES]}, got {mode!r}") from None


def lane_seeds(seed: int | list[int | None] | None, num_envs: int) -> list[int | None]:
    """Per-lane seeds: ``seed + b`` for an int, the list itself, or ``None`` for every lane."""
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + b for b in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"seed must be an int or a list of {num_envs} seeds, got {len(seeds)}")
    return seeds


@dataclass
class BatchStep:
    """One step of every lane (leading size B)."""

    obs: np.ndarray  # (B, M, D), after any same-step reset
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    infos: dict[str, np.ndarray]  # after any same-step reset
    ended: np.ndarray  # lanes whose episode ended in this step (and, in SAME_STEP mode, were reset)
    final_obs: np.ndarray | None = None  # SAME_STEP: (B, M, D) observations before the reset
    final_info: dict[str, np.ndarray] | None = None  # SAME_STEP: infos before the reset


class EpisodeBatch:
    """B episodes of ``scenario`` with per-lane seeding and an autoreset mode."""

    def __init__(self, scenario: Scenario, num_envs: int, encoding: str = "plain", num_threads: int = 1,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, max_followers: int | None = None):
        self.autoreset_mode = as_autoreset_mode(autoreset_mode)
        self.engine = BatchEngine(scenario, num_envs, encoding, num_threads, max_followers)
        self.num_envs = self.engine.num_envs
        self._rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._ended = np.zeros(self.num_envs, dtype=bool)  # lanes whose episode ended in the last step
        self._never_reset = np.ones(self.num_envs, dtype=bool)  # their state is a placeholder, not an episode

    @property
    def scenario(self) -> Scenario:
        return self.engine.scenario

    def reset(self, seed: int | list[int | None] | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reset the lanes in ``options["reset_mask"]`` (default all); returns ``(obs (B, M, D), infos)``."""
        options = {} if options is None else dict(options)
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, bool)), dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), got {mask.shape}")
        seeds = lane_seeds(seed, self.num_envs)
        seeded = [lane for lane in np.flatnonzero(mask) if seeds[lane] is not None]
        for lane, rng in zip(seeded, seeded_generators([seeds[lane] for lane in seeded])):
            self._rngs[lane] = rng
        self._reset_lanes(mask, options)
        return self.engine.observe(), self.engine.infos()

    def _reset_lanes(self, mask: np.ndarray, options: dict | None = None) -> None:
        lanes = np.flatnonzero(mask)
        self.engine.reset(lanes, [self._rngs[lane] for lane in lanes], options)
        self._ended[lanes] = False
        self._never_reset[lanes] = False

    def step(self, actions: np.ndarray) -> BatchStep:
        """Step every lane with finite ``actions`` ``(B, M, 2)``, then autoreset as the mode says."""
        if self._never_reset.any():
            lanes = np.flatnonzero(self._never_reset)
            raise ResetNeeded(f"{lanes.size} of {self.num_envs} lanes (the first: {lanes[:8].tolist()}) have never "
                              "been reset: call reset() before step()")
        if self.autoreset_mode == AutoresetMode.DISABLED and self._ended.any():
            raise ValueError(f"lanes {np.flatnonzero(self._ended).tolist()} have ended; with autoreset_mode "
                             "DISABLED reset them first: reset(options={'reset_mask': mask})")
        again = self._ended.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else None
        res = self.engine.step(actions)
        obs, reward, terminated, truncated = res.obs, res.reward, res.terminated, res.truncated
        ended = terminated | truncated
        out = BatchStep(obs, reward, terminated, truncated, {}, ended)
        if again is not None and again.any():  # these lanes ended last step: this step resets them instead
            self._reset_lanes(again)
            obs[again] = self.engine.observe()[again]
            reward[again] = 0.0
            terminated[again] = truncated[again] = False
            ended &= ~again
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            out.final_obs, out.final_info = obs.copy(), self.engine.infos()
            self._reset_lanes(ended)
            obs[ended] = self.engine.observe()[ended]
        else:
            self._ended = ended.copy()
        out.infos = self.engine.infos()
        return out
