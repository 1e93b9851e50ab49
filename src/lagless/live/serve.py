"""Serving one side of a live run: transport, session, paced loop, outputs.

:func:`serve` does, for the side of its :class:`~lagless.live.options.ServeOptions`:

1. opens the Zenoh transport (:class:`~lagless.link.zenoh_pipe.ZenohPipe`), listening on or
   connecting to the endpoint, and builds the side's half of the scenario, so that the
   loop can start the moment the session is open;
2. waits for the peer, then opens the session (:func:`~lagless.live.session.open_session`:
   handshake, session keys, the agreed tick 0);
3. runs the side's loop at wall-clock pace (1 ms ticks) for the scenario's duration, with
   a status line (:mod:`lagless.live.status`) once a second on standard error;
4. closes the transport, and writes the side's result (its own series and metrics, as a
   simulated run writes them: ``metrics.json``, ``run.mcap``, the figures) if asked.

Ctrl-C or SIGTERM at any point ends it cleanly (:mod:`lagless.live.stop`): a stop is not
an error. A mismatch with the peer (config, key, version) is a one-line
:class:`~lagless.errors.LinkError`, on both sides.

Each side knows its own half of the link: the remote side what reached it in the forward
direction (``packet_rate_forward_hz`` counts the packets that reached it, and the loss and
latency are the emulated ones) and what it sent backward; the local side the reverse.
"""

from __future__ import annotations

import gc
import math
import sys
import threading
import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from lagless.clock import TICK, RunTiming, Scheduler, ticks_for
from lagless.config import as_dict
from lagless.errors import LinkError, ResultError
from lagless.link import ChannelConfig, ChannelStats
from lagless.live.local_process import LocalLoop
from lagless.live.loop_link import LoopEndpoint, LoopPipe, freshness_limit
from lagless.live.options import ServeOptions
from lagless.live.pacing import HAPTIC_SPIN_S, REMOTE_SPIN_S, PacedLoop
from lagless.live.registry import Plan, get_servable
from lagless.live.remote_process import RemoteLoop
from lagless.live.session import LiveSession, SessionClock, open_session
from lagless.live.status import StatusLine
from lagless.live.stop import stop_on_signals
from lagless.metrics import link_metrics
from lagless.priority import loop_priority
from lagless.results import MetricValue, RunResult, check_writable, keep_recording
from lagless.run import record_site

if TYPE_CHECKING:  # the console (viser) is imported only when a side serves one
    from lagless.console.live import LiveConsole

__all__ = ["SideLoop", "inbound_channel", "live_metrics", "serve", "side_result"]

Log = Callable[[str], None]


class SideLoop(Protocol):
    """What :func:`serve` runs: a :class:`RemoteLoop` or a :class:`LocalLoop`."""

    side: str
    endpoint: LoopEndpoint
    layout: dict[str, int]
    units: dict[str, str]

    def schedule(self, scheduler: Scheduler) -> None: ...
    def row(self) -> list[float]: ...
    def finish(self, series: dict[str, np.ndarray]) -> None: ...
    def close(self) -> None: ...
    def link_stats(self) -> tuple[ChannelStats, ChannelStats]: ...
    def metrics(self, series: dict[str, np.ndarray]) -> dict[str, MetricValue]: ...
    def status(self) -> str: ...


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def inbound_channel(
    entry: Plan, config: Any, side: str, seed: int, override: ChannelConfig | None = None
) -> tuple[ChannelConfig, np.random.Generator, tuple[np.random.Generator, ...]]:
    """(the channel that ``side`` receives on, its generator, the side's half's generators),
    as the simulated run derives them from ``seed``: so the emulated draws are the
    simulated link's draws of that direction, and the half's draws the simulated half's."""
    streams = entry.streams(seed)
    forward_rng, backward_rng = streams.link.spawn(2)  # as SimulatedLink spawns them
    forward, backward = entry.link_configs(config)
    if side == "remote":
        channel, rng, own = forward, forward_rng, streams.remote
    else:
        channel, rng, own = backward, backward_rng, streams.local
    return (channel if override is None else override), rng, own


def _wait_for_peer(pipe: Any, stop: threading.Event, timeout: float | None) -> bool:
    """Wait for the peer's subscriber; False if stopped first."""
    waited = 0.0
    while not stop.is_set():
        try:
            pipe.wait_for_peer(0.1)
            return True
        except LinkError:
            waited += 0.1
            if timeout is not None and waited >= timeout:
                raise LinkError(f"no peer on {pipe.endpoint} within {timeout:g} s") from None
    return False


