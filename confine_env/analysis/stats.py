"""Statistics of the success fractions that the evaluations and the region-of-attraction estimate report."""

from __future__ import annotations

import math

__all__ = ["wilson_interval"]


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% by default)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # the interval holds p exactly; rounding alone can put an end a last bit past it (10 of 10 gave
    # an upper end of 1 - 1e-16, 0 of 200 a lower end of 2e-18)
    return min(p, max(0.0, center - half)), max(p, min(1.0, center + half))
