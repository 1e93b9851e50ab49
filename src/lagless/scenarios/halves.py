"""A scenario as its two halves: the robot site (world and remote side) and the operator's
site (operator, device and local side), which share nothing but a link's packets.

A scenario that declares its halves runs in simulation by :func:`run_halves`, over a
:class:`~lagless.link.SimulatedLink`, and live as two processes by :mod:`lagless.live`
(each process builds one half), with the same half code.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from lagless.clock import Rate, RunTiming, Scheduler, StepFn, ticks_for
from lagless.recorder import Recorder
from lagless.safety import CartesianSide
from lagless.scenarios.base import ProgressFn

__all__ = ["Extra", "LocalHalf", "RemoteHalf", "Series", "run_halves", "schedule_robot_site"]

Series = dict[str, np.ndarray]


class RemoteHalf(Protocol):
    """The robot site of a scenario: its world and remote side."""

    @property
    def layout(self) -> dict[str, int]:
        """The recorded series and their widths, in the order of :meth:`row`."""
        ...

    @property
    def remote(self) -> CartesianSide:
        """The remote side, for the safety layer to wrap."""
        ...

    def schedule(self, scheduler: Scheduler, control: StepFn | None = None) -> None:
        """Add the half's components, with ``control`` as the control step."""
        ...

    def row(self) -> list[float]: ...

    def finish(self, series: Series) -> None:
        """Convert the recorded series in place, once the run ended."""
        ...

    def close(self) -> None:
        """Stop the half's workers, if any, once the run ended."""
        ...


class LocalHalf(Protocol):
    """The operator's site of a scenario: the operator, the device and the local side."""

    @property
    def layout(self) -> dict[str, int]: ...

    def schedule(self, scheduler: Scheduler) -> None: ...

    def row(self) -> list[float]: ...

    def finish(self, series: Series) -> None: ...

    def close(self) -> None: ...


class _Stepped(Protocol):
    def step(self) -> None: ...


class _Side(Protocol):
    def control(self, tick: int, t: float) -> None: ...

    def sense(self, tick: int, t: float) -> None: ...


Extra = tuple[str, Rate | str, StepFn]
"""A component added to the robot site's schedule: its name, its rate and its step."""


def schedule_robot_site(
    scheduler: Scheduler,
    remote: _Side,
    world: _Stepped,
    control: StepFn | None = None,
    *,
    before_physics: Sequence[Extra] = (),
    after_physics: Sequence[Extra] = (),
) -> None:
    """Add the robot site's tick to ``scheduler``, in this order: "remote_control"
    (``control``, default the remote side's own), the ``before_physics`` components, "world"
    (one physics step), the ``after_physics`` components, "remote_sense"; the three named
    ones at the robot control rate. Every scenario's robot site runs this schedule."""
    scheduler.add("remote_control", "robot_control", remote.control if control is None else control)
    for name, rate, step in before_physics:
        scheduler.add(name, rate, step)
    scheduler.add("world", "robot_control", lambda tick, t: world.step())
    for name, rate, step in after_physics:
        scheduler.add(name, rate, step)
    scheduler.add("remote_sense", "robot_control", remote.sense)


def run_halves(
    local: LocalHalf,
    remote: RemoteHalf,
    duration: float,
    on_progress: ProgressFn | None = None,
    profile: bool = False,
) -> tuple[RunTiming, np.ndarray, Series]:
    """Run both halves for ``duration`` [s] in one scheduler, the local half's components
    first in each tick, recording both halves' rows every tick; close both at the end.
    Returns the timing, the sample times [s] and the recorded series (not yet finished)."""
    n = ticks_for(duration)
    recorder = Recorder(n, {**local.layout, **remote.layout}, lambda: local.row() + remote.row())
    scheduler = Scheduler()
    local.schedule(scheduler)
    remote.schedule(scheduler)
    scheduler.add("recorder", "haptics", lambda tick, t: recorder.sample(t))
    report = None if on_progress is None else (lambda done: on_progress(done / max(n, 1)))
    try:
        timing = scheduler.run(n, on_progress=report, profile=profile)
    finally:
        remote.close()
        local.close()
    t, series = recorder.result()
    return timing, t, series
