"""A progress bar for long runs: it appears only once a run has taken a few seconds."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from lagless.scenarios.base import ProgressFn

__all__ = ["progress_bar"]


@contextmanager
def progress_bar(description: str, *, enabled: bool = True, after_s: float = 2.0) -> Iterator[ProgressFn]:
    """A callback taking the fraction done; it shows a bar on stderr after ``after_s`` [s]."""
    start = time.perf_counter()
    bar: Progress | None = None
    task = None

    def update(fraction: float) -> None:
        nonlocal bar, task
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
            )
            bar.start()
            task = bar.add_task(description, total=1.0)
        assert task is not None
        bar.update(task, completed=fraction)

    try:
        yield update
    finally:
        if bar is not None:
            bar.stop()
