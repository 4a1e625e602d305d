"""SB3 training scripts: smoke run, save/load, resume after a kill, rl-zoo3, the shipped model.

The documented full training run (``confine train --seed 0``) is a CI stage of its own, its
selected model held to the shipped model's lower 95% bound: ``tools/training_recipe.py``."""

from __future__ import annotations

import glob
import json
import os
import pickle
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC

from baselines.evaluate import SHIPPED_MODEL, evaluate
from baselines.train import RunRequest, train
from confine_env.envs.single import ConfineEnv

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SMALL = {"n_steps": 64, "batch_size": 256, "n_epochs": 2}


def test_ppo_smoke_run_saves_the_trained_policy_and_its_normalisation(tmp_path):
    """A run with VecNormalize: ``load_sb3_policy`` (what ``confine evaluate`` uses) applies the saved
    statistics exactly as SB3's VecNormalize does, the statistics were really learned (not the
    identity), and a second run with the same seed saves the same weights while another seed does not."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.sb3 import load_sb3_policy

    def run(seed, name):
        return train(RunRequest("ppo", seed=seed, timesteps=1024, n_envs=8, run_dir=str(tmp_path / name),
                                eval_episodes=2, checkpoint_every=512, hyperparams={**SMALL, "normalize": True},
                                env_kwargs={"horizon": 1.0}), progress=False)

    path = run(1, "a")
    for name in ("config.yml", "command.txt", "model.zip", "vecnormalize.pkl", "best/best_model.zip",
                 "best/vecnormalize.pkl", "best/selection.json"):
        assert os.path.exists(os.path.join(path, name)), name
    selected = load_sb3_policy(os.path.join(path, "best", "best_model.zip"))
    assert selected.obs_rms is not None  # the selected model finds its statistics beside it
    policy = load_sb3_policy(os.path.join(path, "model.zip"))
    assert policy.model.num_timesteps >= 1024
    stats = VecNormalize.load(os.path.join(path, "vecnormalize.pkl"), DummyVecEnv([lambda: ConfineEnv()]))
    assert stats.obs_rms.count > 1024 and np.abs(stats.obs_rms.mean).max() > 0.05  # learned, not the identity
    obs = np.random.default_rng(0).uniform(-2, 2, (64, 18)).astype(np.float32)
    np.testing.assert_allclose(policy.normalize(obs), stats.normalize_obs(obs), rtol=1e-6, atol=1e-6)
    want = policy.model.predict(stats.normalize_obs(obs), deterministic=True)[0]
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], want)
    assert not np.array_equal(policy.model.predict(obs, deterministic=True)[0], want)  # normalising matters
    same = PPO.load(os.path.join(run(1, "b"), "model.zip"), device="cpu").policy.state_dict()
    other = PPO.load(os.path.join(run(2, "c"), "model.zip"), device="cpu").policy.state_dict()
    weights = policy.model.policy.state_dict()
    assert all(torch.equal(weights[k], same[k]) for k in weights)
    assert not all(torch.equal(weights[k], other[k]) for k in weights)


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_or_interrupted_run_resumes_to_the_uninterrupted_runs_models(tmp_path, how):
    """SIGKILL leaves only the checkpoints; SIGTERM writes the snapshot of the rollout in progress.
    Either way ``--resume`` goes on from the training state saved beside the checkpoint, so the
    final model and the selected one equal, tensor for tensor, those of a run that never stopped
    (checkpoints every 1024 steps fall inside rollouts of 512, so the grid is not the rollouts')."""
    from baselines.recipe import same_weights

    settings = {"timesteps": 20000, "n_envs": 8, "checkpoint_every": 1024, "eval_episodes": 2,
                "hyperparams": {"n_steps": 64, "batch_size": 256, "n_epochs": 1}, "env_kwargs": {"horizon": 1.0}}
    reference = train(RunRequest("ppo", run_dir=str(tmp_path / "reference"), **settings), progress=False)
    run = str(tmp_path / "stopped")
    cmd = [sys.executable, "-m", "baselines.train_command", "--timesteps", "20000", "--n-envs", "8", "--run-dir", run,
           "--checkpoint-every", "1024", "--eval-episodes", "2", "--no-progress", "--hyperparams",
           "n_steps=64", "batch_size=256", "n_epochs=1", "--env-kwargs", "horizon=1.0"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(glob.glob(os.path.join(run, "checkpoints", "model_*_steps.zip"))) < 4:
        time.sleep(0.2)
    proc.send_signal(how)
    proc.wait()
    assert not os.path.exists(os.path.join(run, "model.zip"))
    states = glob.glob(os.path.join(run, "checkpoints", "model_state_*_steps.pkl"))
    assert len(states) >= 4
    done = subprocess.run([sys.executable, "-m", "baselines.train_command", "--resume", run, "--no-progress"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "no training state" not in done.stdout
    for name in ("model.zip", os.path.join("best", "best_model.zip")):
        assert same_weights(os.path.join(run, name), os.path.join(reference, name)) == [], name
    with open(os.path.join(run, "best", "selection.json")) as f, \
            open(os.path.join(reference, "best", "selection.json")) as g:
        assert json.load(f) == json.load(g)
    with open(os.path.join(run, "command.txt")) as f:
        assert f.read().count("confine train") == 2


def test_a_checkpoint_without_its_training_state_resumes_with_a_warning_and_differs(tmp_path, capsys):
    """An older checkpoint (no state file) still resumes, with its environments reset, and says so:
    then the model is not the uninterrupted run's, which shows what the state file carries."""
    from baselines.recipe import same_weights

    settings = {"timesteps": 2048, "n_envs": 8, "checkpoint_every": 1024, "eval_episodes": 2,
                "hyperparams": SMALL, "env_kwargs": {"horizon": 1.0}}
    reference = train(RunRequest("ppo", run_dir=str(tmp_path / "reference"), **settings), progress=False)
    run = str(tmp_path / "old")
    train(RunRequest("ppo", run_dir=run, **settings), progress=False)
    checkpoints = os.path.join(run, "checkpoints")
    for path in glob.glob(os.path.join(checkpoints, "*_2048_steps.*")) + [os.path.join(run, "model.zip")]:
        os.remove(path)
    os.remove(os.path.join(checkpoints, "model_state_1024_steps.pkl"))
    capsys.readouterr()
    train(resume=run, progress=False)
    assert "no training state beside it" in capsys.readouterr().out
    assert same_weights(os.path.join(run, "model.zip"), os.path.join(reference, "model.zip")) != []


@pytest.mark.parametrize("record", [1e12, -1e12])
def test_a_resumed_run_keeps_its_selected_model_unless_a_later_one_beats_it(tmp_path, record):
    """``best/selection.json`` records the selected checkpoint; ``--resume`` starts from its score
    and from the run's own selection settings. With the record out of reach, the resumed half's
    evaluations never replace the selected model; with it at the bottom, the first one does."""
    import yaml

    run = str(tmp_path / "run")
    train(RunRequest("ppo", seed=0, timesteps=1024, run_dir=run, n_envs=8, eval_episodes=2, checkpoint_every=512,
                     hyperparams=SMALL, env_kwargs={"horizon": 1.0}), progress=False)
    record_path = os.path.join(run, "best", "selection.json")
    with open(record_path) as f:
        first = json.load(f)
    assert first["steps"] in (512, 1024) and np.isfinite(first["mean_reward"])
    with open(os.path.join(run, "best", "best_model.zip"), "rb") as f:
        selected = f.read()
    with open(record_path, "w") as f:
        json.dump({"steps": first["steps"], "mean_reward": record}, f)
    config_path = os.path.join(run, "config.yml")
    with open(config_path) as f:
        config = yaml.safe_load(f)
    config["hyperparams"]["n_timesteps"] = 3072
    with open(config_path, "w") as f:
        yaml.safe_dump(config, f, sort_keys=False)
    train(resume=run, progress=False)  # the defaults (16 episodes, every 200k steps) give way to the run's
    assert PPO.load(os.path.join(run, "model.zip"), device="cpu").num_timesteps >= 3072
    with open(record_path) as f:
        after = json.load(f)
    with open(os.path.join(run, "best", "best_model.zip"), "rb") as f:
        unchanged = f.read() == selected
    if record > 0:
        assert unchanged and after["mean_reward"] == record
    else:
        assert not unchanged and after["steps"] > 1024 and np.isfinite(after["mean_reward"])


def test_rl_zoo3_tiny_run(tmp_path):
    out = subprocess.run([sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "confine_env/Confine-v0",
                          "--gym-packages", "confine_env", "-conf", os.path.join(ROOT, "baselines/hyperparams/ppo.yml"),
                          "-n", "256", "-f", str(tmp_path), "--seed", "0", "--eval-freq", "-1", "--hyperparams",
                          "n_envs:2", "n_steps:64", "batch_size:64"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert glob.glob(os.path.join(tmp_path, "ppo", "*", "*.zip"))


def test_shipped_model_loads_and_evaluates(tmp_path):
    """The shipped model through ``evaluate`` (its residual mode read from ppo_case1.config.yml) gives
    the returns and successes of single-env episodes played here with the same seeds; it beats the
    zero-correction residual, i.e. the model's corrections matter."""
    from agents.loading import load_policy

    assert os.path.exists(SHIPPED_MODEL), "baselines/models/ppo_case1.zip is missing"
    rows = evaluate([SHIPPED_MODEL, "open_loop:cw"], episodes=2, out=str(tmp_path), gif=True, horizon=5.0,
                    init_radius=0.3)
    for name in ("results.json", "table.md", "episodes.png", "episode.gif"):
        assert os.path.exists(tmp_path / name)
    policy = load_policy(SHIPPED_MODEL, None)
    returns, wins, zero_returns = [], 0, []
    for e in range(2):
        for act, out in ((lambda o: policy.predict(o, deterministic=True)[0], returns), (lambda o: np.zeros(2),
                                                                                         zero_returns)):
            env = ConfineEnv(residual=-1, residual_scale=0.5, horizon=5.0, init_radius=0.3)
            obs, _ = env.reset(seed=10_000 + e)
            total, term, trunc = 0.0, False, False
            while not (term or trunc):
                obs, r, term, trunc, info = env.step(act(obs))
                total += r
            out.append(total)
            if out is returns:
                wins += bool(info["confined"]) and not term
    assert rows[0].mean_return == pytest.approx(np.mean(returns), rel=1e-9)
    assert rows[0].success_rate == wins / 2
    assert np.mean(returns) != pytest.approx(np.mean(zero_returns))


def test_sac_smoke_run_with_replay_buffer_checkpoint(tmp_path):
    """SAC checkpoints its replay buffer; resuming from the 200-step checkpoint loads it, so the
    final buffer holds both halves of the run, not only the resumed half."""
    from stable_baselines3.common.buffers import ReplayBuffer

    run = train(RunRequest("sac", seed=0, timesteps=400, n_envs=2, run_dir=str(tmp_path / "sac"), eval_episodes=1,
                           checkpoint_every=200, env_kwargs={"horizon": 1.0},
                           hyperparams={"learning_starts": 100, "buffer_size": 2000, "batch_size": 32,
                                        "train_freq": 1, "gradient_steps": 1}),
                progress=False)
    ckpt = os.path.join(run, "checkpoints")
    assert os.path.exists(os.path.join(run, "model.zip"))
    assert os.path.exists(os.path.join(ckpt, "model_replay_buffer_200_steps.pkl"))
    for path in glob.glob(os.path.join(ckpt, "model*_400_steps*")):  # back to the mid-run checkpoint
        os.remove(path)
    os.remove(os.path.join(run, "model.zip"))
    run = train(resume=run, progress=False)
    model = SAC.load(os.path.join(run, "model.zip"), device="cpu")
    assert model.num_timesteps == 400
    with open(os.path.join(ckpt, "model_replay_buffer_400_steps.pkl"), "rb") as f:
        buffer: ReplayBuffer = pickle.load(f)
    # 99 rows from the checkpoint (SB3 saves at step 200 before storing that step's transition) and
    # 100 from the resumed half; without the buffer it would hold 100
    assert buffer.size() == 199


def test_resume_skips_a_checkpoint_cut_short_by_a_kill(tmp_path):
    from baselines.train import _last_checkpoint

    ckpt = tmp_path / "checkpoints"
    ckpt.mkdir()
    run = train(RunRequest("ppo", seed=0, timesteps=512, n_envs=8, run_dir=str(tmp_path), eval_episodes=1,
                           checkpoint_every=256, hyperparams=SMALL, env_kwargs={"horizon": 1.0}), progress=False)
    good = _last_checkpoint(run)
    (ckpt / "model_999999_steps.zip").write_bytes(b"PK\x03\x04 truncated")  # a write the kill interrupted
    assert _last_checkpoint(run) == good


def test_generalist_recipe_smoke_run_is_reproducible_and_evaluates_on_other_n(tmp_path):
    """The generalist recipe in miniature: the randomised set-encoded run trains,
    saves its encoding in config.yml, a second run with the same seed saves the same weights, and
    the model plays a scenario with another N than any it was built on."""
    from agents.loading import load_policy
    from confine_env.core.engine import BatchEngine
    from confine_env.core.scenarios import make_scenario

    def run(name):
        return train(RunRequest("ppo", seed=5, timesteps=768, n_envs=6, run_dir=str(tmp_path / name), eval_episodes=2,
                                checkpoint_every=384, base="ppo_generalist", hyperparams={**SMALL, "n_steps": 128},
                                env_kwargs={"horizon": 1.0, "randomization_groups": 3}), progress=False)

    path = os.path.join(run("a"), "model.zip")
    again = os.path.join(run("b"), "model.zip")
    weights = PPO.load(path, device="cpu").policy.state_dict()
    same = PPO.load(again, device="cpu").policy.state_dict()
    assert all(torch.equal(weights[k], same[k]) for k in weights)
    assert "FollowerSetExtractor" in type(PPO.load(path, device="cpu").policy.features_extractor).__name__
    sc = make_scenario("case1", n_followers=7, residual=-1, residual_scale=0.5, horizon=0.5)
    policy = load_policy(path, sc)
    assert policy.observation_options == {"observation_encoding": "set", "max_followers": 10}
    engine = BatchEngine(sc, 2, "set", max_followers=10)
    engine.reset(np.arange(2), [np.random.default_rng(0)] * 2, {"init_radius": 0.3})
    action = policy.predict(engine.observe()[:, 0])[0]
    snap = engine.snapshot()
    snap["fol"] = snap["fol"][:, ::-1].copy()  # the same followers, labelled the other way round
    engine.restore(snap)
    np.testing.assert_allclose(policy.predict(engine.observe()[:, 0])[0], action, atol=1e-6)


def test_plain_recipe_smoke_run_has_no_open_loop_base(tmp_path):
    """The plain recipe in miniature: no residual mode, so the policy's action is the
    leader's velocity itself, and evaluation builds the env without one."""
    import yaml

    from agents.loading import policy_env_kwargs

    path = train(RunRequest("ppo", seed=0, timesteps=512, n_envs=4, run_dir=str(tmp_path / "plain"), eval_episodes=2,
                            checkpoint_every=256, base="plain", hyperparams=SMALL, env_kwargs={"horizon": 1.0}),
                 progress=False)
    config = yaml.safe_load(open(os.path.join(path, "config.yml")))
    assert config["base"] == "plain" and "residual" not in config["hyperparams"]["env_kwargs"]
    assert config["hyperparams"]["env_kwargs"]["terminate_on_keepout"] is False
    assert policy_env_kwargs(os.path.join(path, "model.zip")) == {}  # training-only options stay behind


def test_lin_schedule_decays_the_learning_rate_to_zero_and_bad_strings_are_refused(tmp_path):
    """rl-zoo3's ``learning_rate: lin_<start>``: SB3 gets a schedule from start (progress 1) to 0
    (progress 0), the trained model's optimiser ends near 0, and a malformed string names the key."""
    from baselines.train import schedules

    hp = schedules({"learning_rate": "lin_3e-4", "clip_range": 0.2, "n_epochs": 5})
    assert (hp["learning_rate"](1.0), hp["learning_rate"](0.5), hp["learning_rate"](0.0)) == (3e-4, 1.5e-4, 0.0)
    assert hp["clip_range"] == 0.2 and hp["n_epochs"] == 5
    for bad in ("lin_", "lin_-1", "cos_3e-4", "3e-4x"):
        with pytest.raises(ValueError, match="learning_rate"):
            schedules({"learning_rate": bad})
    path = train(RunRequest("ppo", seed=0, timesteps=1024, n_envs=4, run_dir=str(tmp_path / "lin"), eval_episodes=1,
                            checkpoint_every=1024, hyperparams={**SMALL, "learning_rate": "lin_1e-3"},
                            env_kwargs={"horizon": 1.0}), progress=False)
    model = PPO.load(os.path.join(path, "model.zip"), device="cpu")
    assert model.lr_schedule(0.5) == 5e-4  # the schedule is saved with the model (and --resume keeps it)
    assert model.policy.optimizer.param_groups[0]["lr"] == 0.0  # the rate of the last update, at progress 0


def test_key_values_read_exponent_floats_as_numbers():
    from baselines.train import _parse_kv

    parsed = _parse_kv(["keepout_filter=1e-10", "horizon=[2, 1e1]", "hp={a: 3e-4}", "policy=EgocentricPolicy",
                        "learning_rate=lin_3e-4", "leash_factor=inf", "ent_coef=nan", "name=Infinity"])
    assert parsed == {"keepout_filter": 1e-10, "horizon": [2, 10.0], "hp": {"a": 3e-4},
                      "policy": "EgocentricPolicy", "learning_rate": "lin_3e-4", "leash_factor": float("inf"),
                      "ent_coef": "nan", "name": "Infinity"}  # only exponent forms and inf become numbers
    assert isinstance(parsed["keepout_filter"], float)


def test_a_curriculum_run_logs_its_level_and_selects_on_the_full_task(tmp_path):
    """The ``ppo_scratch`` base with a two-level curriculum that any episode passes: TensorBoard
    gets ``curriculum/level`` at every rollout's end, and it moves at the first redraw."""
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

    still = {"target_speed": [0.0, 0.0], "n_followers": [3, 3], "A_scale": [1.0, 1.0], "k_scale": [1.0, 1.0],
             "alpha": [10.0, 10.0], "init_radius": [0.02, 0.02]}
    curriculum = {"levels": [still, {**still, "target_speed": [1.0, 1.0]}], "threshold": 0.0, "min_episodes": 1}
    run = train(RunRequest(base="ppo_scratch", timesteps=1024, n_envs=8, run_dir=str(tmp_path / "c"),
                           env_kwargs={"curriculum": curriculum, "horizon": 0.2, "redraw_every": 100},
                           hyperparams={"n_steps": 64, "batch_size": 256, "n_epochs": 1}, eval_episodes=2,
                           checkpoint_every=512), progress=False)
    from tensorboard.util.tensor_util import make_ndarray

    levels = [float(make_ndarray(v.tensor)) if v.HasField("tensor") else v.simple_value
              for path in glob.glob(os.path.join(run, "tb", "**", "events.out.tfevents.*"), recursive=True)
              for event in EventFileLoader(path).Load() for v in event.summary.value if v.tag == "curriculum/level"]
    assert levels == [0.0, 1.0]  # the first rollout (64 steps) before the first redraw, the second after it


def test_the_same_ad_hoc_command_again_resumes_and_does_not_train_anew(tmp_path, capsys):
    request = RunRequest(timesteps=1024, n_envs=8, run_dir=str(tmp_path / "again"), env_kwargs={"horizon": 0.2},
                         hyperparams={"n_steps": 64, "batch_size": 256, "n_epochs": 1}, eval_episodes=2,
                         checkpoint_every=512)
    run = train(request, progress=False)
    stamp = os.path.getmtime(os.path.join(run, "model.zip"))
    capsys.readouterr()
    train(request, progress=False)  # finished: found, not trained again
    assert "already trained" in capsys.readouterr().out
    assert os.path.getmtime(os.path.join(run, "model.zip")) == stamp


def test_a_run_killed_between_its_last_checkpoint_and_its_final_model_gets_the_model_on_resume(tmp_path):
    request = RunRequest(timesteps=1024, n_envs=8, run_dir=str(tmp_path / "late"), env_kwargs={"horizon": 0.2},
                         hyperparams={"n_steps": 64, "batch_size": 256, "n_epochs": 1}, eval_episodes=2,
                         checkpoint_every=512)
    run = train(request, progress=False)
    os.remove(os.path.join(run, "model.zip"))  # as if the kill came just before it was written
    train(request, progress=False)
    from baselines.recipe import same_weights

    assert same_weights(os.path.join(run, "model.zip"), os.path.join(run, "checkpoints", "model_1024_steps.zip")) == []


def test_each_checkpoint_is_written_once_and_gsde_runs_say_they_resume_approximately(tmp_path, monkeypatch):
    """The last rollout's own grid step is left to the finished checkpoint, written after training,
    so no name is written twice (a kill between two writes would leave a mismatched pair); gSDE
    draws its exploration before a rollout starts, so its runs do not claim an exact resume."""
    import baselines.train as train_module
    from baselines.training_state import supports_exact_resume

    written = []
    save = train_module._save_checkpoint
    monkeypatch.setattr(train_module, "_save_checkpoint",
                        lambda run, tag, steps=None, snapshot=None: (written.append(steps or run.model.num_timesteps),
                                                                     save(run, tag, steps, snapshot)))
    request = RunRequest("ppo", run_dir=str(tmp_path / "grid"), timesteps=2048, n_envs=8, checkpoint_every=1024,
                         eval_episodes=2, hyperparams={**SMALL, "n_epochs": 1}, env_kwargs={"horizon": 1.0})
    train(request, progress=False)
    assert sorted(written) == [1024, 2048] and len(set(written)) == len(written)
    sde = PPO("MlpPolicy", ConfineEnv(), use_sde=True, device="cpu", n_steps=64)
    assert not supports_exact_resume(sde) and supports_exact_resume(PPO("MlpPolicy", ConfineEnv(), device="cpu"))


def test_an_unknown_algo_is_refused_before_any_folder_is_made(tmp_path):
    with pytest.raises(ValueError, match=r"algo must be one of \['ppo', 'sac'\], got 'dqn'"):
        train(RunRequest("dqn", run_dir=str(tmp_path / "run")), progress=False)
    assert not (tmp_path / "run").exists()
