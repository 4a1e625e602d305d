"""The deterministic action of an SB3 ``MlpPolicy`` in numpy, for the planner's many small batches.

A planner calls its base policy once per rollout step on a few thousand rows; SB3's ``predict``
costs about 150 microseconds a call in overhead alone (tensor conversion, checks, no-grad
context), which would dominate the rollouts. This is the same forward pass in float32 numpy: the
actor MLP's linear layers and activations, the action head's mean, then SB3's clip to the box.
It agrees with ``model.predict(obs, deterministic=True)`` to float32 rounding
(``tests/agents/test_planning.py``); the planner still takes its executed action from the model itself.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NumpyMlpPolicy"]

_ACTIVATIONS = {
    "Tanh": np.tanh,
    "ReLU": lambda x: np.maximum(x, 0.0),
}


class NumpyMlpPolicy:
    """``predict``-compatible numpy copy of an SB3 actor (PPO's ``MlpPolicy``, Box actions)."""

    def __init__(self, layers: list, low: np.ndarray, high: np.ndarray, normalize=None):
        self.layers = layers  # [(weight (in, out), bias (out,), activation or None)]
        self.low = np.asarray(low, dtype=np.float32)
        self.high = np.asarray(high, dtype=np.float32)
        self.normalize = normalize

    @classmethod
    def from_sb3(cls, policy) -> NumpyMlpPolicy | None:
        """Copy ``policy`` (an :class:`agents.sb3.SB3Policy`, or an SB3 model) if it is a plain
        MLP actor with a Gaussian head; ``None`` for anything else (the caller uses ``predict``)."""
        import torch

        model = getattr(policy, "model", policy)
        net = getattr(model, "policy", None)
        extractor = getattr(net, "mlp_extractor", None)
        head = getattr(net, "action_net", None)
        features = getattr(net, "pi_features_extractor", getattr(net, "features_extractor", None))
        from stable_baselines3.common.policies import ActorCriticPolicy

        if type(net) is not ActorCriticPolicy:  # a subclass may change the forward pass (EgocentricPolicy)
            return None
        if extractor is None or not isinstance(head, torch.nn.Linear) or \
                type(features).__name__ != "FlattenExtractor" or getattr(net, "squash_output", False):
            return None
        layers, pending = [], None
        for module in extractor.policy_net:
            if isinstance(module, torch.nn.Linear):
                if pending is not None:
                    layers.append((*pending, None))
                pending = (module.weight.detach().numpy().T.copy(), module.bias.detach().numpy().copy())
            elif type(module).__name__ in _ACTIVATIONS and pending is not None:
                layers.append((*pending, _ACTIVATIONS[type(module).__name__]))
                pending = None
            else:
                return None
        if pending is not None:
            layers.append((*pending, None))
        layers.append((head.weight.detach().numpy().T.copy(), head.bias.detach().numpy().copy(), None))
        space = model.action_space
        normalize = getattr(policy, "normalize", None) if policy is not model else None
        return cls(layers, space.low, space.high, normalize)

    def actions(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions ``(n, A)`` for observations ``(n, D)``."""
        x = np.asarray(obs, dtype=np.float32)
        if self.normalize is not None:
            x = np.asarray(self.normalize(x), dtype=np.float32)
        for weight, bias, activation in self.layers:
            x = x @ weight + bias
            if activation is not None:
                x = activation(x)
        return np.clip(x, self.low, self.high)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation)
        out = self.actions(obs.reshape(-1, obs.shape[-1]))
        return (out if obs.ndim == 2 else out[0]), state
