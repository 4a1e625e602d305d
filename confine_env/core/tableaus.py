"""Explicit Runge-Kutta methods as data: each a Butcher tableau with its embedded error weights.

A method is its tableau (``c``, ``a``, ``b``), the error weights ``e = b - b_hat`` of its embedded
pair, its order and whether its last stage is the first of the next step (FSAL). The compiled
steps of :mod:`confine_env.core.kernels` are generated from these by
:mod:`confine_env.core.rk_codegen`, for both of the kernel's memory layouts; nothing else spells
the coefficients out.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Tableau", "DOPRI5", "METHODS"]


@dataclass(frozen=True)
class Tableau:
    """An explicit embedded Runge-Kutta pair.

    Attributes:
        name: the method's name in code (``dopri5``).
        order: the order of the propagated solution.
        c: stage times ``c_i`` (``c_0 = 0``), one per stage.
        a: the rows ``a_i = (a_i0, ..., a_i,i-1)`` of the stage matrix for stages ``1 .. s-1``.
        b: the propagated solution's weights, one per stage.
        e: the error weights ``b - b_hat``, one per stage; the local error estimate is
            ``h sum_i e_i k_i``.
        fsal: the last stage is evaluated at the new solution (``a_{s-1} = b``, ``c_{s-1} = 1``), so
            it is the next step's first stage.
    """

    name: str
    order: int
    c: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    e: tuple[float, ...]
    fsal: bool

    def __post_init__(self) -> None:
        s = len(self.c)
        if not (len(self.a) == s - 1 and len(self.b) == s and len(self.e) == s):
            raise ValueError(f"{self.name}: c, a (s - 1 rows), b and e must describe the same {s} stages")
        if any(len(row) != i + 1 for i, row in enumerate(self.a)):
            raise ValueError(f"{self.name}: row i of a must have i + 1 entries (explicit method)")
        if self.c[0] != 0.0:
            raise ValueError(f"{self.name}: c_0 must be 0")
        if self.fsal and not (self.a[-1] == self.b[:-1] and self.b[-1] == 0.0 and self.c[-1] == 1.0):
            raise ValueError(f"{self.name}: an FSAL method's last row of a is b, with c = 1 and b_last = 0")

    @property
    def stages(self) -> int:
        return len(self.c)


# Dormand and Prince 5(4) (Hairer, Norsett & Wanner, Solving ODEs I, Table II.5.2); the error
# weights as published (71/57600, ...), not computed as b - b_hat, whose rounding would differ.
DOPRI5 = Tableau(
    name="dopri5",
    order=5,
    c=(0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0),
    a=(
        (1 / 5,),
        (3 / 40, 9 / 40),
        (44 / 45, -56 / 15, 32 / 9),
        (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
        (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
        (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
    ),
    b=(35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0),
    e=(71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40),
    fsal=True,
)

METHODS: dict[str, Tableau] = {DOPRI5.name: DOPRI5}
