"""Start a PPO policy from another's weights, also across leader counts (``confine train --init-from``).

A shared multi-leader policy reads agent j's observation (see :mod:`confine_env.envs.multi_leader_v1`):
its own block (6 entries), then the other leaders j+1, j+2, ... (4 each), then the followers
(4 each). A policy trained with M' leaders has the same blocks, with M' - 1 other leaders. To
start an M-leader policy from it, only the first layer of each network changes width: the own,
other-leader and follower columns are copied to the same blocks of the wider input, and the
columns of the leaders it never saw start at zero, so at the start the new policy reads its
nearest M' - 1 neighbours in the cyclic order exactly as the old one did. Every other tensor is
copied as it is; ``log_std`` too, so the exploration noise continues where it ended.
"""

from __future__ import annotations

import torch

from confine_env.core.observations import head_size, observation_size

__all__ = ["widen_leader_columns", "load_policy_weights", "source_layout"]


def widen_leader_columns(weight: torch.Tensor, src_leaders: int, dst_leaders: int, n_followers: int) -> torch.Tensor:
    """A first-layer ``weight (out, 6 + 4 (src_leaders - 1) + 4 N)`` for ``dst_leaders >= src_leaders``."""
    expected = observation_size(n_followers, src_leaders)
    if weight.shape[1] != expected:
        raise ValueError(f"a first layer for {src_leaders} leaders and {n_followers} followers has {expected} "
                         f"inputs, got {weight.shape[1]}")
    if dst_leaders < src_leaders:
        raise ValueError(f"dst_leaders must be at least src_leaders={src_leaders}, got {dst_leaders}")
    out = weight.new_zeros((weight.shape[0], observation_size(n_followers, dst_leaders)))
    seen = head_size(src_leaders)  # own block and the leaders the source saw
    out[:, :seen] = weight[:, :seen]
    out[:, head_size(dst_leaders):] = weight[:, seen:]  # the followers
    return out


def source_layout(source_path: str) -> tuple[int, int]:
    """``(n_leaders, n_followers)`` a model was trained with, from the config beside it."""
    from agents.sb3 import model_env_kwargs
    from confine_env.core.scenarios import make_scenario

    kwargs = model_env_kwargs(source_path)
    scenario = make_scenario(kwargs.pop("scenario", "case1"), caller="--init-from", **kwargs)
    return scenario.leader.count, scenario.n_followers


def load_policy_weights(policy, source_path: str, dst_leaders: int, n_followers: int) -> None:
    """Load the policy weights of the SB3 model at ``source_path`` into ``policy`` (in place).

    The source's leader and follower counts come from its config (``<model>.config.yml`` or its
    run's ``config.yml``), not from its input width, which two layouts can share (M = 2 with
    N = 4 and M = 3 with N = 3 both read 26 numbers). Its follower count must be ``n_followers``
    and its leader count at most ``dst_leaders``; first layers are widened with
    :func:`widen_leader_columns`, every other tensor must match and is copied.
    """
    from stable_baselines3 import PPO

    src_leaders, src_followers = source_layout(source_path)
    if src_followers != n_followers:
        raise ValueError(f"--init-from {source_path}: it was trained with {src_followers} followers, "
                         f"this run has {n_followers}")
    source = PPO.load(source_path, device="cpu").policy.state_dict()
    target = policy.state_dict()
    if set(source) != set(target):
        raise ValueError(f"--init-from {source_path}: its policy has other tensors "
                         f"({sorted(set(source) ^ set(target))})")
    first_width = observation_size(n_followers, src_leaders)
    for key, value in source.items():
        if value.ndim == 2 and value.shape[1] == first_width and src_leaders != dst_leaders:
            value = widen_leader_columns(value, src_leaders, dst_leaders, n_followers)
        if value.shape != target[key].shape:
            raise ValueError(f"--init-from {source_path}: tensor {key} has shape {tuple(value.shape)}, "
                             f"the new policy's {tuple(target[key].shape)}")
        target[key] = value.clone()
    policy.load_state_dict(target)
