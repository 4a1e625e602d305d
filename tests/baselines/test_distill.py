"""Distillation of the planner (baselines/distill.py): a smoke run, its resume, and what it saves."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.distill import main  # noqa: E402

TINY = ["--workers", "1", "--fit-threads", "1", "--lanes-per-radius", "2", "--radii", "0.3", "0.6", "--horizon", "1.0",
        "--epochs", "1", "--window", "0", "--selection-samples", "4", "--planner", "candidates=4",
        "--planner", "horizon=0.4"]


def _log(out):
    with open(os.path.join(out, "log.jsonl")) as f:
        return [json.loads(line) for line in f]


@pytest.mark.parametrize("teacher", ["base", "student"])
def test_a_stopped_run_resumes_after_its_last_iteration(tmp_path, teacher):
    out, save = str(tmp_path / "run"), str(tmp_path / "student.zip")
    flags = TINY + ["--teacher", teacher]
    assert main(flags + ["--iterations", "1", "--out", out]) == 0
    first = _log(out)
    assert main(flags + ["--iterations", "2", "--out", out, "--save", save]) == 0
    log = _log(out)
    assert len(log) == 2 and log[0] == first[0]  # the finished iteration was kept, not redone
    data = np.load(os.path.join(out, "data_1.npz"))
    assert data["states"].shape[1] == 18 and data["labels"].shape == (len(data["states"]), 2)
    assert np.all(np.abs(data["labels"]) <= 1.0)
    assert log[1]["samples"] == len(data["states"]) + len(np.load(os.path.join(out, "data_0.npz"))["states"])
    assert os.path.exists(save) and os.path.exists(str(tmp_path / "student.config.yml"))


def test_the_saved_student_is_a_plain_sb3_model(tmp_path):
    from stable_baselines3 import PPO

    out, save = str(tmp_path / "run"), str(tmp_path / "student.zip")
    assert main(TINY + ["--iterations", "1", "--out", out, "--save", save]) == 0
    from agents.sb3 import model_env_kwargs

    assert model_env_kwargs(save) == {"residual": -1, "residual_scale": 0.5}  # it acts in its teacher's env
    model = PPO.load(save, device="cpu")
    action, _ = model.predict(np.zeros(18, np.float32), deterministic=True)
    assert action.shape == (2,)


def test_fit_regresses_the_policy_mean_on_weighted_labels():
    """``fit`` on labels that a linear map of the states gives: the student's deterministic actions
    come to match them (the loss it returns is theirs), and a zero weight leaves a sample out."""
    import torch
    from stable_baselines3 import PPO

    from baselines.distill import FitOptions, fit
    from confine_env.wrappers.sb3 import ConfineSB3VecEnv

    torch.set_num_threads(1)
    model = PPO("MlpPolicy", ConfineSB3VecEnv(1), device="cpu", seed=0, policy_kwargs={"net_arch": [32]})
    rng = np.random.default_rng(0)
    states = rng.uniform(-1, 1, (512, 18)).astype(np.float32)
    labels = np.tanh(states[:, :2] @ np.array([[0.8, -0.3], [0.2, 0.6]]))
    before = np.mean(np.sum((model.predict(states, deterministic=True)[0] - labels) ** 2, axis=1))
    loss = fit(model, states, labels, np.ones(len(states)), FitOptions(epochs=60, lr=3e-3, batch=64, seed=0))
    after = np.mean(np.sum((model.predict(states, deterministic=True)[0] - labels) ** 2, axis=1))
    assert after < 0.05 * before and after < 2e-3 and loss == pytest.approx(after, rel=0.5, abs=1e-3)
    far = labels.copy()
    far[:256] = -labels[:256]  # contradicting labels with zero weight: ignored
    weights = np.r_[np.zeros(256), np.ones(256)]
    fit(model, states, far, weights, FitOptions(epochs=20, lr=3e-3, batch=64, seed=0))
    kept = np.mean(np.sum((model.predict(states[:256], deterministic=True)[0] - labels[:256]) ** 2, axis=1))
    assert kept < 5e-3


def test_a_shorter_rerun_selects_within_its_own_iterations(tmp_path):
    """``--iterations K`` over a longer ``--out`` log is the K-iteration run: it selects among the
    first K iterations (a run cut to fit a wall-time budget ships what that run would have)."""
    import yaml

    out, save = str(tmp_path / "run"), str(tmp_path / "student.zip")
    assert main(TINY + ["--iterations", "2", "--out", out]) == 0
    log = _log(out)
    log[1]["selection"] = 1.0  # iteration 1 now wins outright, but a 1-iteration run never had it
    with open(os.path.join(out, "log.jsonl"), "w") as f:
        f.write("".join(json.dumps(row) + "\n" for row in log))
    assert main(TINY + ["--iterations", "1", "--out", out, "--save", save]) == 0
    with open(str(tmp_path / "student.config.yml")) as f:
        assert yaml.safe_load(f)["selected"]["iteration"] == 0
    assert main(TINY + ["--iterations", "2", "--out", out, "--save", save]) == 0
    with open(str(tmp_path / "student.config.yml")) as f:
        assert yaml.safe_load(f)["selected"]["iteration"] == 1


def test_fit_runs_on_its_threads_and_restores_the_count(monkeypatch):
    import torch

    import baselines.distill as distill

    seen = []
    monkeypatch.setattr(distill, "_fit", lambda *args: seen.append(torch.get_num_threads()) or 0.0)
    torch.set_num_threads(1)
    distill.fit(None, np.zeros((4, 18)), np.zeros((4, 2)), np.ones(4), distill.FitOptions(1, 1e-3, 4, 0, threads=2))
    assert seen == [2] and torch.get_num_threads() == 1


def test_worker_processes_collect_the_same_data(tmp_path):
    """Each radius group draws from its own ``[seed, iteration, group]``: two worker processes give
    the data, students and scores of one."""
    runs = {}
    for workers in ("1", "2"):
        out = str(tmp_path / f"w{workers}")
        assert main(TINY + ["--iterations", "2", "--workers", workers, "--out", out]) == 0
        runs[workers] = (out, _log(out))
    (out1, log1), (out2, log2) = runs["1"], runs["2"]
    for key in ("samples", "corrected", "loss", "selection"):
        assert [row[key] for row in log1] == [row[key] for row in log2]
    for it in range(2):
        a, b = np.load(os.path.join(out1, f"data_{it}.npz")), np.load(os.path.join(out2, f"data_{it}.npz"))
        for name in ("states", "labels", "corrected"):
            np.testing.assert_array_equal(a[name], b[name])


def test_with_several_leaders_every_leader_of_a_lane_is_a_row(tmp_path):
    """A shared-policy student (``ppo_m2``): each state is one leader's observation, each label
    that leader's action in the teacher's joint plan, and where the teacher did not correct its
    base the label is the student's own action on that row."""
    from stable_baselines3 import PPO

    from agents.numpy_policy import NumpyMlpPolicy

    student = os.path.join("baselines", "models", "ppo_m2.zip")
    out = str(tmp_path / "run")
    assert main(TINY + ["--student", student, "--iterations", "1", "--radii", "0.2", "--out", out]) == 0
    data = np.load(os.path.join(out, "data_0.npz"))
    states, labels, corrected = data["states"], data["labels"], data["corrected"]
    assert states.shape[1] == 6 + 4 + 4 * 3 and len(states) % 2 == 0 and len(states) > 0
    own = NumpyMlpPolicy.from_sb3(PPO.load(student, device="cpu")).actions(states)
    np.testing.assert_allclose(labels[~corrected], own[~corrected], atol=1e-6)
    leaders = states.reshape(-1, 2, states.shape[1])  # the rows of a step come lane by lane, leader by leader
    assert not np.array_equal(leaders[:, 0], leaders[:, 1])  # two leaders' own views, not one copied


