"""What ``lagless reproduce`` runs of a paper: the shape of a reproduction.

Each system's ``reproduce`` module reruns its paper's experiments, writes their figures and
a ``summary.md`` of the paper's numbers or claims beside the runs'; :data:`PAPERS
<lagless.scenarios.papers.PAPERS>` lists them by the name the command line uses.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import NamedTuple

from lagless.scenarios.base import ProgressFn

__all__ = ["PaperReproduction", "ProgressFactory"]

ProgressFactory = Callable[[str], AbstractContextManager[ProgressFn | None]]
"""Given a run's description, a context manager yielding its progress callback (or None);
:func:`lagless.progress.progress_bar` is one."""


class PaperReproduction(NamedTuple):
    """A paper that ``lagless reproduce`` knows: how to run it (``run(out, seed=...,
    on_progress_factory=...)``, returning the summary's path), and the figures it writes."""

    run: Callable[..., Path]
    figures: tuple[str, ...]
