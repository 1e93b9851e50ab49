"""The operator side's endpoint in a console: it notes the robot's newest report for the
page (:class:`ReportTap`)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from lagless.link import ChannelStats, Endpoint
from lagless.messages import Message, NewestOnly, Packet, RobotState

__all__ = ["ReportTap"]

FloatArray = npt.NDArray[np.float64]


class ReportTap:
    """The operator side's endpoint, noting the newest robot state it receives.

    inner: the endpoint it passes everything to
    """

    def __init__(self, inner: Endpoint) -> None:
        self.inner = inner
        self.robot: FloatArray | None = None  # the reported tool position [m]
        self.robot_force: FloatArray | None = None  # the reported contact force [N]
        self.reports = 0  # robot states received
        self._states = NewestOnly(RobotState)

    def send(self, message: Message, t: float) -> int:
        return self.inner.send(message, t)

    def receive(self, t: float) -> list[Packet]:
        packets = self.inner.receive(t)
        for packet in packets:
            state = self._states.take(packet)
            if state is not None:
                self.robot = np.array(state.position, dtype=float)
                self.robot_force = np.array(state.force, dtype=float)
                self.reports += 1
        return packets

    @property
    def stats_out(self) -> ChannelStats:
        return self.inner.stats_out

    @property
    def stats_in(self) -> ChannelStats:
        return self.inner.stats_in
