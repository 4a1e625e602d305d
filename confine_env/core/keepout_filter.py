"""A keep-out safety filter on the leaders' velocities (the scenario option ``keepout_filter``).

The Definition asks every leader to stay at least R from the target. The env measures that on
the chords of a step (:mod:`confine_env.core.rewards`): relative to the target, leader j moves from
``p = x_j - gamma`` along ``w = u dt - Delta``, with ``Delta`` the target's displacement over the
step, and its closest approach is ``min_s |p + s w|``, ``s in [0, 1]``.

With ``keepout_filter = m`` (> 0) each leader's velocity ``u`` (after residual mode and the
speed bound) is kept when that closest approach is at least ``rho = min((1 + m) R, |p|)``.
Otherwise the inward radial part of ``w`` (along ``p / |p|``) is cut, by a fraction found by
bisection, so that it is; where the speed bound does not bind, that is the least such cut. With
the whole inward part cut the leader moves tangentially to the target and the closest approach is
``|p| >= rho``. The cut velocity is clipped to the speed bound again, and where that clips it back
inward, it is pushed further outward along ``p / |p|``, towards the box corner on that side. So a
leader that starts a step outside the keep-out disk does not enter it, and one already inside the
margin band does not come closer, wherever some velocity within the speed bound allows that (the
target moves slower than the bound; in every preset by a factor of 30 or more). ``m`` must be
positive: at ``m = 0`` the filter would aim at exactly R, and rounding would put some approaches
1e-16 inside it.

Choose ``m`` below the clearance of the paper's leader. Its orbit radius is set so that its chords
come within ``R (1 + 1e-9)`` of the target, so ``m = 1e-10`` leaves the (phased) open loop
untouched, bit for bit, and still keeps every leader out (``tests/core/test_keepout_filter.py``).
A larger margin pushes an orbiting leader outward on every step (try 57 in the multi-leader
docs trained with ``m = 0.01`` and confined nothing).

This is a standard safety filter (a "shield" in safe RL, a one-step barrier condition in
control). It is part of the leader's controller, not of the Definition, and it is off by default.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from confine_env.core.rewards import closest_approach

__all__ = ["filter_keepout"]

_BISECTIONS = 40  # the fraction of the inward speed cut, to 1e-12 of its bracket
_DOUBLINGS = 60  # up to 2^60 times the inward speed: the box corner, outward, for any direction


@numba.njit(cache=True, nogil=True)
def _approach(px, py, ux, uy, dx, dy, dt, vmax):
    """Closest approach of a leader at ``p`` (relative to the target) moving at ``u``, clipped to
    the speed box ``[-vmax, vmax]^2``, while the target moves by ``d``."""
    ux = min(vmax, max(-vmax, ux))
    uy = min(vmax, max(-vmax, uy))
    return closest_approach(px, py, px + ux * dt - dx, py + uy * dt - dy)


@numba.njit(cache=True, nogil=True)
def filter_keepout(vel: np.ndarray, leader: np.ndarray, target: np.ndarray, target_next: np.ndarray, dt: float,
                   keepout: float, vmax: float) -> None:
    """Filter the velocities ``vel (2, M, B)`` in place, given the leaders ``(2, M, B)`` and the
    target ``(2, B)`` at the step's start, the target at its end ``(2, B)`` and the distance
    ``keepout = (1 + m) R`` each leader's closest approach must keep."""
    for b in range(vel.shape[2]):
        dx = target_next[0, b] - target[0, b]
        dy = target_next[1, b] - target[1, b]
        for j in range(vel.shape[1]):
            px = leader[0, j, b] - target[0, b]
            py = leader[1, j, b] - target[1, b]
            r = math.sqrt(px * px + py * py)  # as closest_approach measures it (hypot can differ by 1 ulp)
            if r == 0.0:
                continue  # no direction to keep out of
            rho = min(keepout, r)
            ux, uy = vel[0, j, b], vel[1, j, b]
            if _approach(px, py, ux, uy, dx, dy, dt, vmax) >= rho:
                continue
            ex, ey = px / r, py / r
            inward = -((ux * dt - dx) * ex + (uy * dt - dy) * ey) / dt  # > 0: the approach is inward
            if inward <= 0.0:
                continue  # the closest approach is |p| itself, short of rho only by rounding
            # remove the fraction f of the inward speed, the least that keeps rho; f > 1 pushes outward,
            # needed when the speed bound clips the cut velocity back inward (f = 1 alone does not do)
            lo, hi = 0.0, 1.0  # if no velocity in the box keeps rho (a target faster than the bound), the last
            for _ in range(_DOUBLINGS):  # doubling, the box corner outward, is what is left
                if _approach(px, py, ux + hi * inward * ex, uy + hi * inward * ey, dx, dy, dt, vmax) >= rho:
                    break
                lo, hi = hi, 2.0 * hi
            for _ in range(_BISECTIONS):
                mid = 0.5 * (lo + hi)
                if _approach(px, py, ux + mid * inward * ex, uy + mid * inward * ey, dx, dy, dt, vmax) >= rho:
                    hi = mid
                else:
                    lo = mid
            vel[0, j, b] = min(vmax, max(-vmax, ux + hi * inward * ex))
            vel[1, j, b] = min(vmax, max(-vmax, uy + hi * inward * ey))
