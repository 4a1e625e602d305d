"""SB3 training scripts: smoke run, save/load, resume after a kill, rl-zoo3, the shipped model."""

from __future__ import annotations

import glob
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from stable_baselines3 import PPO

from baselines.evaluate import SHIPPED_MODEL, evaluate
from baselines.train import train

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMALL = {"n_steps": 64, "batch_size": 256, "n_epochs": 2}


def test_ppo_smoke_run_and_save_load_give_identical_predictions(tmp_path):
    run = train("ppo", seed=1, timesteps=1024, n_envs=8, run_dir=str(tmp_path / "run"), eval_episodes=2,
                checkpoint_every=512, progress=False, hyperparams=SMALL, env_kwargs={"horizon": 1.0})
    for name in ("config.yml", "command.txt", "model.zip"):
        assert os.path.exists(os.path.join(run, name)), name
    model = PPO.load(os.path.join(run, "model.zip"), device="cpu")
    again = PPO.load(os.path.join(run, "model.zip"), device="cpu")
    obs = np.random.default_rng(0).uniform(-1, 1, (32, 18)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], again.predict(obs, deterministic=True)[0])
    assert model.num_timesteps >= 1024


def test_resume_after_kill(tmp_path):
    run = str(tmp_path / "killed")
    cmd = [sys.executable, "-m", "baselines.train", "--timesteps", "20000", "--n-envs", "8", "--run-dir", run,
           "--checkpoint-every", "1024", "--eval-episodes", "2", "--no-progress", "--hyperparams",
           "n_steps=64", "batch_size=256", "n_epochs=1", "--env-kwargs", "horizon=1.0"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(glob.glob(os.path.join(run, "checkpoints", "model_*_steps.zip"))) < 2:
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)  # no chance to clean up: only the checkpoints survive
    proc.wait()
    assert not os.path.exists(os.path.join(run, "model.zip"))
    done = subprocess.run([sys.executable, "-m", "baselines.train", "--resume", run, "--no-progress"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    model = PPO.load(os.path.join(run, "model.zip"), device="cpu")
    assert model.num_timesteps >= 20000
    with open(os.path.join(run, "command.txt")) as f:
        assert f.read().count("confine train") == 2


def test_rl_zoo3_tiny_run(tmp_path):
    out = subprocess.run([sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "confine_env/Confine-v0",
                          "--gym-packages", "confine_env", "-conf", os.path.join(ROOT, "baselines/hyperparams/ppo.yml"),
                          "-n", "256", "-f", str(tmp_path), "--seed", "0", "--eval-freq", "-1", "--hyperparams",
                          "n_envs:2", "n_steps:64", "batch_size:64"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert glob.glob(os.path.join(tmp_path, "ppo", "*", "*.zip"))


def test_shipped_model_loads_and_evaluates(tmp_path):
    assert os.path.exists(SHIPPED_MODEL), "baselines/models/ppo_case1.zip is missing"
    rows = evaluate([SHIPPED_MODEL, "open_loop:cw"], episodes=2, out=str(tmp_path), gif=True, horizon=5.0)
    assert len(rows) == 2 and all(np.isfinite(r.mean_return) for r in rows)
    for name in ("results.json", "table.md", "episodes.png", "episode.gif"):
        assert os.path.exists(tmp_path / name)


@pytest.mark.slow
def test_documented_training_run(tmp_path):
    """The README's full training command (about 10 minutes on 2 cores); opt in with -m slow."""
    run = train("ppo", seed=0, run_dir=str(tmp_path / "full"), progress=False)
    assert os.path.exists(os.path.join(run, "model.zip"))


def test_sac_smoke_run_with_replay_buffer_checkpoint(tmp_path):
    run = train("sac", seed=0, timesteps=400, n_envs=2, run_dir=str(tmp_path / "sac"), eval_episodes=1,
                checkpoint_every=200, progress=False, env_kwargs={"horizon": 1.0},
                hyperparams={"learning_starts": 100, "buffer_size": 2000, "batch_size": 32, "train_freq": 1,
                             "gradient_steps": 1})
    assert os.path.exists(os.path.join(run, "model.zip"))
    assert glob.glob(os.path.join(run, "checkpoints", "model_replay_buffer_*_steps.pkl"))
    # resume finds the buffer and the statistics under CheckpointCallback's names
    run = train(resume=run, progress=False)
    assert os.path.exists(os.path.join(run, "model.zip"))


def test_resume_skips_a_checkpoint_cut_short_by_a_kill(tmp_path):
    from baselines.train import _last_checkpoint

    ckpt = tmp_path / "checkpoints"
    ckpt.mkdir()
    run = train("ppo", seed=0, timesteps=512, n_envs=8, run_dir=str(tmp_path), eval_episodes=1,
                checkpoint_every=256, progress=False, hyperparams=SMALL, env_kwargs={"horizon": 1.0})
    good = _last_checkpoint(run)
    (ckpt / "model_999999_steps.zip").write_bytes(b"PK\x03\x04 truncated")  # a write the kill interrupted
    assert _last_checkpoint(run) == good
