"""The compiled Runge-Kutta steps are generated from the tableaus: the committed source is what the
generator writes today, every coefficient of a method appears there once per layout, and a
tableau that breaks its own rules is refused."""

from __future__ import annotations

import dataclasses
import re

import pytest

from confine_env.core import rk_codegen
from confine_env.core.tableaus import DOPRI5, METHODS, Tableau


def test_the_committed_steps_are_what_the_generator_writes():
    assert rk_codegen.GENERATED.read_text() == rk_codegen.generate(), (
        "confine_env/core/_rk_steps.py is stale: run python -m confine_env.core.rk_codegen")


@pytest.mark.parametrize("name", sorted(METHODS))
def test_each_method_has_one_step_per_layout(name):
    source = rk_codegen.generate()
    assert len(re.findall(rf"^def {name}_registers\(", source, re.M)) == 1
    assert len(re.findall(rf"^def {name}_stages\(", source, re.M)) == 1


def test_the_tableau_is_the_only_place_the_coefficients_are_written():
    # an interior coefficient of DOPRI5 appears in the generated steps (each layout uses it once per
    # component, or once), and nowhere in the hand-written kernel
    from confine_env.core import kernels

    coefficient = repr(DOPRI5.a[3][1])  # -25360 / 2187
    assert coefficient in rk_codegen.GENERATED.read_text()
    kernel_source = open(kernels.__file__).read()
    assert coefficient not in kernel_source and "25360" not in kernel_source


def test_dopri5_satisfies_its_order_conditions_up_to_five():
    """sum b = 1, sum b c = 1/2, sum b c^2 = 1/3, sum b c^3 = 1/4, sum b c^4 = 1/5, row sums = c,
    and the embedded weights b - e are a 4th-order rule (sum (b - e) c^3 = 1/4)."""
    b, c, e = DOPRI5.b, DOPRI5.c, DOPRI5.e
    for q in range(5):
        assert sum(bi * ci**q for bi, ci in zip(b, c)) == pytest.approx(1.0 / (q + 1), abs=1e-14)
    for i, row in enumerate(DOPRI5.a, start=1):
        assert sum(row) == pytest.approx(c[i], abs=1e-14)
    b_hat = [bi - ei for bi, ei in zip(b, e)]
    for q in range(4):
        assert sum(bi * ci**q for bi, ci in zip(b_hat, c)) == pytest.approx(1.0 / (q + 1), abs=1e-14)


@pytest.mark.parametrize(("change", "match"), [
    ({"c": (0.1, *DOPRI5.c[1:])}, "c_0 must be 0"),
    ({"b": DOPRI5.b[:-1]}, "the same 7 stages"),
    ({"a": (*DOPRI5.a[:-1], (*DOPRI5.a[-1][:-1], 0.5))}, "FSAL"),
    ({"a": ((0.2, 0.1), *DOPRI5.a[1:])}, "explicit method"),
    ({"e_low": (0.0,) * 6}, "e_low must have one weight per stage"),
    ({"controller_root": 0}, "controller_root must be a positive integer"),
])
def test_a_tableau_that_breaks_its_rules_is_refused(change, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(DOPRI5, **change)


def test_a_method_that_is_not_fsal_is_not_generated():
    heun = Tableau(name="heun", order=2, c=(0.0, 1.0), a=((1.0,),), b=(0.5, 0.5), e=(0.5, -0.5), fsal=False,
                  controller_root=2)
    with pytest.raises(ValueError, match="only FSAL methods"):
        rk_codegen._check(heun)
