"""Progress bars for long runs (a fraction done) and for sweeps (tasks done of a total): each
appears only once it has taken a few seconds."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from lagless.scenarios.base import ProgressFn

__all__ = ["progress_bar", "task_counter"]

_REFRESH_S = 0.1  # the bar is redrawn at most this often [s]


@contextmanager
def progress_bar(description: str, *, enabled: bool = True, after_s: float = 2.0) -> Iterator[ProgressFn]:
    """A callback taking the fraction done; it shows a bar on stderr after ``after_s`` [s]."""
    with _bar(description, 1.0, "{task.percentage:>3.0f}%", enabled=enabled, after_s=after_s) as update:
        yield update


@contextmanager
def task_counter(
    description: str, total: int, *, enabled: bool = True, after_s: float = 2.0
) -> Iterator[Callable[[int], None]]:
    """A callback taking the number of tasks done of ``total``; it shows a bar with the counts
    on stderr after ``after_s`` [s]."""
    with _bar(
        description, float(total), "{task.completed:.0f}/{task.total:.0f}", enabled=enabled, after_s=after_s
    ) as update:
        yield lambda done: update(float(done))


@contextmanager
def _bar(
    description: str, total: float, count: str, *, enabled: bool, after_s: float
) -> Iterator[ProgressFn]:
    """A callback taking the amount done of ``total``, the bar's count column ``count``."""
    start = time.perf_counter()
    bar: Progress | None = None
    task = None
    shown_at = -math.inf  # when the bar was last drawn [perf_counter s]

    def update(done: float) -> None:
        nonlocal bar, task, shown_at
        if not enabled:
            return
        if bar is None:
            if time.perf_counter() - start < after_s:
                return
            bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn(count),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
                auto_refresh=False,  # no refresh thread: a split run forks, and forks best without threads
            )
            bar.start()
            task = bar.add_task(description, total=total)
        assert task is not None
        now = time.perf_counter()
        bar.update(task, completed=done, refresh=now - shown_at >= _REFRESH_S or done >= total)
        if now - shown_at >= _REFRESH_S:
            shown_at = now

    try:
        yield update
    finally:
        if bar is not None:
            bar.stop()
