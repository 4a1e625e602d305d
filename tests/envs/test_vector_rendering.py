"""The native vector env and the SB3 adapter render every lane's frame (``rgb_array``), equal to the
single env's frame of the same episode; Gymnasium's ``vector.RecordVideo`` and SB3's
``VecVideoRecorder`` record with them. The vector env's ``call``/``get_attr``/``set_attr``."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest

import confine_env  # noqa: F401

ENV_ID = "confine_env/Confine-v0"
pytest.importorskip("pygame")


def _actions(k: int) -> np.ndarray:
    return np.array([0.3, -0.05 * k])


def test_each_lanes_frame_is_the_single_envs_frame_of_that_episode_trails_included():
    envs = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", render_mode="rgb_array",
                        horizon=0.2)
    singles = [gym.make(ENV_ID, render_mode="rgb_array", horizon=0.2) for _ in range(3)]
    envs.reset(seed=7)
    for i, env in enumerate(singles):
        env.reset(seed=7 + i)
    for k in range(10):
        frames = envs.render()
        assert isinstance(frames, tuple) and len(frames) == 3
        for frame, env in zip(frames, singles):
            np.testing.assert_array_equal(frame, env.render())
        envs.step(np.stack([_actions(k)] * 3))
        for env in singles:
            env.step(_actions(k))
    assert not np.array_equal(frames[0], frames[1])  # different episodes, different frames


def test_an_autoreset_lane_starts_new_trails():
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array",
                        horizon=0.1)
    envs.reset(seed=0)
    for _ in range(5):
        envs.step(np.zeros((2, 2)))
        envs.render()
    envs.step(np.zeros((2, 2)))  # NEXT_STEP: this step resets both lanes
    fresh = envs.render()
    single = gym.make(ENV_ID, render_mode="rgb_array", horizon=0.1)
    single.reset(seed=0)
    # the lanes' second episodes come from their own generators, so compare the trail lengths
    assert all(len(trail) == 1 for lane in envs.unwrapped._renderer.trails.values() for trail in lane)
    assert fresh[0].shape == single.render().shape


def test_render_mode_none_renders_nothing_and_human_is_refused_naming_the_single_env():
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")
    assert envs.render() is None
    with pytest.raises(ValueError, match="render_mode must be None or 'rgb_array'.*ConfineEnv"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", render_mode="human")


def test_gymnasiums_vector_record_video_records_an_episode(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers.vector import RecordVideo

    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array",
                        horizon=0.2)
    folder = tmp_path / "videos"  # a new folder: RecordVideo warns before writing into an existing one
    envs = RecordVideo(envs, str(folder), episode_trigger=lambda episode: episode == 0)
    envs.reset(seed=0)
    for _ in range(12):
        envs.step(np.zeros((2, 2)))
    envs.close()
    videos = [f for f in os.listdir(folder) if f.endswith(".mp4")]
    assert videos and all(os.path.getsize(folder / f) > 0 for f in videos)


def test_sb3s_vec_video_recorder_records_from_the_adapter(tmp_path):
    pytest.importorskip("moviepy")
    vec_env = pytest.importorskip("stable_baselines3.common.vec_env")
    from confine_env.wrappers.sb3 import ConfineSB3VecEnv

    venv = ConfineSB3VecEnv(num_envs=2, render_mode="rgb_array", horizon=0.2)
    assert venv.render_mode == "rgb_array" and len(venv.get_images()) == 2
    recorder = vec_env.VecVideoRecorder(venv, str(tmp_path), record_video_trigger=lambda step: step == 0,
                                        video_length=8)
    recorder.reset()
    for _ in range(10):
        recorder.step(np.zeros((2, 2), dtype=np.float32))
    recorder.close()
    videos = [f for f in os.listdir(tmp_path) if f.endswith(".mp4")]
    assert videos and all(os.path.getsize(tmp_path / f) > 0 for f in videos)


def test_the_adapters_rows_of_one_episode_share_its_frame():
    pytest.importorskip("stable_baselines3")
    from confine_env.wrappers.sb3 import ConfineSB3VecEnv

    venv = ConfineSB3VecEnv(num_envs=2, n_leaders=2, render_mode="rgb_array")
    venv.seed(3)
    venv.reset()
    images = venv.get_images()
    assert len(images) == 4
    np.testing.assert_array_equal(images[0], images[1])
    assert not np.array_equal(images[1], images[2])


def test_call_get_attr_and_set_attr_as_sync_vector_env_has_them():
    envs = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", render_mode="rgb_array")
    envs.reset(seed=0)
    assert envs.get_attr("render_mode") == ("rgb_array",) * 3
    assert envs.call("render_mode") == ("rgb_array",) * 3
    frames = envs.call("render")
    assert len(frames) == 3 and all(f.shape == (500, 500, 3) for f in frames)
    assert [s.id for s in envs.call("spec")] == ["confine_env/Confine-v0"] * 3
    envs.set_attr("note", "a")
    assert envs.get_attr("note") == ("a",) * 3
    envs.set_attr("note", ["b", "b", "b"])
    assert envs.get_attr("note") == ("b",) * 3
    with pytest.raises(ValueError, match="share one env"):
        envs.set_attr("note", ["a", "b", "c"])
    with pytest.raises(ValueError, match="num_envs=3"):
        envs.set_attr("note", ["a", "a"])
    with pytest.raises(AttributeError):
        envs.get_attr("no_such_attribute")
