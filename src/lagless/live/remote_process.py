"""The remote side of a live run: the world and the robot site, at wall-clock pace.

Run it on the robot's machine (here the simulated world stands in for the robot)::

    lagless serve remote direct --listen tcp/0.0.0.0:7447 --key-file psk.key

and the local side (:mod:`lagless.live.local_process`) on the operator's machine with
``--connect tcp/ROBOT-HOST:7447`` and the same key file and settings. The remote half is
built by the scenario's own function (for ``direct``,
:class:`~lagless.systems.direct.scenario.DirectRemoteHalf`, as in a simulated run) and its control
step is wrapped in the safety layer (:class:`~lagless.safety.SafeRemoteSide`: the command
watchdog, which holds the robot softly when commands and heartbeats stop for 0.25 s, the
operator's deadman switch, and hard limits on speed, acceleration, workspace and force). A
model-mediated side keeps its own control step, fed with the safe target
(:class:`~lagless.safety.SafeCommandedSide`; ``xu_exploration``). The remote side sends a
:class:`~lagless.messages.Heartbeat` every 50 ms too, so that the local side can tell a silent
link from a remote side with nothing to send.

Besides the scenario's series the remote side records ``safety_state`` (0 active,
1 holding, 2 re-synchronising) and ``drive_force`` [N], the force sent to the drives.
"""

from __future__ import annotations

from typing import cast

import numpy as np

from lagless.clock import TICK, Scheduler
from lagless.link import ChannelStats
from lagless.live.local_process import HEARTBEAT_RATE
from lagless.live.loop_link import LoopEndpoint
from lagless.live.options import ServeOptions
from lagless.live.registry import Plan, RemoteHalf
from lagless.messages import Heartbeat
from lagless.results import MetricValue
from lagless.safety import CommandedSide, SafeCommandedSide, SafeRemoteSide, SafetyParams, SafetyState

__all__ = ["RemoteLoop", "guard", "safety_metrics", "serve_remote"]


def guard(entry: Plan, config: object, half: RemoteHalf, safety: SafetyParams) -> SafeRemoteSide:
    """``half``'s remote side behind the safety layer: its own control step kept
    (:class:`~lagless.safety.SafeCommandedSide`) where the plan says it has one with
    ``config``, else replaced (:class:`~lagless.safety.SafeRemoteSide`)."""
    control = entry.side_control(config)
    if control.own:
        side = cast(CommandedSide, half.remote)
        return SafeCommandedSide(side, safety, drive_messages=control.drive_messages)
    return SafeRemoteSide(half.remote, safety)


def safety_metrics(safe: SafeRemoteSide, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """The safety layer's counts, and from the series ``safety_state`` and ``drive_force``
    the time held [s] and the largest drive force [N]."""
    wd = safe.watchdog
    state = series["safety_state"]
    drive = np.linalg.norm(series["drive_force"], axis=1)
    return {
        "holding_time_s": float(np.count_nonzero(state == SafetyState.HOLDING) * TICK),
        "watchdog_timeouts": wd.timeouts,
        "watchdog_resyncs": wd.resyncs,
        "deadman_releases": wd.releases,
        "rejected_commands": wd.rejected,
        "stale_commands": safe.stale_commands,
        "heartbeats_received": safe.heartbeats,
        "max_drive_force_N": float(np.max(drive, initial=0.0)),
    }


class RemoteLoop:
    """The remote half of a scenario with the safety layer, ready to be scheduled.

    entry: the scenario's plan
    config: the scenario's config
    endpoint: the remote side's loop endpoint
    rngs: the remote half's generators (:attr:`~lagless.run.Streams.remote`)
    safety: the safety layer's parameters
    off_loop: the half's slow work (perception) off the control loop, in processes of its own
        (the plan's ``build_remote`` is told ``live``); false: in the loop's ticks, as in the
        simulated run (the baseline of ``lagless bench --live``)
    """

    side = "remote"

    def __init__(
        self,
        entry: Plan,
        config: object,
        endpoint: LoopEndpoint,
        rngs: tuple[np.random.Generator, ...],
        safety: SafetyParams,
        *,
        off_loop: bool = True,
    ) -> None:
        self.entry = entry
        self.config = config
        self.endpoint = endpoint
        self.half: RemoteHalf = entry.build_remote(config, endpoint, rngs, off_loop)
        self.safe = guard(entry, config, self.half, safety)
        self.layout = {**self.half.layout, "safety_state": 1, "drive_force": 3, "last_heard": 1}
        self.units = {"safety_state": "-", "drive_force": "N", "last_heard": "s"}  # of the series added here
        self.heartbeats = 0

    def _beat(self, tick: int, t: float) -> None:
        self.endpoint.send(Heartbeat(), t)
        self.heartbeats += 1

    def schedule(self, scheduler: Scheduler) -> None:
        """Add the remote half's components, with the safe control step, and the
        "remote_heartbeat" (20 Hz), which tells the local side that the link is up however rarely
        the remote side has something to send (a model-mediated side sends updates only)."""
        self.half.schedule(scheduler, self.safe.control)
        scheduler.add("remote_heartbeat", HEARTBEAT_RATE, self._beat)

    def row(self) -> list[float]:
        safe = self.safe
        return [*self.half.row(), float(safe.state), *safe.force, self.endpoint.heard_at]

    def finish(self, series: dict[str, np.ndarray]) -> None:
        self.half.finish(series)

    def close(self) -> None:
        self.half.close()

    def link_stats(self) -> tuple[ChannelStats, ChannelStats]:
        """(forward, backward) as this side sees them: what reached it, what it sent."""
        return self.endpoint.stats_in, self.endpoint.stats_out

    def metrics(self, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
        """The scenario's remote metrics and the safety layer's counts."""
        return {
            **self.entry.remote_metrics(self.config, series),
            **safety_metrics(self.safe, series),
            "heartbeats_sent_backward": self.heartbeats,
        }

    def status(self) -> str:
        """The side's part of the status line."""
        return f"robot {self.safe.state.name}"


def serve_remote(options: ServeOptions) -> int:
    """Serve the remote side of ``options`` until the run ends or a stop is requested;
    returns the exit status (0)."""
    from lagless.live.serve import serve

    if options.side != "remote":
        raise ValueError(f"serve_remote serves the remote side, got options for {options.side!r}")
    serve(options)
    return 0