def test_an_egocentric_student_is_labelled_and_fitted_as_it_acts(tmp_path):
    """The shipped ``ppo_m3`` is an ``EgocentricPolicy``, which has no numpy copy: the collection
    reads its actions through ``predict``, the labels where the teacher keeps its base are the
    student's own actions, and the fit moves the student's deterministic action (the leader-frame
    mean rotated back) toward the labels."""
    import torch
    from stable_baselines3 import PPO

    from agents.sb3 import SB3Policy
    from baselines.distill import FitOptions, fit

    student = os.path.join("baselines", "models", "ppo_m3.zip")
    out = str(tmp_path / "run")
    assert main(TINY + ["--student", student, "--iterations", "1", "--radii", "0.3", "--out", out]) == 0
    data = np.load(os.path.join(out, "data_0.npz"))
    states, labels, corrected = data["states"], data["labels"], data["corrected"]
    model = PPO.load(student, device="cpu")
    own = SB3Policy(model).predict(states, deterministic=True)[0]
    assert (~corrected).mean() > 0.5  # most labels are the base's own action (else the next line checks nothing)
    np.testing.assert_allclose(labels[~corrected], own[~corrected], atol=1e-6)
    target = np.clip(own + 0.3, -1.0, 1.0).astype(np.float32)
    before = np.mean((own - target) ** 2)
    fit(model, states, target, np.ones(len(states)), FitOptions(30, 1e-3, 64, 0))
    with torch.no_grad():
        after = np.mean((model.predict(states, deterministic=True)[0] - target) ** 2)
    assert after < 0.5 * before
