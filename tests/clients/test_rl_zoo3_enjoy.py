"""rl-zoo3 trains PPO on Confine-v0 from baselines/hyperparams/ppo.yml and then plays the saved model with
``rl_zoo3.enjoy``: docs/examples/clients/rl_zoo3_train.sh, run as a user runs it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "clients" / "rl_zoo3_train.sh"
pytest.importorskip("rl_zoo3")


def test_train_then_enjoy_the_saved_model(tmp_path):
    from stable_baselines3 import PPO

    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}  # this python
    out = subprocess.run(["bash", str(EXAMPLE), str(tmp_path)], capture_output=True, text=True, env=env,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "Warning" not in out.stderr, out.stderr[-3000:]  # neither rl-zoo3 nor Gymnasium's env checker warns
    run = tmp_path / "ppo" / "confine_env-Confine-v0_1"
    model = PPO.load(run / "confine_env-Confine-v0.zip", device="cpu")
    assert model.num_timesteps >= 5000 and model.n_envs == 8
    assert f"Loading {run / 'confine_env-Confine-v0.zip'}" in out.stdout  # enjoy played this run's model
    episodes = int(re.search(r"^(\d+) Episodes$", out.stdout, re.M).group(1))
    lengths = [int(n) for n in re.findall(r"^Episode Length (\d+)$", out.stdout, re.M)]
    assert episodes == len(lengths) >= 3 and max(lengths) <= 100  # enjoy's horizon=2.0: 100 steps at most
