"""Rendering: ``rgb_array`` draws each body where it is, headless; ``human`` runs with a dummy display."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import confine_env  # noqa: F401

ENV_ID = "confine_env/Confine-v0"


def test_rgb_array_render_is_headless_and_draws_each_body_where_it_is():
    """Case 1's frame spans the target circle (radius 2) plus the escape radius (3) each side, 10
    units in 500 pixels, centred on the origin, y up: so a body at (x, y) is at pixel column
    250 + 50 x, row 250 - 50 y, in its colour."""
    env = gym.make(ENV_ID, render_mode="rgb_array")
    followers = np.array([[2.0, 1.0, 0.0, 0.0], [-1.0, -2.0, 0.0, 0.0], [0.5, 3.0, 0.0, 0.0]])
    env.reset(seed=0, options={"followers": followers, "leader": np.array([3.5, 0.5])})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (500, 500, 3)

    def pixel(x, y):
        return tuple(frame[int(250 - 50 * y), int(250 + 50 * x)])

    assert pixel(3.5, 0.5) == (40, 90, 220)  # the leader
    assert all(pixel(x, y) == (200, 40, 40) for x, y in followers[:, :2])  # the followers
    assert pixel(2.0, 0.0) == (230, 80, 160)  # the target, gamma(0)
    assert pixel(-4.0, 4.0) == (250, 250, 250)  # background far from everything
    env.step(np.array([0.5, 0.5]))
    assert not np.array_equal(env.render(), frame)  # the bodies moved
    env.close()

def test_human_render_mode_runs_with_a_dummy_display(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make(ENV_ID, render_mode="human", horizon=0.1)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(2))
    assert env.unwrapped._renderer.window is not None
    env.close()
