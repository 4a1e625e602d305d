"""Every Runge-Kutta pair of :mod:`confine_env.core.tableaus`: its order conditions, its error
against scipy's DOP853 (benchmarks/reference.py) in close passes, and the option that picks it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from kernel_batches import mixed_batch

import confine_env  # noqa: F401
from benchmarks.reference import reference_interval
from confine_env.core import kernels
from confine_env.core.params import Integrator, Physics
from confine_env.core.tableaus import DOP853, METHODS


def _weights_integrate(b, c, degree):
    return [sum(bi * ci**q for bi, ci in zip(b, c)) for q in range(degree)]


@pytest.mark.parametrize("name", sorted(METHODS))
def test_quadrature_conditions_up_to_the_order(name):
    """``sum b c^q = 1 / (q + 1)`` for ``q < order``, and each row of ``a`` sums to its ``c``."""
    t = METHODS[name]
    for q, value in enumerate(_weights_integrate(t.b, t.c, t.order)):
        assert value == pytest.approx(1.0 / (q + 1), abs=1e-13), (name, q)
    for i, row in enumerate(t.a, start=1):
        assert sum(row) == pytest.approx(t.c[i], abs=1e-13), (name, i)


def test_dop853_satisfies_tree_conditions_of_order_eight():
    """A sample of the 200 order-8 conditions beyond quadrature: ``sum b_i a_ij c_j^q = 1 / ((q + 1)(q + 2))``
    and ``sum b_i c_i a_ij c_j^q = 1 / ((q + 1)(q + 3))`` for every q they reach at order 8."""
    t = DOP853
    a = np.zeros((t.stages, t.stages))
    for i, row in enumerate(t.a, start=1):
        a[i, :len(row)] = row
    b, c = np.array(t.b), np.array(t.c)
    for q in range(7):
        assert b @ a @ c**q == pytest.approx(1.0 / ((q + 1) * (q + 2)), abs=1e-12), q
    for q in range(6):
        assert (b * c) @ a @ c**q == pytest.approx(1.0 / ((q + 1) * (q + 3)), abs=1e-12), q


def test_dop853_error_weights_vanish_on_what_both_of_their_rules_integrate():
    """``e`` is b minus a 5th-order rule, ``e_low`` b minus a 3rd-order one: both annihilate polynomials
    their lower rule integrates exactly, and neither is zero."""
    t = DOP853
    assert all(v == pytest.approx(0.0, abs=1e-13) for v in _weights_integrate(t.e, t.c, 5))
    assert all(v == pytest.approx(0.0, abs=1e-13) for v in _weights_integrate(t.e_low, t.c, 3))
    assert max(map(abs, t.e)) > 0.01 and max(map(abs, t.e_low)) > 0.01


@pytest.mark.parametrize("layout", ["registers", "stages"])
@pytest.mark.parametrize("name", sorted(METHODS))
def test_each_method_matches_dop853_in_close_passes_and_converges(name, layout):
    """One interval of 40 lanes, a fifth in head-on close passes at alpha = 10, on either memory
    layout (a zero coupling forces the stage-major one): the error shrinks with the tolerance and
    stays within 30 tol at 1e-8 and 1e-10 (the tolerance bounds the local error per substep, and a
    close pass takes many). The reference is scipy's DOP853."""
    B, N = 40, 3
    fol, lead, vel = mixed_batch(B, N, 11)
    physics = Physics()
    ref = np.stack([reference_interval(fol[:, :, b].T, lead[:, 0, b], vel[:, 0, b], 0.02, physics).T
                    for b in range(B)], axis=2)
    errors = []
    for tol in (1e-6, 1e-8, 1e-10):
        state, h = fol.copy(), np.full(B, 0.02)
        args = kernels.kernel_args(physics, N, tol, tol, name)
        if layout == "stages":
            args = args._replace(coupled=True, laplacian=np.zeros((N, N)))
        status, _ = kernels.integrate_interval(state, lead, vel, 0.02, h, args)
        assert not status.any()
        errors.append(float(np.abs(state - ref).max()))
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[1] < 30 * 1e-8 and errors[2] < 30 * 1e-10, errors


def test_the_higher_order_pair_takes_fewer_substeps():
    env5 = gym.make("confine_env/Confine-v0")
    env8 = gym.make("confine_env/Confine-v0", method="dop853")
    counts = []
    for env in (env5, env8):
        env.reset(seed=1)
        counts.append(sum(env.step(np.array([0.3, -0.2]))[4]["substeps"] for _ in range(50)))
    assert counts[1] < 0.8 * counts[0], counts  # 82 against 58 when this was written


def test_an_unknown_method_is_refused_with_the_accepted_names():
    with pytest.raises(ValueError, match=r"method must be one of \['dop853', 'dopri5'\], got 'rk4'"):
        Integrator(method="rk4")
    with pytest.raises(ValueError, match="method must be one of"):
        gym.make("confine_env/Confine-v0", method="rk4")


@pytest.mark.parametrize("root", [4, 8, 5])
def test_the_controller_takes_the_methods_root_of_the_error_ratio(root):
    from confine_env.core.rk_support import MAX_GROWTH, MAX_SHRINK, SAFETY, step_factor

    for q in (1e-9, 0.3, 1.0, 7.0, 1e6, 0.0):
        expected = min(MAX_GROWTH, max(MAX_SHRINK, SAFETY / max(q, 1e-300) ** (1.0 / root)))
        assert step_factor(q, root) == pytest.approx(expected, rel=1e-14)


def test_the_kernel_refuses_a_method_it_does_not_have():
    with pytest.raises(ValueError, match=r"method must be one of \['dop853', 'dopri5'\], got 'rk4'"):
        kernels.kernel_args(Physics(), 3, 1e-10, 1e-10, "rk4")
