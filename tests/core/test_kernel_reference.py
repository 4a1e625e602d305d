"""The regression guard of the integrator: today's Dormand-Prince 5(4) at today's settings gives,
bit for bit, the trajectories it gave when ``tests/data/dopri5_reference.npz`` was written.

Both of the kernel's arithmetic paths are covered (the register path: uncoupled followers, one
leader, integer alpha; the stage-major path: consensus coupling, several leaders, half-integer
alpha), with ordinary motion and close passes in one batch, serial and threaded: arithmetic that
IEEE 754 rounds the same way on every processor. The file
is written by ``python tests/core/test_kernel_reference.py`` (only when a change of the method's
results is intended; say so in the changelog).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from kernel_batches import mixed_batch

from confine_env.core import kernels
from confine_env.core.params import Physics

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "dopri5_reference.npz"
# (name, physics, followers, leaders, lanes): each path of the kernel, and each power mode
CASES = [
    ("register", Physics(alpha=10.0), 3, 1, 150),
    ("stage_major_coupled", Physics(alpha=10.0, graph="ring", consensus_position_gain=0.5,
                                    consensus_velocity_gain=0.3), 3, 1, 70),
    ("stage_major_two_leaders", Physics(alpha=10.0), 2, 2, 70),
    ("half_integer_alpha", Physics(alpha=4.5), 3, 1, 70),
]
# Not here: a general alpha, whose power is libm's pow, which may round differently on another
# processor (the stage-major arithmetic around it is the cases above).
INTERVALS = 6


def trajectories(threads: int = 1) -> dict[str, np.ndarray]:
    """Each case's follower states, suggested substeps and substep counts after every interval."""
    out = {}
    for seed, (name, physics, n, m, b) in enumerate(CASES):
        fol, lead, vel = mixed_batch(b, n, seed, m)
        args = kernels.kernel_args(physics, n, 1e-10, 1e-10)
        h = np.full(b, 0.02)
        states, steps, counts = [], [], []
        for _ in range(INTERVALS):
            status, substeps = kernels.integrate_interval(fol, lead, vel, 0.02, h, args, threads=threads)
            assert (status == kernels.STATUS_OK).all()
            lead = np.ascontiguousarray(lead + 0.02 * vel)
            states.append(fol.copy())
            steps.append(h.copy())
            counts.append(substeps.copy())
        out[f"{name}/fol"], out[f"{name}/h"], out[f"{name}/substeps"] = map(np.stack, (states, steps, counts))
    return out


@pytest.mark.parametrize("threads", [1, 2])
def test_dopri5_is_bit_identical_to_its_stored_trajectories(threads):
    stored = np.load(REFERENCE)
    got = trajectories(threads)
    assert sorted(got) == sorted(stored.files)
    for key, value in got.items():
        np.testing.assert_array_equal(value, stored[key], err_msg=key)
    assert stored["register/substeps"].max() > 5 * np.median(stored["register/substeps"])  # real close passes


if __name__ == "__main__":
    if "--write" not in sys.argv:
        raise SystemExit(f"python {sys.argv[0]} --write  rewrites {REFERENCE}")
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **trajectories())
    print(f"wrote {REFERENCE}")