def serve(options: ServeOptions, *, log: Log = _stderr) -> RunResult | None:
    """Serve one side (see the module notes); returns its result, or None if stopped before
    the loop started."""
    from lagless.link.zenoh_pipe import ZenohPipe

    entry = get_servable(options.scenario)
    config = options.config
    side = options.side
    name = f"lagless serve {side}"
    if options.out is not None:
        check_writable(options.out)
    inbound, rng, own_rngs = inbound_channel(entry, config, side, options.seed, options.impairments)
    duration = entry.duration(config)
    n = ticks_for(duration)
    with stop_on_signals() as stop:
        pipe = ZenohPipe(
            options.endpoint,
            mode=options.mode,
            side=side,
            session=options.session,
            tls=options.tls,
            connect_timeout=options.connect_timeout,
        )
        loop: SideLoop | None = None
        seat: LiveConsole | None = None
        try:
            endpoint = LoopEndpoint(LoopPipe(pipe, inbound, rng))
            if side == "remote":
                off_loop = options.live.robot_site.perception == "process"
                loop = RemoteLoop(entry, config, endpoint, own_rngs, options.live.safety, off_loop=off_loop)
            else:
                console = options.console_port is not None
                loop = LocalLoop(entry, config, endpoint, own_rngs, options.live.link_loss, tap=console)
                if options.console_port is not None:
                    from lagless.console.live import LiveConsole

                    seat = LiveConsole(options.scenario, config, loop, options.console_port)
            paced = PacedLoop(REMOTE_SPIN_S if side == "remote" else HAPTIC_SPIN_S)
            loop.schedule(paced.scheduler)
            recorder = record_site(paced.scheduler, f"{side}_recorder", loop, duration, entry.record)
            status = StatusLine(
                side, endpoint, paced.meter, interval=options.status_interval, extra=loop.status
            )
            gc.collect()
            gc.freeze()  # the objects built so far are never collected: shorter pauses in the loop
            how = "listening on" if options.mode == "listen" else "connected to"
            log(f"{name}: {how} {pipe.endpoint}, session {options.session!r}: waiting for the peer")
            timeout = options.peer_timeout if options.mode == "listen" else (options.peer_timeout or 10.0)
            clock = SessionClock()
            if not _wait_for_peer(pipe, stop, timeout):
                log(f"{name}: stopped before the session started")
                return None
            session = open_session(
                pipe,
                role=side,
                scenario=entry.name,
                config=options.agreed(),
                capabilities=entry.capabilities(config, side),
                psk=options.psk,
                clock=clock,
                stop=stop,
                wait_until=timeout,  # the clock started with the wait
                log=log,
            )
            if session is None:
                log(f"{name}: stopped before the session started")
                return None
            hs = session.handshake
            log(
                f"{name}: session open ({'authenticated' if session.loop_keys else 'NOT authenticated'}), "
                f"network round trip {1e3 * hs.round_trip:.2f} ms, "
                f"clock offset {1e3 * hs.clock_offset:.2f} ms; "
                f"running {duration:g} s"
            )
            endpoint.pipe.start = session.start
            endpoint.open(session.loop_keys, side, max_age=freshness_limit(inbound), doorman=session.doorman)

            def on_poll(done: int) -> None:
                line = status.poll(done)
                if line is not None:
                    log(line)

            if seat is not None:
                seat.start(paced, log)
            with loop_priority(options.priority, side) as priority:
                log(f"{name}: loop thread scheduling: {priority}")
                timing = paced.run(n, clock.to_perf(session.start), stop, on_poll)
            stopped = stop.is_set()
        finally:
            gc.unfreeze()
            if seat is not None:
                seat.close(options.out)
            if loop is not None:
                loop.close()
            pipe.close()
        # Still under the stop handlers: a stop request now does not cut the outputs short.
        t, series = recorder.result()
        late = 1e3 * paced.meter.start_late
        log(f"{name}: {'stopped' if stopped else 'done'}: {_summary(timing)}; started {late:.3f} ms late")

        def make() -> RunResult:
            return side_result(
                entry, options, loop, t, series, timing, session, paced.meter.start_late, priority
            )

        result = finish_side(options, make, t, series, log)
    return result


