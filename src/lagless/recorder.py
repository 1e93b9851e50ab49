"""Time-series capture for a run: one flat row of numbers per sample."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["Recorder"]


class Recorder:
    """Samples a row function into named series.

    n: the most samples the run will take
    layout: series name → its width (1 gives a 1-D series, k > 1 an (N, k) series), in the
        order the row lists them
    row: returns the current values as one flat list of floats, ``sum(layout.values())`` long

    One call and one list append per sample keeps the per-tick cost low; the rows become
    arrays once, in :meth:`result`.
    """

    def __init__(self, n: int, layout: dict[str, int], row: Callable[[], list[float]]) -> None:
        if any(width < 1 for width in layout.values()):
            raise ValueError(f"every series needs a width >= 1, got {layout}")
        self.n = n
        self.layout = dict(layout)
        self._row = row
        self._time: list[float] = []
        self._rows: list[list[float]] = []

    def sample(self, t: float) -> None:
        """Store the row at time ``t`` [s] (ignored once ``n`` samples are stored)."""
        if len(self._time) < self.n:
            self._time.append(t)
            self._rows.append(self._row())

    def result(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The time stamps [s] and the series taken so far."""
        width = sum(self.layout.values())
        table = np.array(self._rows, dtype=float).reshape(len(self._rows), width)
        series: dict[str, np.ndarray] = {}
        start = 0
        for name, w in self.layout.items():
            block = table[:, start : start + w]
            series[name] = block[:, 0].copy() if w == 1 else block.copy()
            start += w
        return np.array(self._time, dtype=float), series
