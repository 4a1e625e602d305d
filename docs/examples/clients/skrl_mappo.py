"""skrl MAPPO on the PettingZoo parallel env ``multi_leader_v1``: two leaders, each with its own policy
on its own observation, and a centralised critic on the env's global state.

Run: ``python skrl_mappo.py [OUT]``; skrl writes its checkpoints to OUT (default: a new temporary folder).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import torch
from skrl.envs.wrappers.torch import wrap_env
from skrl.memories.torch import RandomMemory
from skrl.models.torch import DeterministicMixin, GaussianMixin, Model
from skrl.multi_agents.torch.mappo import MAPPO, MAPPO_CFG
from skrl.trainers.torch import SequentialTrainer
from skrl.utils import set_seed
from torch import nn

from confine_env import multi_leader_v1

HORIZON = 2.0  # 100 control steps per episode (Case 1's dt = 0.02)


class Policy(GaussianMixin, Model):
    """A leader's Gaussian policy on its own observation."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space, device: torch.device):
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        GaussianMixin.__init__(self, clip_actions=True)
        self.net = nn.Sequential(nn.Linear(self.num_observations, 64), nn.Tanh(), nn.Linear(64, self.num_actions))
        self.log_std = nn.Parameter(torch.full((self.num_actions,), -1.0))

    def compute(self, inputs: dict, role: str = "") -> tuple[torch.Tensor, dict]:
        return self.net(inputs["observations"]), {"log_std": self.log_std}


class CentralValue(DeterministicMixin, Model):
    """The centralised critic: the value of the global state (all leaders and followers)."""

    def __init__(self, state_space: gym.Space, action_space: gym.Space, device: torch.device):
        Model.__init__(self, state_space=state_space, action_space=action_space, device=device)
        DeterministicMixin.__init__(self)
        self.net = nn.Sequential(nn.Linear(self.num_states, 64), nn.Tanh(), nn.Linear(64, 1))

    def compute(self, inputs: dict, role: str = "") -> tuple[torch.Tensor, dict]:
        return self.net(inputs["states"]), {}


def main(out: str | os.PathLike | None = None, timesteps: int = 1024, rollouts: int = 256) -> Path:
    """Train for ``timesteps`` steps; returns the last checkpoint's path."""
    torch.set_num_threads(1)
    set_seed(0)
    out = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="skrl_mappo_"))
    env = wrap_env(multi_leader_v1.parallel_env(n_leaders=2, horizon=HORIZON), verbose=False)
    agents = env.possible_agents
    models = {uid: {"policy": Policy(env.observation_space(uid), env.action_space(uid), env.device),
                    "value": CentralValue(env.state_space(uid), env.action_space(uid), env.device)}
              for uid in agents}
    memories = {uid: RandomMemory(memory_size=rollouts, device=env.device) for uid in agents}
    # skrl 2.1.1 reads the empty keyword dicts MAPPO_CFG defaults to as per-agent dicts naming no agent
    # and raises ValueError ("Specified keys (set()) do not match possible agents"): give one per agent
    no_kwargs = {field: {uid: {} for uid in agents}
                 for field in ("learning_rate_scheduler_kwargs", "observation_preprocessor_kwargs",
                               "state_preprocessor_kwargs", "value_preprocessor_kwargs")}
    cfg = MAPPO_CFG(rollouts=rollouts, learning_epochs=4, mini_batches=4, learning_rate=3e-4, **no_kwargs)
    cfg.experiment.directory = str(out)
    cfg.experiment.experiment_name = "mappo"
    cfg.experiment.checkpoint_interval = timesteps  # one checkpoint, at the end
    agent = MAPPO(possible_agents=agents, models=models, memories=memories, observation_spaces=env.observation_spaces,
                  state_spaces=env.state_spaces, action_spaces=env.action_spaces, device=env.device, cfg=cfg)
    trainer_cfg = {"timesteps": timesteps, "disable_progressbar": True, "close_environment_at_exit": False}
    SequentialTrainer(env=env, agents=agent, cfg=trainer_cfg).train()
    env.close()
    return Path(agent.experiment_dir, "checkpoints", f"agent_{timesteps}.pt")


if __name__ == "__main__":
    print(main(sys.argv[1] if len(sys.argv) > 1 else None))
