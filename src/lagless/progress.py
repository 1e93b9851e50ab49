"""A progress bar for long runs: it appears only once a run has taken a few seconds."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from lagless.scenarios.base import ProgressFn

__all__ = ["progress_bar"]

_REFRESH_S = 0.1  # the bar is redrawn at most this often [s]


@contextmanager
def progress_bar(description: str, *, enabled: bool = True, after_s: float = 2.0) -> Iterator[ProgressFn]:
    """A callback taking the fraction done; it shows a bar on stderr after ``after_s`` [s]."""
    start = time.perf_counter()
    bar: Progress | None = None
    task = None
    shown_at = -math.inf  # when the bar was last drawn [perf_counter s]

    def update(fraction: float) -> None:
        nonlocal bar, task, shown_at
        if not enabled:
            return
        if bar is None:
            if time.perf_counter() - start < after_s:
                return
            bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.percentage:>3.0f}%"),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
                auto_refresh=False,  # no refresh thread: a split run forks, and forks best without threads
            )
            bar.start()
            task = bar.add_task(description, total=1.0)
        assert task is not None
        now = time.perf_counter()
        bar.update(task, completed=fraction, refresh=now - shown_at >= _REFRESH_S or fraction >= 1.0)
        if now - shown_at >= _REFRESH_S:
            shown_at = now

    try:
        yield update
    finally:
        if bar is not None:
            bar.stop()
