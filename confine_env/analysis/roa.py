"""Region-of-attraction estimator: the probability that a policy keeps the group R-confined.

Initial states are drawn uniformly from the 4-ball of radius r about ``(gamma(0), 0, 0)``
(docs: notes on the paper, erratum 5), exactly as the env's reset draws them. A draw succeeds when the
Definition holds over the whole horizon: every follower strictly within R of the target and the
leader at least R from it, at every control instant and on every leader chord (the env's
``info["confined"]`` at the end). All draws of a radius run as one batch on the same engine as
the envs; draws that are already decided (no longer confined) are dropped from the batch as it
runs. The same seed gives the same normalised draws at every radius (common random numbers),
which makes the fraction-vs-radius curve smooth.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np

from confine_env.analysis.stats import wilson_interval
from confine_env.core.engine import BatchEngine
from confine_env.core.params import Scenario
from confine_env.core.policy import leader_actions, observation_options

__all__ = ["RoaResult", "Execution", "Progress", "confinement_probability", "sweep", "r50"]


@dataclass(frozen=True)
class RoaResult:
    radius: float
    samples: int
    successes: int
    fraction: float
    ci_low: float
    ci_high: float

    def to_json(self) -> str:
        return json.dumps(asdict(self))


class Execution(NamedTuple):
    """How an estimate runs, which never changes what it estimates: the draws per engine batch, the
    kernel's threads (bit-identical to one), and the draws of the seed's stream to skip first, so
    that chunks of one estimate (Ray tasks, :mod:`baselines.ray_sweep`) play exactly the draws a
    single run would (with a fixed ``leader_start_phase``; a random phase is drawn after a batch's
    followers)."""

    batch_size: int = 4096
    num_threads: int = 1
    draw_offset: int = 0


class Progress(NamedTuple):
    """Progress callbacks: ``on_step(n)`` with the number of control steps done, ``on_decided(n)``
    with the number of draws newly decided (failed, or confined to the end)."""

    on_step: Callable[[int], None] | None = None
    on_decided: Callable[[int], None] | None = None


def confinement_probability(scenario: Scenario, policy, radius: float, samples: int = 1000, seed: int = 0,
                            execution: Execution = Execution(), progress: Progress = Progress()) -> RoaResult:
    """Estimate P(R-confined over the horizon) for draws from the 4-ball of ``radius``.

    ``policy`` has SB3's ``predict(obs, state, episode_start, deterministic)``; all draws step in
    lockstep, so recurrent state (the open-loop leader's step count) stays uniform.
    """
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    if not (math.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be a finite number >= 0, got {radius}")
    rng = np.random.default_rng(seed)
    if execution.draw_offset:
        BatchEngine(scenario, 1).draw_initial_states([rng] * int(execution.draw_offset), {"init_radius": radius})
    successes = 0
    for start in range(0, samples, execution.batch_size):
        n = min(execution.batch_size, samples - start)
        engine = BatchEngine(scenario, n, num_threads=execution.num_threads, **observation_options(policy))
        engine.reset(np.arange(n), [rng] * n, {"init_radius": radius})  # one stream, lane after lane
        successes += _run_batch(engine, policy, progress.on_step, progress.on_decided)
    lo, hi = wilson_interval(successes, samples)
    return RoaResult(float(radius), samples, successes, successes / samples, lo, hi)


def _run_batch(engine: BatchEngine, policy, on_step, on_decided=None) -> int:
    obs = engine.observe()
    state = None
    episode_start = np.ones(engine.num_envs, dtype=bool)
    steps = engine.scenario.max_steps
    alive = engine.confined.copy()
    done = 0
    for k in range(steps):
        if not alive.any():
            break
        # drop decided draws from the batch: a failed draw's close passes would keep costing
        # substeps (with the 0.5 threshold this had, a quarter of a Case 1 estimate's work)
        if k % 64 == 63 and not alive.all():
            keep = np.flatnonzero(alive)
            engine = engine.take(keep)
            obs = obs[keep]
            state = None if state is None else _keep_rows(state, keep, engine.n_leaders, len(alive))
            alive = alive[keep]
            episode_start = episode_start[keep]
        action, state = leader_actions(policy, obs, state, episode_start, engine, alive)
        episode_start[:] = False
        res = engine.step(action)
        obs = res.obs
        before = int(alive.sum()) if on_decided is not None else 0
        alive &= engine.confined & ~res.terminated
        if on_decided is not None and alive.sum() < before:
            on_decided(before - int(alive.sum()))
        if on_step is not None:
            on_step(1)
        done = k + 1
    if on_step is not None and done < steps:
        on_step(steps - done)
    if on_decided is not None:
        on_decided(int(alive.sum()))
    return int(alive.sum())


def _keep_rows(state, keep: np.ndarray, m: int, b: int):
    """The recurrent state of the kept lanes: one row per lane, or per (lane, leader) row."""
    state = np.asarray(state)
    if state.shape[0] == b * m and m > 1:
        return state.reshape(b, m, *state.shape[1:])[keep].reshape(len(keep) * m, *state.shape[1:])
    return state[keep]


def r50(radii: Sequence[float], fractions: Sequence[float]) -> float | None:
    """Radius where the success fraction first falls through 0.5, by linear interpolation;
    ``None`` if it never crosses within the radii given."""
    order = np.argsort(radii)
    r = np.asarray(radii, float)[order]
    f = np.asarray(fractions, float)[order]
    for i in range(len(r) - 1):
        if f[i] >= 0.5 > f[i + 1]:
            return float(r[i] + (f[i] - 0.5) / (f[i] - f[i + 1]) * (r[i + 1] - r[i]))
    return None


def sweep(scenario: Scenario, policy, radii: Sequence[float], samples: int = 1000, seed: int = 0,
          execution: Execution = Execution(), progress: bool = False) -> list[RoaResult]:
    """:func:`confinement_probability` at each radius (same seed: common random numbers), with a
    progress bar when ``progress``."""
    bar = None
    by_episode = hasattr(policy, "bind")  # a planner: slow steps, so count episodes
    if progress:
        try:
            from tqdm.auto import tqdm

            if by_episode:
                bar = tqdm(total=len(radii) * samples, unit="episode", desc="roa", leave=False)
            else:
                total = len(radii) * math.ceil(samples / execution.batch_size) * scenario.max_steps
                bar = tqdm(total=total, unit="step", desc="roa", leave=False)
        except ImportError:
            bar = None
    update = None if bar is None else bar.update
    out = []
    for radius in radii:
        callbacks = Progress(on_decided=update) if by_episode else Progress(on_step=update)
        out.append(confinement_probability(scenario, policy, radius, samples, seed, execution, callbacks))
    if bar is not None:
        bar.close()
    return out
