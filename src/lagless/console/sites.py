"""What a scenario's console runs: its two sites with a person at the operator's, as the
page needs them (:class:`ConsoleSites`), and the operator side's endpoint that notes the
robot's reports (:class:`ReportTap`)."""

from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

from lagless.clock import Scheduler
from lagless.console.person import PersonLoop
from lagless.link import ChannelStats, Endpoint
from lagless.messages import Message, NewestOnly, Packet, RobotState

__all__ = ["ConsoleSites", "ReportTap"]

FloatArray = npt.NDArray[np.float64]


class ConsoleSites(Protocol):
    """A scenario's sites in a console.

    person: the person's tick at the operator's side
    wall_x, reach: the page's scene: the wall face's x and the handle's limits [m]
    """

    person: PersonLoop
    wall_x: float
    reach: tuple[float, float, float]

    def schedule(self, scheduler: Scheduler) -> None:
        """Both sites' components and the recorder."""
        ...

    def force(self) -> FloatArray:
        """The force displayed to the person now [N]."""
        ...

    def reported(self) -> FloatArray | None:
        """The robot as last reported to the operator's side [m] (None before the first)."""
        ...

    def series(self) -> dict[str, np.ndarray]:
        """What was recorded (:attr:`lagless.console.app.ConsoleRun.series`)."""
        ...


class ReportTap:
    """The operator side's endpoint, noting the newest robot state it receives.

    inner: the endpoint it passes everything to
    """

    def __init__(self, inner: Endpoint) -> None:
        self.inner = inner
        self.robot: FloatArray | None = None
        self._states = NewestOnly(RobotState)

    def send(self, message: Message, t: float) -> int:
        return self.inner.send(message, t)

    def receive(self, t: float) -> list[Packet]:
        packets = self.inner.receive(t)
        for packet in packets:
            state = self._states.take(packet)
            if state is not None:
                self.robot = np.array(state.position, dtype=float)
        return packets

    @property
    def stats_out(self) -> ChannelStats:
        return self.inner.stats_out

    @property
    def stats_in(self) -> ChannelStats:
        return self.inner.stats_in
