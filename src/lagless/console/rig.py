"""A scenario's two halves with a person at the operator's side: what a console runs.

:class:`ConsoleRig` builds any scenario's halves from its plan (:class:`~lagless.run.Plan`),
over the config's simulated link, as a live run has them:

* the robot site's half behind the safety layer (the watchdog, the deadman, the hard
  limits: :func:`~lagless.live.remote_process.guard`);
* the operator's half with the person's device in the simulated operator's place
  (:class:`~lagless.console.person.PersonLoop`, seated where the half's ``hands`` were), with
  a heartbeat at 20 Hz, every reading of the device kept in an
  :class:`~lagless.console.input_log.InputLog`.

Both halves record their series, as in a simulated run; :meth:`ConsoleRig.result` makes the
run's result (metrics, series, figures) from them, as :func:`~lagless.run.run_plan` does.
The halves are built as for a simulated run (``live`` false: perception in the robot
site's ticks), so that the same input log gives the same run (``lagless replay``), bit for
bit. Simplifications: a plan's extra metrics (a second run, for a comparison) are left out;
the simulated link is not watched for loss (the robot site sends no heartbeat and the
operator's side does not fade a held force, as a live run's does).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from lagless.clock import RunTiming, Scheduler
from lagless.console.input_log import InputLog
from lagless.console.person import seat_person
from lagless.console.report_tap import ReportTap
from lagless.devices import InputDevice
from lagless.link import ChannelStats, SimulatedLink
from lagless.live.local_process import HEARTBEAT_RATE
from lagless.live.remote_process import guard, safety_metrics
from lagless.messages import Heartbeat
from lagless.metrics import link_metrics, timing_metrics
from lagless.recorder import Recorder
from lagless.results import MetricValue, RunResult
from lagless.run import EVERY_TICK, LocalHalf, Plan, RemoteHalf, record_site
from lagless.safety import SafetyParams
from lagless.scenarios import get_scenario

__all__ = ["ConsoleRig"]


class _Guarded:
    """The robot site's half and what its safety layer did, recorded as one row."""

    def __init__(self, rig: ConsoleRig) -> None:
        self.rig = rig
        self.layout = {**rig.remote.layout, "safety_state": 1, "drive_force": 3}

    def row(self) -> list[float]:
        safe = self.rig.safe
        return [*self.rig.remote.row(), float(safe.state), *safe.force]


class _Seen:
    """What the person did and saw of the robot, recorded every tick."""

    layout: ClassVar[dict[str, int]] = {"command": 3, "enabled": 1, "reported": 3, "input_time": 1}

    def __init__(self, rig: ConsoleRig) -> None:
        self.rig = rig

    def row(self) -> list[float]:
        last, robot = self.rig.person.last, self.rig.reports.robot
        reported = robot.tolist() if robot is not None else [np.nan] * 3
        return [*last.position.tolist(), float(last.enabled), *reported, self.rig.person.read_at]


class ConsoleRig:
    """``scenario``'s halves with ``device`` at the operator's side (module notes).

    config: the scenario's config
    clock: the wall clock the device is read with [s]
    seed: every random draw of the halves and the link follows from it
    safety: the robot site's safety layer (default: :class:`~lagless.safety.SafetyParams`)
    """

    def __init__(
        self,
        scenario: str,
        config: Any,
        device: InputDevice,
        clock: Callable[[], float],
        seed: int = 0,
        safety: SafetyParams | None = None,
    ) -> None:
        self.scenario, self.config, self.seed = scenario, config, seed
        self.plan: Plan = get_scenario(scenario).plan()
        streams = self.plan.streams(seed)
        self.link = SimulatedLink(*self.plan.link_configs(config), streams.link)
        self.reports = ReportTap(self.link.local)
        self.remote: RemoteHalf = self.plan.build_remote(config, self.link.remote, streams.remote, False)
        self.local: LocalHalf = self.plan.build_local(config, self.reports, streams.local, False)
        self.safe = guard(self.plan, config, self.remote, SafetyParams() if safety is None else safety)
        self.inputs = InputLog()
        self.person = seat_person(self.local, device, clock, self.inputs)
        self.reach = self.person.mapping.params.limits  # the device's workspace
        self.duration = self.plan.duration(config)
        self._recorders: tuple[Recorder, Recorder, Recorder] | None = None

    def schedule(self, scheduler: Scheduler) -> None:
        """Add both halves, their heartbeats and their recorders to ``scheduler`` (in the run
        loop's order: the operator's site first)."""
        reports = self.reports

        def beat(tick: int, t: float) -> None:
            reports.send(Heartbeat(), t)

        self.local.schedule(scheduler)
        scheduler.add("heartbeat", HEARTBEAT_RATE, beat)
        local = record_site(scheduler, "local_recorder", self.local, self.duration, self.plan.record)
        self.remote.schedule(scheduler, self.safe.control)
        remote = record_site(scheduler, "remote_recorder", _Guarded(self), self.duration, self.plan.record)
        console = record_site(scheduler, "console_recorder", _Seen(self), self.duration, EVERY_TICK)
        self._recorders = (local, remote, console)

    def console_series(self) -> dict[str, np.ndarray]:
        """Every tick's ``time`` [s], ``command`` [m] and ``enabled`` (the person's, in device
        coordinates), ``reported`` (the robot as last reported to the operator's side,
        NaN before the first report or where the scenario reports none) [m] and
        ``input_time`` (the wall-clock instant the device was read at [s]: not repeated by a
        replay)."""
        if self._recorders is None:
            raise RuntimeError("the rig was never scheduled")
        t, series = self._recorders[2].result()
        return {"time": t, **series}

    def over(self, t: float) -> bool:
        """Whether the scenario says its run is over at ``t`` [s] (a caught pod, say)."""
        return self.remote.over(t)

    def force(self) -> np.ndarray:
        """The force displayed to the person now [N]."""
        return np.asarray(self.local.local.motor_force, dtype=float).copy()

    def link_stats(self) -> tuple[ChannelStats, ChannelStats]:
        """(forward, backward): the simulated link's two directions."""
        return self.link.forward.stats, self.link.backward.stats

    def close(self) -> None:
        """Stop both halves' workers, if any."""
        self.remote.close()
        self.local.close()

    def result(self, timing: RunTiming) -> RunResult:
        """The run's result, once it ran (``timing``: its scheduler's): the halves' series
        and metrics, the safety layer's, the link's and the run's timing."""
        if self._recorders is None:
            raise RuntimeError("the rig was never scheduled")
        plan, config = self.plan, self.config
        local_recorder, remote_recorder, _ = self._recorders
        t, series = local_recorder.result()
        self.local.finish(series)
        remote_series = remote_recorder.result()[1]
        self.remote.finish(remote_series)
        series.update(remote_series)
        metrics: dict[str, MetricValue] = {
            **plan.local_metrics(config, series),
            **plan.remote_metrics(config, series),
            **safety_metrics(self.safe, series),
            **plan.joint_metrics(config, series),
            **link_metrics(self.link.forward.stats, self.link.backward.stats, timing.sim_time_s),
            **timing_metrics(timing.sim_time_s, timing.wall_time_s),
        }
        result = plan.result(config, self.seed, t, series, metrics)
        result.units.update({"safety_state": "-", "drive_force": "N"})
        result.timing = timing
        return result
