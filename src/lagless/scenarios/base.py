"""What a scenario is: a named experiment with declared parameters that returns a result."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

from lagless.results import RunResult

if TYPE_CHECKING:
    from lagless.run import Plan

__all__ = ["NONDETERMINISTIC_METRICS", "STANDARD_METRICS", "ProgressFn", "Scenario"]

ProgressFn = Callable[[float], None]
"""Called during a run with the fraction done, in [0, 1]."""

NONDETERMINISTIC_METRICS = frozenset({"real_time_factor", "wall_time_s"})
"""Metrics that measure the machine, not the run: the only ones a seed does not fix."""

STANDARD_METRICS = (
    "stable",
    "max_operator_force_N",
    "packet_rate_forward_hz",
    "packet_rate_backward_hz",
    "bitrate_forward_bps",
    "bitrate_backward_bps",
    "real_time_factor",
)
"""Metrics that every scenario reports (documented in the README)."""


class Scenario(Protocol):
    """A registered experiment.

    name: the name used on the command line
    description: one line for ``lagless list``
    """

    name: str
    description: str

    def default_config(self) -> Any:
        """The scenario's parameters at their defaults (a frozen dataclass)."""
        ...

    def plan(self) -> Plan:
        """The scenario as a plan of two halves (:mod:`lagless.run`): what its simulated run
        composes and what ``lagless serve`` builds one half of."""
        ...

    def run(
        self, config: Any, *, seed: int = 0, on_progress: ProgressFn | None = None, profile: bool = False
    ) -> RunResult:
        """Run once with ``config``; every random draw follows from ``seed``.

        profile: time every component call (kept in ``RunResult.timing``).
        """
        ...
