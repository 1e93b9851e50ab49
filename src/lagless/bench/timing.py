"""The timing helpers the benchmark's rows share: sample costs, and their percentiles.

Every sample is one call timed with :func:`time.perf_counter_ns`, in seconds; a row reports
the median and the 99th percentile of its samples in microseconds.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from lagless.results import RunResult

__all__ = ["percentiles", "real_time_factor", "time_calls", "time_each"]


def percentiles(samples_s: np.ndarray) -> dict[str, float]:
    """The median and 99th percentile of ``samples_s`` [s], as ``p50_us`` and ``p99_us`` [µs]."""
    return {
        "p50_us": float(np.percentile(samples_s, 50) * 1e6),
        "p99_us": float(np.percentile(samples_s, 99) * 1e6),
    }


def time_calls(fn: Any, n: int) -> np.ndarray:
    """The cost of each of ``n`` calls ``fn()`` [s]."""
    samples = np.empty(n)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        fn()
        samples[i] = clock() - t0
    return samples * 1e-9


def time_each(fn: Callable[..., object], args: Sequence[tuple[Any, ...]]) -> np.ndarray:
    """The cost of ``fn(*a)`` for each ``a`` of ``args`` [s]."""
    samples = np.empty(len(args))
    clock = time.perf_counter_ns
    for i, a in enumerate(args):
        t0 = clock()
        fn(*a)
        samples[i] = clock() - t0
    return samples * 1e-9


def real_time_factor(result: RunResult) -> float:
    """A run's ``real_time_factor`` metric; 0 where it is missing or not a number."""
    value = result.metrics["real_time_factor"]
    return float(value) if isinstance(value, int | float) else 0.0
