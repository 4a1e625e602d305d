"""A policy that reads the task in each leader's own frame: ``policy: EgocentricPolicy``.

The confinement task looks the same from every angle about the target: the dynamics (eq:MainSys)
are invariant under rotations about it, and so are the reward and the Definition. A world-frame
MLP has to learn that symmetry, once for every phase of a leader's orbit. This policy builds it
in. Every entry of the plain and sorted observations (``confine_env.core.observations``) is a 2-vector
relative to the target: own position, target velocity, own velocity, the other leaders' positions
and velocities, the followers' positions and velocities. The policy rotates all of them by
``-theta``, where ``theta`` is the angle of the leader's own position about the target. The
network then always sees its leader on the positive x axis. The action mean it outputs is rotated
back by ``+theta``, so the action stays a world-frame velocity (a residual one in residual mode).

The network sees the same picture at every phase, and an output of exactly 0 stays 0 (the
zero-residual property). The action's noise stays axis-aligned in the world frame, which is
isotropic for the diagonal Gaussian with equal stds, and close to it for gSDE.

The plain and sorted observations are made of 2-vectors only. For the set encoding, pass
``follower_slots=K`` (its ``max_followers``) in ``policy_kwargs``: each slot's position and
velocity are rotated, and its presence flag is left alone. A layout that does not fit is refused.
:class:`agents.numpy_policy.NumpyMlpPolicy` does not copy this class, since it would leave out the
rotation, so the planner calls ``predict`` instead.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.distributions import DiagGaussianDistribution, StateDependentNoiseDistribution
from stable_baselines3.common.policies import ActorCriticPolicy

from agents.set_features import SLOT_SIZE

__all__ = ["EgocentricPolicy", "leader_frame", "pair_indices", "to_leader_frame", "to_world_frame"]

_MIN_RADIUS = 1e-6  # a leader on the target itself (never valid: the keep-out is R) reads as theta = 0


def leader_frame(obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(cos theta, sin theta)`` of the leader's own position (entries 0, 1) about the target."""
    x, y = obs[..., 0], obs[..., 1]
    r = torch.sqrt(x * x + y * y)
    far = r > _MIN_RADIUS
    safe = torch.where(far, r, torch.ones_like(r))
    return torch.where(far, x / safe, torch.ones_like(x)), torch.where(far, y / safe, torch.zeros_like(y))


def pair_indices(size: int, follower_slots: int = 0) -> tuple[list[int], list[int]]:
    """The x and y entries of every 2-vector of an observation of ``size`` entries: all of them in
    pairs, or, with ``follower_slots = K``, a head of pairs and then ``K`` slots of five entries
    (position, velocity, presence flag). ``ValueError`` for a size that fits neither."""
    head = size - SLOT_SIZE * follower_slots
    if follower_slots < 0 or head < 2 or head % 2:
        raise ValueError(f"EgocentricPolicy needs a flat observation of 2-vectors (observation_encoding 'plain' or "
                         f"'sorted'), or a head of them and follower_slots = K set slots; got {size} entries "
                         f"and follower_slots = {follower_slots}")
    xs = list(range(0, head, 2))
    for slot in range(follower_slots):
        xs += [head + SLOT_SIZE * slot, head + SLOT_SIZE * slot + 2]
    return xs, [x + 1 for x in xs]


def to_leader_frame(obs: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor, xs: list[int] | None = None,
                    ys: list[int] | None = None) -> torch.Tensor:
    """Every 2-vector ``(obs[x], obs[y])`` rotated by ``-theta``; by default, all consecutive pairs."""
    if xs is None:
        xs, ys = pair_indices(obs.shape[-1])
    out = obs.clone()
    out[..., xs], out[..., ys] = _rotate(obs[..., xs], obs[..., ys], cos.unsqueeze(-1), -sin.unsqueeze(-1))
    return out


def to_world_frame(action: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    """A leader-frame 2-vector ``action`` rotated by ``+theta``."""
    return torch.stack(_rotate(action[..., 0], action[..., 1], cos, sin), dim=-1)


def _rotate(x: torch.Tensor, y: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """``(x, y)`` rotated by the angle whose cosine and sine are given."""
    return cos * x - sin * y, sin * x + cos * y


class EgocentricPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` (actor-critic) on the observation in the leader's own frame, with its
    action mean rotated back to the world frame (see the module docstring). Diagonal Gaussian or
    gSDE actions of size 2 only."""

    def __init__(self, observation_space, action_space, *args, follower_slots: int = 0, **kwargs):
        if len(observation_space.shape) != 1:
            raise ValueError(f"EgocentricPolicy needs a flat observation, got shape {observation_space.shape}")
        self._xs, self._ys = pair_indices(int(observation_space.shape[0]), int(follower_slots))
        self.follower_slots = int(follower_slots)
        if action_space.shape != (2,):
            raise ValueError(f"EgocentricPolicy needs a 2-d velocity action, got shape {action_space.shape}")
        super().__init__(observation_space, action_space, *args, **kwargs)
        if not isinstance(self.action_dist, (DiagGaussianDistribution, StateDependentNoiseDistribution)):
            kind = type(self.action_dist).__name__
            raise ValueError(f"EgocentricPolicy supports Gaussian and gSDE actions, got {kind}")
        self._frame: tuple[torch.Tensor, torch.Tensor] | None = None

    # SB3's entry points into the networks. Each rotates its batch into the leader frame and keeps
    # the frame for the action distribution, which it then builds from the same batch.
    def _to_leader_frame(self, obs: torch.Tensor) -> torch.Tensor:
        cos, sin = leader_frame(obs)
        self._frame = (cos, sin)
        return to_leader_frame(obs, cos, sin, self._xs, self._ys)

    def _get_constructor_parameters(self) -> dict:
        return {**super()._get_constructor_parameters(), "follower_slots": self.follower_slots}

    def forward(self, obs, deterministic: bool = False):
        return super().forward(self._to_leader_frame(obs), deterministic)

    def evaluate_actions(self, obs, actions):
        return super().evaluate_actions(self._to_leader_frame(obs), actions)

    def get_distribution(self, obs):
        return super().get_distribution(self._to_leader_frame(obs))

    def predict_values(self, obs):
        return super().predict_values(self._to_leader_frame(obs))

    def _get_action_dist_from_latent(self, latent_pi: torch.Tensor):
        cos, sin = self._frame
        mean_actions = to_world_frame(self.action_net(latent_pi), cos, sin)
        if isinstance(self.action_dist, StateDependentNoiseDistribution):
            return self.action_dist.proba_distribution(mean_actions, self.log_std, latent_pi)
        return self.action_dist.proba_distribution(mean_actions, self.log_std)
