"""The intervals a sweep's report draws: 95 % intervals of a mean over seeds and of a rate."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from scipy import stats

__all__ = ["Interval", "mean_interval", "wilson_interval"]

Z_95 = 1.959963984540054
"""The standard normal's 97.5 % quantile: a two-sided 95 % interval."""


class Interval(NamedTuple):
    """An estimate and its interval, ``low`` <= ``value`` <= ``high`` (NaN where undefined)."""

    value: float
    low: float
    high: float


def mean_interval(values: Sequence[float], confidence: float = 0.95) -> Interval:
    """The mean of ``values`` and Student's t interval of it (Student 1908):
    mean ± t_{(1+c)/2, n-1} · s / √n, with s the sample standard deviation (n - 1 in its
    denominator). One value has no interval (NaN bounds); no value, a NaN mean."""
    n = len(values)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan)
    mean = math.fsum(values) / n
    if n == 1:
        return Interval(mean, math.nan, math.nan)
    s = math.sqrt(math.fsum((v - mean) ** 2 for v in values) / (n - 1))
    half = float(stats.t.ppf((1 + confidence) / 2, n - 1)) * s / math.sqrt(n)
    return Interval(mean, mean - half, mean + half)


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> Interval:
    """The rate ``successes / trials`` and its Wilson score interval (Wilson 1927):
    (p̂ + z²/2n ± z √(p̂(1 - p̂)/n + z²/4n²)) / (1 + z²/n); within [0, 1] and about p̂ even
    at 0 or n successes. No trials: NaN."""
    if trials <= 0:
        return Interval(math.nan, math.nan, math.nan)
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must be in 0..{trials}, got {successes}")
    n, p = trials, successes / trials
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    scale = 1 + z * z / n
    # at 0 or n successes a bound equals p̂ but for rounding: kept on p̂'s side
    return Interval(p, min(p, max(0.0, (centre - half) / scale)), max(p, min(1.0, (centre + half) / scale)))
