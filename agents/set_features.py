"""A permutation-invariant features extractor for SB3 policies on the ``set`` observation.

The ``set`` encoding (:mod:`confine_env.core.observations`) puts the followers in ``K`` slots of five
entries (position, velocity, a presence flag) after the agent's own entries (the head). This
extractor is a deep set (Zaheer et al., 2017) over the slots:

- every follower slot, concatenated with the head, goes through the same MLP ``phi``;
- the embeddings of the present followers are pooled by their mean and their maximum (padding
  slots are masked out of both);
- the head goes through its own layer, and the three parts are concatenated.

So the features, and the policy on top of them, do not depend on the followers' order, and
padding slots change nothing: one network serves every N up to ``K``. (Both hold up to float
rounding: a sum taken in another order can differ in its last bit.)

Use it with ``policy_kwargs=dict(features_extractor_class=FollowerSetExtractor)`` and without
``VecNormalize``: the encoding is already normalised, and normalising the presence flag would
turn the mask into something else.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from confine_env.core.observations import head_size

__all__ = ["FollowerSetExtractor", "SLOT_SIZE"]

SLOT_SIZE = 5  # x, y, vx, vy, present


class FollowerSetExtractor(BaseFeaturesExtractor):
    """Deep-set features of a ``set``-encoded observation (see the module docstring).

    Args:
        observation_space: the env's ``Box`` of ``head_size(n_leaders) + 5 K`` entries.
        n_leaders: leaders in the observation (its head has ``6 + 4 (M - 1)`` entries).
        hidden: width of ``phi``'s hidden layer.
        embedding: width of each follower's embedding and of the head's features.
        target_velocity_gain: a fixed factor on the target-velocity entries (2, 3) of the head. They
            are normalised by the leader's speed bound, so Case 1's target (0.1 against 15) reads
            0.007 and four times its speed 0.027: a gain lets the network tell such speeds apart.
            1 (the default) is the extractor of the shipped models.
    """

    def __init__(self, observation_space: gym.spaces.Box, n_leaders: int = 1, hidden: int = 64, embedding: int = 64,
                 target_velocity_gain: float = 1.0):
        self.head = head_size(n_leaders)
        size = int(observation_space.shape[0])
        slots, rest = divmod(size - self.head, SLOT_SIZE)
        if len(observation_space.shape) != 1 or slots < 1 or rest:
            raise ValueError(f"FollowerSetExtractor needs a set-encoded observation of {self.head} + 5 K entries "
                             f"(observation_encoding='set', n_leaders={n_leaders}), "
                             f"got shape {observation_space.shape}")
        super().__init__(observation_space, features_dim=3 * embedding)
        self.slots = slots
        self.phi = nn.Sequential(nn.Linear(SLOT_SIZE - 1 + self.head, hidden), nn.Tanh(),
                                 nn.Linear(hidden, embedding), nn.Tanh())
        self.own = nn.Sequential(nn.Linear(self.head, embedding), nn.Tanh())
        gains = torch.ones(self.head)
        gains[2:4] = float(target_velocity_gain)
        self.register_buffer("head_gains", gains, persistent=False)  # not in the saved weights: a setting

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        head = observations[:, :self.head] * self.head_gains
        slots = observations[:, self.head:].reshape(-1, self.slots, SLOT_SIZE)
        present = slots[..., SLOT_SIZE - 1:] > 0.5  # (B, K, 1)
        pairs = torch.cat([slots[..., :SLOT_SIZE - 1], head.unsqueeze(1).expand(-1, self.slots, -1)], dim=-1)
        embedded = self.phi(pairs)  # (B, K, E)
        count = present.sum(dim=1).clamp(min=1)
        mean = torch.where(present, embedded, 0.0).sum(dim=1) / count
        largest = torch.where(present, embedded, -torch.inf).amax(dim=1)
        largest = torch.where(present.any(dim=1), largest, 0.0)  # no follower at all: zeros, not -inf
        return torch.cat([self.own(head), mean, largest], dim=-1)