def finish_side(
    options: ServeOptions,
    make: Callable[[], RunResult],
    t: np.ndarray,
    series: dict[str, np.ndarray],
    log: Log = _stderr,
) -> RunResult:
    """The side's result, from ``make``, written to ``--out`` if asked. If making or writing it
    fails, the recorded series, the config and ``error.txt`` are kept in ``--out``
    (:func:`~lagless.results.keep_recording`) and :class:`~lagless.errors.ResultError` says
    so in one line."""
    name = f"lagless serve {options.side}"
    try:
        result = make()
        if options.out is not None:
            paths = result.save(options.out)
            log(f"{name}: wrote {', '.join(str(p) for p in paths.values())}")
        return result
    except Exception as exc:
        where = "nowhere (no --out)"
        if options.out is not None:
            config = {**options.agreed(), "scenario": options.scenario, "side": options.side}
            kept = keep_recording(options.out, t, series, config, traceback.format_exc())
            where = ", ".join(str(p) for p in kept)
        raise ResultError(
            f"{name}: the run ended but its result failed ({type(exc).__name__}: {exc}); kept: {where}"
        ) from exc


def _summary(timing: RunTiming) -> str:
    late = timing.lateness
    text = f"{timing.ticks} ticks ({timing.sim_time_s:.3f} s in {timing.wall_time_s:.3f} s)"
    if late is not None and late.ticks:
        text += (
            f", lateness p50 {1e3 * late.p50_s:.3f} ms, p99 {1e3 * late.p99_s:.3f} ms, "
            f"max {1e3 * late.max_s:.3f} ms, missed {late.missed} ({100.0 * late.missed / late.ticks:.2f} %)"
        )
    return text


def live_metrics(timing: RunTiming, endpoint: LoopEndpoint, session: LiveSession) -> dict[str, MetricValue]:
    """The live run's own metrics: loop lateness, authentication, clocks, measured delay."""
    late = timing.lateness
    ticks = late.ticks if late is not None else 0
    out: dict[str, MetricValue] = {
        "ticks_run": timing.ticks,
        "lateness_p50_s": late.p50_s if late is not None else math.nan,
        "lateness_p99_s": late.p99_s if late is not None else math.nan,
        "lateness_max_s": late.max_s if late is not None else math.nan,
        "missed_deadlines": late.missed if late is not None else 0,
        "missed_share": late.missed / ticks if late is not None and ticks else 0.0,
        "authenticated": endpoint.authenticated,
    }
    out.update({f"auth_{k}": v for k, v in endpoint.auth_stats.counters().items()})
    hs = session.handshake
    out["clock_offset_s"] = hs.clock_offset
    out["handshake_round_trip_s"] = hs.round_trip
    out["handshake_rejected"] = session.rejected  # a stranger's packets, dropped
    out["handshake_plain_hellos"] = session.plain_hellos
    if session.doorman is not None:  # the robot side's
        out["late_operators_refused"] = session.doorman.refused
    received = endpoint.received
    out["one_way_delay_mean_s"] = endpoint.delay_sum / received if received else math.nan
    out["one_way_delay_max_s"] = endpoint.delay_max if received else math.nan
    out["sim_time_s"] = timing.sim_time_s
    out["wall_time_s"] = timing.wall_time_s
    out["real_time_factor"] = timing.real_time_factor
    return out


def side_result(
    entry: Plan,
    options: ServeOptions,
    loop: SideLoop,
    t: np.ndarray,
    series: dict[str, np.ndarray],
    timing: RunTiming,
    session: LiveSession,
    start_late: float = math.nan,
    priority: str = "normal",
) -> RunResult:
    """One side's :class:`RunResult`: its series, the scenario's metrics for its half, the
    link as it saw it, :func:`live_metrics`, and ``start_late_s``: how much later than
    agreed the loop started [s]; ``priority``, the loop thread's scheduling
    (:func:`~lagless.priority.loop_priority`), goes into the config's ``live`` part."""
    loop.finish(series)
    forward, backward = loop.link_stats()
    duration = max(timing.sim_time_s, TICK)
    metrics: dict[str, MetricValue] = {
        **loop.metrics(series),
        **link_metrics(forward, backward, duration),
        **live_metrics(timing, loop.endpoint, session),
        "start_late_s": start_late,
    }
    result = entry.result(options.config, options.seed, t, series, metrics)
    result.units.update(loop.units)
    live: dict[str, Any] = {
        "side": options.side,
        "endpoint": options.endpoint,
        "mode": options.mode,
        "session": options.session,
        "authenticated": options.psk is not None,
        "loop_priority": priority,
    }
    if options.side == "remote":
        live["safety"] = as_dict(options.live.safety)
    else:
        live["link_loss"] = as_dict(options.live.link_loss)
    result.config = {**result.config, "live": live}
    result.timing = timing
    return result
