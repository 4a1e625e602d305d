"""Play a policy spec on a batch of episodes and collect per-episode metrics: the rollouts behind
``confine evaluate`` and the generalisation suite."""

from __future__ import annotations

import numpy as np

from agents.loading import load_policy
from agents.spec import parse_policy_spec
from confine_env.core.episodes import EpisodeBatch
from confine_env.core.policy import leader_actions, observation_options
from confine_env.core.scenarios import make_scenario

__all__ = ["run_episodes"]


def run_episodes(spec, env_kwargs: dict, episodes: int, seed: int, record: int = 0,
                 planner: dict | None = None):
    """Play ``episodes`` lanes (one leader or ``n_leaders`` in ``env_kwargs``) to their first end, in
    one batch; return per-episode arrays and recorded paths. ``spec`` is a policy spec or a policy
    (anything with SB3's ``predict``). ``env_kwargs`` should include the options the policy needs
    (:func:`agents.loading.policy_env_kwargs`); ``planner`` the options of a ``plan:`` spec
    (:class:`agents.planning.PlannerOptions` fields)."""
    sc = make_scenario(**env_kwargs)
    if hasattr(spec, "predict"):
        policy, label = spec, type(spec).__name__
    else:
        policy = load_policy(spec, sc, planner if parse_policy_spec(spec).kind == "plan" else None)
        label = parse_policy_spec(spec).label
    observation = observation_options(policy)  # the observation the policy was trained on
    batch = EpisodeBatch(sc, episodes, observation["encoding"], max_followers=observation["max_followers"])
    obs, info = batch.reset(seed=seed)
    R = sc.physics.R
    live = np.ones(episodes, dtype=bool)
    success = np.zeros(episodes, dtype=bool)
    ret = np.zeros(episodes)
    err_sum = np.zeros(episodes)
    err_max = np.zeros(episodes)
    steps = np.zeros(episodes)
    violation = np.zeros(episodes)
    paths = [[] for _ in range(record)]
    state, start = None, np.ones(episodes, dtype=bool)
    bar = _episode_bar(episodes, label) if hasattr(policy, "bind") else None  # planners are slow: show progress
    while live.any():
        action, state = leader_actions(policy, obs, state, start, batch.engine, live)
        start[:] = False
        out = batch.step(action)
        obs, reward, term, trunc, info = out.obs, out.reward, out.terminated, out.truncated, out.infos
        d = np.linalg.norm(info["followers"][:, :, :2] - info["target"][:, None, :], axis=2) / R
        ret += np.where(live, reward, 0.0)
        err_sum += np.where(live, d.mean(axis=1), 0.0)
        err_max = np.where(live, np.maximum(err_max, d.max(axis=1)), err_max)
        violation += np.where(live, info["cost"] * sc.dt, 0.0)
        steps += live
        for i in range(record):
            if live[i]:
                target = info["target"][i]
                paths[i].append((info["followers"][i, :, :2] - target, info["leader"][i] - target))
        done = live & (term | trunc)
        success[done] = info["confined"][done] & ~term[done]
        live &= ~done
        parked = ~live & (term | trunc)
        if parked.any():  # obs is this step's own array (the engine allocates one per step)
            obs[parked] = _park(batch, parked)[parked]  # a planner checks that obs is the engine's state
            start |= parked  # a stateful policy (the open loop's step count) restarts with them
        if bar is not None:
            bar.update(int(done.sum()))
    if bar is not None:
        bar.close()
    return {"success": success, "return": ret, "mean_err": err_sum / np.maximum(steps, 1), "max_err": err_max,
            "violation": violation}, paths, sc


def _park(batch: EpisodeBatch, lanes: np.ndarray) -> np.ndarray:
    """Restart finished lanes from rest at the target (the zero ball), instead of the autoreset's
    fresh draw: their steps are still computed but no longer count, and a fresh draw's close
    passes would make each step of the batch as costly as its stiffest lane (a batch of phased
    leaders from the 0.4 ball, M = 3, spent minutes on lanes that had ended in the first second).
    Returns the batch's observation."""
    return batch.reset(options={"reset_mask": lanes, "init_radius": 0.0})[0]


def _episode_bar(episodes: int, label: str):
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=episodes, unit="episode", desc=label, leave=False)
