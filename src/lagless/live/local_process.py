"""The local side of a live run: the operator's site, with its 1 kHz haptic loop.

Run it on the operator's machine, against a remote side (:mod:`lagless.live.remote_process`)
that listens::

    lagless serve local direct --connect tcp/ROBOT-HOST:7447 --key-file psk.key

with the same key file and the same scenario settings (``--delay``, ``--loss``,
``--duration``, ``--set``, ``--seed``) as the remote side: the handshake refuses a session
whose settings differ, on both sides, naming the parameters. The local half is built by
the scenario's own function (for ``direct``, :class:`~lagless.systems.direct.scenario.DirectLocalHalf`:
the simulated operator, the haptic device and the local side, as in a simulated run), and
the local side also sends a :class:`~lagless.messages.Heartbeat` every 50 ms (20 Hz), which
keeps the remote side's watchdog content however rarely commands are sent.

The local side watches the link (:class:`~lagless.local.LinkWatch`): when nothing has come
from the robot side for 0.25 s (its heartbeats come every 50 ms), a held force (``direct``,
``xu_wave``) fades out over 0.2 s and comes back the same way; a local model goes on being
rendered. Besides the scenario's series it records ``link_down`` (0 or 1) and
``force_weight`` (the share of the feedback's force shown).
"""

from __future__ import annotations

import numpy as np

from lagless.clock import TICK, Rate, Scheduler
from lagless.console.report_tap import ReportTap
from lagless.link import ChannelStats
from lagless.live.loop_link import LoopEndpoint
from lagless.live.options import ServeOptions
from lagless.live.registry import LocalHalf, Plan
from lagless.local import LinkLossParams
from lagless.messages import Heartbeat
from lagless.results import MetricValue

__all__ = ["HEARTBEAT_RATE", "LocalLoop", "serve_local"]

HEARTBEAT_RATE = Rate(50)
"""How often the local side sends a heartbeat: every 50 ticks (20 Hz), five per watchdog
timeout of 0.25 s."""


class LocalLoop:
    """The local half of a scenario with the heartbeat, ready to be scheduled.

    entry: the scenario's plan
    config: the scenario's config
    endpoint: the local side's loop endpoint
    rngs: the local half's generators (:attr:`~lagless.run.Streams.local`)
    link_loss: what the local side does when the robot side falls silent
    tap: build the half over a :class:`~lagless.console.report_tap.ReportTap` of the
        endpoint (:attr:`reports`), which notes the robot's reports for a console's page
    """

    side = "local"

    def __init__(
        self,
        entry: Plan,
        config: object,
        endpoint: LoopEndpoint,
        rngs: tuple[np.random.Generator, ...] = (),
        link_loss: LinkLossParams | None = None,
        *,
        tap: bool = False,
    ) -> None:
        self.entry = entry
        self.config = config
        self.endpoint = endpoint
        self.reports = ReportTap(endpoint) if tap else None
        self.half: LocalHalf = entry.build_local(config, self.reports or endpoint, rngs, True)
        self.watch = self.half.local.watch_link(link_loss)
        self.layout = {**self.half.layout, "link_down": 1, "force_weight": 1, "last_heard": 1}
        self.units = {"link_down": "-", "force_weight": "-", "last_heard": "s"}  # of the series added here
        self.heartbeats = 0

    def _beat(self, tick: int, t: float) -> None:
        self.endpoint.send(Heartbeat(), t)
        self.heartbeats += 1

    def schedule(self, scheduler: Scheduler) -> None:
        """Add the local half's components and the "heartbeat"."""
        self.half.schedule(scheduler)
        scheduler.add("heartbeat", HEARTBEAT_RATE, self._beat)

    def row(self) -> list[float]:
        watch = self.watch
        return [*self.half.row(), float(watch.down), watch.weight, self.endpoint.heard_at]

    def finish(self, series: dict[str, np.ndarray]) -> None:
        self.half.finish(series)

    def close(self) -> None:
        self.half.close()

    def link_stats(self) -> tuple[ChannelStats, ChannelStats]:
        """(forward, backward) as this side sees them: what it sent, what reached it."""
        return self.endpoint.stats_out, self.endpoint.stats_in

    def metrics(self, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
        """The scenario's local metrics, the heartbeats sent, and how the link was lost:
        ``link_losses`` (times it went down) and ``link_down_time_s``."""
        down = series["link_down"]
        return {
            **self.entry.local_metrics(self.config, series),
            "heartbeats_sent": self.heartbeats,
            "link_losses": self.watch.losses,
            "link_down_time_s": float(np.count_nonzero(down > 0.5) * self.entry.record.period * TICK),
        }

    def status(self) -> str:
        """The side's part of the status line: the fade, while the link is down."""
        return self.watch.status()


def serve_local(options: ServeOptions) -> int:
    """Serve the local side of ``options`` until the run ends or a stop is requested;
    returns the exit status (0)."""
    from lagless.live.serve import serve

    if options.side != "local":
        raise ValueError(f"serve_local serves the local side, got options for {options.side!r}")
    serve(options)
    return 0
