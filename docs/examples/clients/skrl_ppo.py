"""skrl PPO on confine_env/Confine-v0: one env through skrl's ``wrap_env``, then the native vector env.

Run: ``python skrl_ppo.py [OUT]``; skrl writes its checkpoints to OUT (default: a new temporary folder).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import torch
from skrl.agents.torch.ppo import PPO, PPO_CFG
from skrl.envs.wrappers.torch import wrap_env
from skrl.memories.torch import RandomMemory
from skrl.models.torch import DeterministicMixin, GaussianMixin, Model
from skrl.trainers.torch import SequentialTrainer
from skrl.utils import set_seed
from torch import nn

import confine_env  # noqa: F401  (registers confine_env/Confine-v0)

ENV_ID = "confine_env/Confine-v0"
HORIZON = 2.0  # 100 control steps per episode (Case 1's dt = 0.02)


class Policy(GaussianMixin, Model):
    """A Gaussian policy: an MLP for the mean, a learned log standard deviation."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space, device: torch.device):
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        GaussianMixin.__init__(self, clip_actions=True)
        self.net = nn.Sequential(nn.Linear(self.num_observations, 64), nn.Tanh(), nn.Linear(64, self.num_actions))
        self.log_std = nn.Parameter(torch.full((self.num_actions,), -1.0))

    def compute(self, inputs: dict, role: str = "") -> tuple[torch.Tensor, dict]:
        return self.net(inputs["observations"]), {"log_std": self.log_std}


class Value(DeterministicMixin, Model):
    """The state-value function."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space, device: torch.device):
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        DeterministicMixin.__init__(self)
        self.net = nn.Sequential(nn.Linear(self.num_observations, 64), nn.Tanh(), nn.Linear(64, 1))

    def compute(self, inputs: dict, role: str = "") -> tuple[torch.Tensor, dict]:
        return self.net(inputs["observations"]), {}


def train(env: gym.Env | gym.vector.VectorEnv, out: Path, name: str, timesteps: int, rollouts: int) -> Path:
    """Train PPO for ``timesteps`` steps of every lane of ``env``; returns the last checkpoint's path."""
    env = wrap_env(env, verbose=False)
    models = {"policy": Policy(env.observation_space, env.action_space, env.device),
              "value": Value(env.observation_space, env.action_space, env.device)}
    cfg = PPO_CFG(rollouts=rollouts, learning_epochs=4, mini_batches=4, learning_rate=3e-4)
    cfg.experiment.directory = str(out)
    cfg.experiment.experiment_name = name
    cfg.experiment.checkpoint_interval = timesteps  # one checkpoint, at the end
    agent = PPO(models=models, memory=RandomMemory(memory_size=rollouts, num_envs=env.num_envs, device=env.device),
                observation_space=env.observation_space, action_space=env.action_space, device=env.device, cfg=cfg)
    # headless=False (the default) calls env.render() every step: None without a render_mode. The env is
    # closed here rather than by the trainer's exit hook (close_environment_at_exit)
    trainer_cfg = {"timesteps": timesteps, "disable_progressbar": True, "close_environment_at_exit": False}
    SequentialTrainer(env=env, agents=agent, cfg=trainer_cfg).train()
    env.close()
    return Path(agent.experiment_dir, "checkpoints", f"agent_{timesteps}.pt")


def main(out: str | os.PathLike | None = None) -> dict[str, Path]:
    """Train on one env, then on 8 lanes of the vector env; returns each run's last checkpoint."""
    torch.set_num_threads(1)
    set_seed(0)
    out = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="skrl_ppo_"))
    single = train(gym.make(ENV_ID, horizon=HORIZON), out, "single", timesteps=1024, rollouts=256)
    # skrl reads the step's next observation as the next state, so the vector env resets a lane in the
    # step that ends its episode (Gymnasium's SAME_STEP autoreset) rather than in the step after
    envs = gym.make_vec(ENV_ID, num_envs=8, vectorization_mode="vector_entry_point", horizon=HORIZON,
                        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    vector = train(envs, out, "vector", timesteps=256, rollouts=64)  # 8 x 256 steps
    return {"single": single, "vector": vector}


if __name__ == "__main__":
    for name, checkpoint in main(sys.argv[1] if len(sys.argv) > 1 else None).items():
        print(name, checkpoint)
