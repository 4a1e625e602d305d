"""Explicit Runge-Kutta methods as data: each a Butcher tableau with its embedded error weights.

A method is its tableau (``c``, ``a``, ``b``), the error weights ``e = b - b_hat`` of its embedded
pair (two sets for DOP853's combined estimate), its order, the root its step-size controller
takes of the error ratio, and whether its last stage is the first of the next step (FSAL). The compiled
steps of :mod:`confine_env.core.kernels` are generated from these by
:mod:`confine_env.core.rk_codegen`, for both of the kernel's memory layouts; nothing else spells
the coefficients out.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Tableau", "DOPRI5", "DOP853", "METHODS", "method_index"]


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
        controller_root: the controller's ``h <- h * SAFETY q^(-1 / controller_root)`` for error
            ratio ``q`` (:func:`confine_env.core.rk_support.step_factor`).
        e_low: ``None``, or the weights of a second, lower-order estimate that the error ratio
            combines with ``e``'s as Hairer's DOP853 does: ``q = q_e^2 / sqrt(q_e^2 + 0.01 q_low^2)``.
    """

    name: str
    order: int
    c: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    e: tuple[float, ...]
    fsal: bool
    controller_root: int
    e_low: tuple[float, ...] | None = None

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
        if self.e_low is not None and len(self.e_low) != s:
            raise ValueError(f"{self.name}: e_low must have one weight per stage ({s})")
        if self.controller_root < 1:
            raise ValueError(f"{self.name}: controller_root must be a positive integer")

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
    controller_root=4,  # 1/4 rather than the textbook 1/5: slightly more cautious, and two square roots
)

# Dormand and Prince 8(5,3) as in Hairer's dop853.f (Solving ODEs I, section II.10), with its
# twelfth-stage solution evaluated once more at the new point as stage 13: the next step's first
# (FSAL), as scipy's DOP853 does. The coefficients are scipy's (``dop853_coefficients``) to double
# precision. Its error is the 5th-order estimate ``e`` tempered by the 3rd-order ``e_low``, an
# O(h^8) quantity, hence the eighth root in the controller.
DOP853 = Tableau(
    name="dop853",
    order=8,
    c=(0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333,
       0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0, 1.0),
    a=(
        (0.05260015195876773,),
        (0.0197250569845379, 0.0591751709536137),
        (0.02958758547680685, 0.0, 0.08876275643042054),
        (0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792),
        (0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242),
        (0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125),
        (0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402,
         0.008273789163814023),
        (0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671,
         20.154067550477894, -43.48988418106996),
        (0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193,
         15.279233632882423, -33.28821096898486, -0.020331201708508627),
        (-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927,
         -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196),
        (2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188,
         27.94888452941996, -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636),
        (0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
         0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259),
    ),
    b=(0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
       0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259, 0.0),
    e=(0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502, 1.6643771824549864,
       -0.35032884874997366, 0.3341791187130175, 0.08192320648511571, -0.022355307863886294, 0.0),
    e_low=(-0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
           -0.4226823213237919, -0.1521609496625161, 0.20136540080403034, 0.02265179219836082, 0.0),
    fsal=True,
    controller_root=8,
)

METHODS: dict[str, Tableau] = {t.name: t for t in (DOPRI5, DOP853)}
"""Every method, by name; a method's position here is its number in the compiled kernel."""


def method_index(name: str) -> int:
    """The compiled kernel's number for the method ``name`` (a key of :data:`METHODS`)."""
    if name not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {name!r}")
    return list(METHODS).index(name)
