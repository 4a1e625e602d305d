"""Trajectories: closed forms, derivatives against finite differences, waypoints and callables."""

from __future__ import annotations

import numpy as np
import pytest

from confine_env.core.trajectories import Case2Curve, Circle, FunctionTrajectory, Line, Waypoints

TRAJECTORIES = [
    Circle(), Circle(radius=3, turns=2.5, center=(1, -1), phase=0.7), Case2Curve(), Line((1, 2), (-3, 5)),
    Waypoints(((0, 0), (1, 2), (3, 1), (4, 4))), Waypoints(((0, 0), (1, 0), (1, 1), (0, 1)), closed=True),
    FunctionTrajectory(lambda th: (np.sin(th), th**2), lambda th: (np.cos(th), 2 * th)),
]


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda t: type(t).__name__)
def test_derivative_matches_central_difference(traj):
    th = np.linspace(0.01, 0.99, 37)
    h = 1e-6
    fd = (traj.position(th + h) - traj.position(th - h)) / (2 * h)
    np.testing.assert_allclose(traj.derivative(th), fd, rtol=1e-6, atol=1e-5)
    assert traj.position(th).shape == (2, 37)


def test_paper_closed_forms():
    th = np.array([0.0, 0.125, 0.5])
    np.testing.assert_allclose(Circle().position(th), [2 * np.cos(2 * np.pi * th), 2 * np.sin(2 * np.pi * th)])
    np.testing.assert_allclose(Case2Curve().position(th), [10 * np.cos(4 * np.pi * th), 2 * np.pi * th])
    assert Circle().position(np.zeros(1))[1, 0] == 0.0


def test_waypoints_pass_through_points_and_are_c1():
    pts = ((0, 0), (1, 2), (3, 1), (4, 4))
    w = Waypoints(pts)
    knots = w._spline.x
    np.testing.assert_allclose(w.position(knots).T, pts, atol=1e-12)
    eps = 1e-9
    for k in knots[1:-1]:
        np.testing.assert_allclose(w.derivative(np.array([k - eps])), w.derivative(np.array([k + eps])), rtol=1e-6)


def test_closed_waypoints_are_periodic():
    w = Waypoints(((0, 0), (1, 0), (1, 1), (0, 1)), closed=True)
    np.testing.assert_allclose(w.position(np.array([0.0])), w.position(np.array([1.0])), atol=1e-12)
    np.testing.assert_allclose(w.derivative(np.array([0.0])), w.derivative(np.array([1.0])), atol=1e-9)


def test_bad_waypoints_raise():
    with pytest.raises(ValueError, match="points"):
        Waypoints(((0, 0),))
    with pytest.raises(ValueError, match="repeat"):
        Waypoints(((0, 0), (0, 0), (1, 1)))


def test_callable_trajectory_rejects_non_finite():
    f = FunctionTrajectory(lambda th: (np.nan, 0.0), lambda th: (0.0, 0.0))
    with pytest.raises(ValueError, match="non-finite"):
        f.position(np.zeros(2))


def test_vectorized_callable():
    f = FunctionTrajectory(lambda th: np.stack([th, -th]), lambda th: np.stack([np.ones_like(th), -np.ones_like(th)]),
                           vectorized=True)
    np.testing.assert_allclose(f.position(np.array([0.5, 1.0])), [[0.5, 1.0], [-0.5, -1.0]])


def test_env_with_python_trajectory_matches_series_trajectory():
    """The Python fallback (callables) and the compiled series give the same episode."""
    import gymnasium as gym

    import confine_env  # noqa: F401

    circle = FunctionTrajectory(lambda th: (2 * np.cos(2 * np.pi * th), 2 * np.sin(2 * np.pi * th)),
                                lambda th: (-4 * np.pi * np.sin(2 * np.pi * th), 4 * np.pi * np.cos(2 * np.pi * th)))
    a = gym.make("confine_env/Confine-v0").unwrapped
    b = gym.make("confine_env/Confine-v0", trajectory=circle).unwrapped
    oa, _ = a.reset(seed=2)
    ob, _ = b.reset(seed=2)
    np.testing.assert_allclose(oa, ob, atol=1e-6)
    for _ in range(50):
        act = np.array([0.3, 0.6])
        ra, rb = a.step(act), b.step(act)
        np.testing.assert_allclose(ra[0], rb[0], atol=1e-5)
        np.testing.assert_allclose(ra[4]["target"], rb[4]["target"], atol=1e-12)
