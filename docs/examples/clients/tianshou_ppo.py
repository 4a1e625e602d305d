"""tianshou's high-level API: PPO on confine_env/Confine-v0 from its registered id, with a tiny budget.

Run: ``python tianshou_ppo.py [OUT]``; tianshou writes its log, policy and TensorBoard events to OUT
(default: a new temporary folder).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import torch
from tianshou.data.stats import InfoStats
from tianshou.highlevel.config import OnPolicyTrainingConfig
from tianshou.highlevel.env import EnvFactoryRegistered, VectorEnvType
from tianshou.highlevel.experiment import ExperimentConfig, PPOExperimentBuilder
from tianshou.highlevel.params.algorithm_params import PPOParams

import confine_env  # noqa: F401  (registers confine_env/Confine-v0)

ENV_ID = "confine_env/Confine-v0"
HORIZON = 2.0  # 100 control steps per episode (Case 1's dt = 0.02)


def main(out: str | os.PathLike | None = None) -> InfoStats:
    """Two epochs of 1024 environment steps on 4 training envs; returns the trainer's statistics."""
    torch.set_num_threads(1)
    out = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="tianshou_ppo_"))
    # the envs step in this process, one after another (VectorEnvType.SUBPROC gives each its own process)
    env_factory = EnvFactoryRegistered(task=ENV_ID, venv_type=VectorEnvType.DUMMY, horizon=HORIZON)
    experiment = (
        PPOExperimentBuilder(
            env_factory,
            ExperimentConfig(seed=0, device="cpu", watch=False, persistence_base_dir=str(out)),
            OnPolicyTrainingConfig(max_epochs=2, epoch_num_steps=1024, num_training_envs=4, num_test_envs=2,
                                   collection_step_num_env_steps=512, buffer_size=512, batch_size=128,
                                   update_step_num_repetitions=2),
        )
        # the env's actions are already in [-1, 1]: sampled actions are clipped to it, not rescaled (tianshou
        # warns that scaling is meant for actors whose bound is not 1)
        .with_ppo_params(PPOParams(gamma=0.99, gae_lambda=0.95, lr=3e-4, ent_coef=0.0, action_scaling=False,
                                   action_bound_method="clip"))
        .with_actor_factory_default((64, 64), torch.nn.Tanh)
        .with_critic_factory_default((64, 64), torch.nn.Tanh)
        .build()
    )
    return experiment.run(run_name="ppo").trainer_result


if __name__ == "__main__":
    print(main(sys.argv[1] if len(sys.argv) > 1 else None))
