"""``direct`` in the operator console (``lagless console direct``): its sites with a person
at the operator's (:class:`DirectConsoleSites`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lagless.clock import Scheduler
from lagless.console.person import PersonLoop
from lagless.console.sites import ReportTap
from lagless.devices import DeviceMapping, InputDevice, MappingParams
from lagless.link import SimulatedLink
from lagless.operators import device_preset
from lagless.safety import SafeRemoteSide, SafetyParams
from lagless.systems.direct.scenario import DirectConfig, DirectLocalHalf, DirectRemoteHalf, direct_plan

__all__ = ["DirectConsoleSites"]


class DirectConsoleSites:
    """Both sites of ``direct`` with a person's ``device`` at the operator's: the halves over
    the config's simulated link, the robot side behind the safety layer (as live), the person
    in the simulated operator's place; every tick recorded
    (:attr:`lagless.console.app.ConsoleRun.series`).

    clock: the wall clock the device is read with [s]
    """

    def __init__(
        self, config: DirectConfig, device: InputDevice, clock: Callable[[], float], seed: int = 0
    ) -> None:
        plan = direct_plan()
        streams = plan.streams(seed)
        forward, backward = plan.link_configs(config)
        link = SimulatedLink(forward, backward, streams.link)
        self.remote = DirectRemoteHalf(config, link.remote, *streams.remote)
        self.safe = SafeRemoteSide(self.remote.remote, SafetyParams())
        self.reports = ReportTap(link.local)
        self.local = DirectLocalHalf(config, self.reports)
        self.reach = device_preset(config.device).workspace
        self.wall_x = config.wall_distance
        mapping = DeviceMapping(MappingParams(limits=self.reach))
        self.person = PersonLoop(device, mapping, self.local.local, clock)
        self._rows: list[list[float]] = []

    def schedule(self, scheduler: Scheduler) -> None:
        """The person's tick, the robot site's, and the recorder, at 1 kHz."""
        self.person.add_to(scheduler)
        self.remote.schedule(scheduler, self.safe.control)
        scheduler.add("console_record", "haptics", self._record)

    def _record(self, tick: int, t: float) -> None:
        robot = self.reports.robot
        reported = robot.tolist() if robot is not None else [np.nan] * 3
        where = (self.remote.world.tool_position() - self.remote.world.home).tolist()
        last = self.person.last
        self._rows.append(
            [t, *last.position.tolist(), float(last.enabled), *reported, *where, float(self.safe.state)]
        )

    def force(self) -> np.ndarray:
        """The force displayed to the person now [N]."""
        return self.local.local.motor_force.copy()

    def reported(self) -> np.ndarray | None:
        """The robot as last reported to the operator's side [m]."""
        robot = self.reports.robot
        return None if robot is None else robot.copy()

    def series(self) -> dict[str, np.ndarray]:
        """What was recorded (:attr:`lagless.console.app.ConsoleRun.series`)."""
        table = np.array(self._rows, dtype=float).reshape(-1, 12)
        return {
            "time": table[:, 0],
            "command": table[:, 1:4],
            "enabled": table[:, 4],
            "reported": table[:, 5:8],
            "robot_position": table[:, 8:11],
            "safety_state": table[:, 11],
        }
