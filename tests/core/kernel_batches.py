"""Batches for the kernel's tests: ordinary motion with a fifth of the lanes in head-on close passes
(many more substeps). ``tests/data/dopri5_reference.npz`` was made from these: keep them as they are."""

from __future__ import annotations

import numpy as np


def mixed_batch(B: int, N: int, seed: int, M: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Followers ``(4, N, B)``, leader positions and velocities ``(2, M, B)``, C-contiguous."""
    rng = np.random.default_rng(seed)
    fol = rng.uniform(-0.4, 0.4, (4, N, B))
    lead = rng.uniform(0.8, 1.2, (2, M, B))
    vel = rng.uniform(-3, 3, (2, M, B))
    close = rng.random(B) < 0.2
    fol[0, :, close], fol[1, :, close] = 0.2, rng.uniform(-0.2, 0.2, (int(close.sum()), N))
    fol[2, :, close], fol[3, :, close] = -15.0, 0.0
    lead[0, :, close], lead[1, :, close], vel[0, :, close], vel[1, :, close] = -1.1, 0.0, 15.0, 0.0
    return np.ascontiguousarray(fol), np.ascontiguousarray(lead), np.ascontiguousarray(vel)
