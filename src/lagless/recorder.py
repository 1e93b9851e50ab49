"""Time-series storage for a run, filled one sample per call."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["Recorder"]


class Recorder:
    """Samples named probes into preallocated arrays.

    n: the most samples the run will take
    probes: name → a function returning the value now (a number or a fixed-size array)
    """

    def __init__(self, n: int, probes: dict[str, Callable[[], Any]]) -> None:
        self.n = n
        self._time: list[float] = []
        self._probes = list(probes.values())
        self._names = list(probes)
        # One row per sample, as plain lists: appending a list is cheaper per tick than
        # writing into a NumPy array, and the rows become arrays once, at the end.
        self._rows: list[list[Any]] = []

    def sample(self, t: float) -> None:
        """Store every probe's value at time ``t`` [s] (ignored once full)."""
        if len(self._time) >= self.n:
            return
        self._time.append(t)
        self._rows.append([_plain(probe()) for probe in self._probes])

    def result(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The time stamps and series taken so far, one array per probe."""
        columns = list(zip(*self._rows, strict=True)) if self._rows else [() for _ in self._names]
        series = {
            name: np.array(column, dtype=float) for name, column in zip(self._names, columns, strict=True)
        }
        return np.array(self._time, dtype=float), series


def _plain(value: Any) -> Any:
    """A probe's value as a float or a list of floats (an array is copied)."""
    return value.tolist() if isinstance(value, np.ndarray) else value
