"""The policy protocol: what a leader offers to be played by the engine.

A policy has SB3's ``predict(obs, state=None, episode_start=None, deterministic=True)``. Two
optional attributes say more: ``acts_for_all_leaders = True`` (it returns every leader's action
from leader 0's observation, as the phased open-loop leaders and the planner do) and
``observation_options`` (the observation it reads, see :func:`observation_options`). A policy that
plans in the simulator has ``bind(engine, active)``, called before each ``predict``.
"""

from __future__ import annotations

import numpy as np

from confine_env.core.engine import BatchEngine

__all__ = ["leader_actions", "observation_options"]


def leader_actions(policy, obs: np.ndarray, state, episode_start: np.ndarray, engine: BatchEngine | None = None,
                   active: np.ndarray | None = None) -> tuple[np.ndarray, object]:
    """Every leader's action ``(B, M, 2)`` from the agents' observations ``obs (B, M, D)``.

    A policy with ``acts_for_all_leaders = True`` (the phased open-loop leaders, a planner) sees
    leader 0's observation of each lane and returns all M actions; any other policy (an SB3 model,
    a shared policy) acts for each leader on its own observation, one row per (lane, leader). A
    policy that plans in the simulator (it has ``bind``) is first bound to ``engine``, the engine
    whose state ``obs`` is, with ``active`` the lanes whose episodes still count.
    """
    b, m = obs.shape[0], obs.shape[1]
    if engine is not None and hasattr(policy, "bind"):
        policy.bind(engine, active)
    if m == 1 or getattr(policy, "acts_for_all_leaders", False):
        action, state = policy.predict(obs[:, 0], state=state, episode_start=episode_start, deterministic=True)
    else:
        action, state = policy.predict(obs.reshape(b * m, -1), state=state,
                                       episode_start=np.repeat(episode_start, m), deterministic=True)
    return np.asarray(action, dtype=np.float64).reshape(b, m, 2), state


def observation_options(policy) -> dict:
    """The engine keywords of the observation ``policy`` reads (``encoding``, ``max_followers``),
    from its ``observation_options`` attribute (:class:`agents.sb3.SB3Policy` sets it from the
    model's config); the default observation for a policy without one."""
    options = getattr(policy, "observation_options", None) or {}
    return {"encoding": options.get("observation_encoding", "plain"), "max_followers": options.get("max_followers")}
