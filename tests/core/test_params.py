"""The documented parameter tables equal the dataclass defaults; derived values are right."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import confine_env.core.scenarios as scenarios_module
from confine_env import make_scenario, scenario_names
from confine_env.core.params import Integrator, Leader, Physics, RewardOptions, Robot, Scenario, as_finite
from confine_env.core.scenarios import ROBOTS, flat_parameters

ROOT = Path(__file__).resolve().parents[2]


def _table(text: str) -> dict[str, dict[str, str]]:
    block = text.split("<!-- parameter-table:begin -->")[1].split("<!-- parameter-table:end -->")[0]
    rows = [r.strip().strip("|").split("|") for r in block.strip().splitlines()]
    header = [h.strip() for h in rows[0]]
    return {r[0].strip(): dict(zip(header, (c.strip() for c in r))) for r in rows[2:]}


def _value(cell: str) -> float:
    return float(cell.split()[0])


@pytest.mark.parametrize("source", ["module", "docs"])
def test_documented_defaults_equal_code(source):
    text = scenarios_module.__doc__ if source == "module" else (ROOT / "docs" / "environment.md").read_text()
    table = _table(text)
    for name in scenario_names():
        flat = flat_parameters(make_scenario(name), robot=ROBOTS[name])
        for field, row in table.items():
            assert math.isclose(_value(row[name]), float(flat[field]), rel_tol=1e-5), (name, field, row[name])
    not_numeric = {"name", "trajectory", "horizon", "residual", "keepout_filter", "terminate_on_violation",
                   "terminate_on_keepout", "terminate_on_leash", "graph", "method", "robot_max_speed",
                   "robot_max_turn_rate", "robot_heading_reference"}
    numeric = set(flat_parameters(make_scenario("case1"))) - not_numeric
    assert numeric == set(table)  # every numeric parameter is documented, under its flat keyword


def test_flat_keywords_are_the_fields_of_the_groups():
    flat = flat_parameters(make_scenario("pheeno", follower_model="unicycle"))
    sc = make_scenario("pheeno", follower_model="unicycle")
    assert flat["rtol"] == sc.integrator.rtol and flat["escape_factor"] == sc.reward.escape_factor
    assert flat["robot_sensing_period"] == sc.robot.sensing_period == ROBOTS["pheeno"].sensing_period
    assert flat["alpha"] == sc.physics.alpha and flat["n_followers"] == sc.n_followers


def test_dataclass_docstrings_name_every_field():
    for cls in (Physics, Scenario, Leader, Integrator, RewardOptions, Robot):
        for field in cls.__dataclass_fields__:
            assert re.search(rf"^\s+{field}:", cls.__doc__, re.M), (cls.__name__, field)


def test_overrides_reach_the_dataclass():
    sc = make_scenario("case2", alpha=8, dt=0.005, n_followers=7)
    assert (sc.physics.alpha, sc.dt, sc.n_followers, sc.physics.k) == (8, 0.005, 7, 0.03)


def test_derived_values():
    sc = make_scenario("case1")
    assert sc.horizon_time == sc.T == 40 * math.pi
    assert sc.max_steps == math.ceil(40 * math.pi / 0.02)
    assert math.isclose(sc.physics.natural_frequency, 3.0)
    assert math.isclose(sc.velocity_scale, 3.0)
    assert sc.escape_radius == 3.0
    ph = make_scenario("pheeno").physics
    assert math.isclose(ph.A * ph.R ** (1 - 2 * ph.alpha), 1.0)  # 1 cm/s^2 at the orbit radius


def test_paper_leader_fits_default_speed_bounds_with_margin():
    for name in scenario_names():
        sc = make_scenario(name)
        import numpy as np

        th = np.linspace(0, 1, 2001)
        target_speed = np.max(np.linalg.norm(sc.trajectory.derivative(th), axis=0)) / sc.T
        need = sc.leader.omega * sc.orbit_radius + target_speed
        assert 1.3 * need < sc.leader.max_speed < 2.0 * need, name


def test_laplacian():
    lap = Physics(graph=((0, 1), (1, 2))).laplacian(3)
    assert lap.tolist() == [[1, -1, 0], [-1, 2, -1], [0, -1, 1]]


@pytest.mark.parametrize("size", [1, 2, 16, 17, 100])
def test_as_finite_refuses_nan_and_inf_at_any_size_and_place(size):
    """Small arrays are checked element by element, large ones by numpy: both refuse the same."""
    for bad in (np.nan, np.inf, -np.inf):
        for place in {0, size // 2, size - 1}:
            value = np.zeros(size)
            value[place] = bad
            with pytest.raises(ValueError, match="x must be finite"):
                as_finite(value, (size,), "x")
    value = np.full(size, np.finfo(np.float64).max)
    np.testing.assert_array_equal(as_finite(value, (size,), "x"), value)
