"""Loading saved stable-baselines3 models (and their VecNormalize statistics) as policies."""

from __future__ import annotations

import os
import pickle

import numpy as np

__all__ = ["SB3Policy", "load_sb3_policy", "model_env_kwargs", "play_options"]

# options that shape training episodes only; evaluation uses its own horizon and initial ball
_TRAINING_ONLY = ("horizon", "init_radius", "keepout_penalty", "outside_penalty", "tracking_penalty",
                  "leash_factor", "leash_penalty", "keepout_margin", "keepout_margin_penalty",
                  "terminate_on_violation", "terminate_on_keepout",
                  "terminate_on_leash", "randomization", "randomization_groups", "redraw_every", "curriculum",
                  "shaping_weight", "shaping_gamma")
# options of the observation, not of the scenario: the policy carries them (``observation_options``)
OBSERVATION_KEYS = ("observation_encoding", "max_followers")


class SB3Policy:
    """A saved SB3 model with optional observation normalisation, behind ``predict``.

    ``observation_options`` (``observation_encoding``, ``max_followers``) names the observation
    the model was trained on; the evaluation tools build their envs with it.
    """

    def __init__(self, model, obs_rms=None, clip_obs: float = 10.0, epsilon: float = 1e-8,
                 observation_options: dict | None = None):
        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon
        self.observation_options = dict(observation_options or {})

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_rms is None:
            return obs
        z = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        action, state = self.model.predict(self.normalize(np.asarray(observation)), state=state,
                                           episode_start=episode_start, deterministic=deterministic)
        return action, state


def load_sb3_policy(path: str) -> SB3Policy:
    """Load ``path`` (``model.zip``); a ``vecnormalize.pkl`` beside it is applied to observations."""
    import torch
    from stable_baselines3 import PPO, SAC

    torch.set_num_threads(1)
    model = None
    errors = []
    for cls in (PPO, SAC):
        try:
            model = cls.load(path, device="cpu")
            break
        except Exception as exc:  # noqa: BLE001 - try the next algorithm
            errors.append(f"{cls.__name__}: {exc}")
    if model is None:
        raise ValueError(f"could not load an SB3 model from {path}: {'; '.join(errors)}")
    stats = os.path.join(os.path.dirname(os.path.abspath(path)), "vecnormalize.pkl")
    obs_rms, clip = None, 10.0
    if os.path.exists(stats):
        with open(stats, "rb") as f:
            vn = pickle.load(f)
        obs_rms, clip = vn.obs_rms, vn.clip_obs
    observation = {k: v for k, v in _trained_env_kwargs(path).items() if k in OBSERVATION_KEYS}
    return SB3Policy(model, obs_rms, clip, observation_options=observation)


def _trained_env_kwargs(path: str) -> dict:
    """The env options in a model's config: ``<model>.config.yml`` beside it (shipped models) or
    the ``config.yml`` of its run folder; ``{}`` if there is none."""
    import yaml

    folder = os.path.dirname(os.path.abspath(path))
    stem = os.path.splitext(os.path.abspath(path))[0]
    for cfg in (stem + ".config.yml", os.path.join(folder, "config.yml"),
                os.path.join(os.path.dirname(folder), "config.yml")):
        if os.path.exists(cfg):
            with open(cfg) as f:
                return dict(yaml.safe_load(f)["hyperparams"].get("env_kwargs", {}))
    return {}


def play_options(env_kwargs: dict) -> dict:
    """The scenario options a model trained with ``env_kwargs`` plays in: those less the
    training-only ones, the observation options and a list of follower counts (mixed-N training)."""
    return {k: v for k, v in env_kwargs.items()
            if k not in _TRAINING_ONLY and k not in OBSERVATION_KEYS
            and not (k == "n_followers" and isinstance(v, list))}


def model_env_kwargs(path: str) -> dict:
    """Scenario options a model was trained with (its residual mode, for instance): the
    :func:`play_options` of its card."""
    return play_options(_trained_env_kwargs(path))
