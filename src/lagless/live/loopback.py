"""Both sides of a live run in one process, over Zenoh on loopback: for tests and checks.

Each side gets what it gets in its own process: its own
:class:`~lagless.link.zenoh_pipe.ZenohPipe` (the remote side listening on a free port of
127.0.0.1, the local side connecting), its own session (handshake, keys, start agreement;
the two run in two threads) and its own loop link with the receiving end's emulated
impairments. Only the paced scheduler is shared: the local half's components run first in
each tick, then the remote half's, as in a simulated run, so that a test can read both
halves' series on one time base. The sides still share nothing but packets.

``tap`` sees every loop packet the local side sends, as a wiretap on the network would
(tests of replayed packets use it).
"""

from __future__ import annotations

import socket
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

from lagless.clock import ticks_for
from lagless.link import ChannelConfig, ChannelStats, PacketPipe, SecretBytes
from lagless.link.zenoh_pipe import ZenohPipe
from lagless.live.local_process import LocalLoop
from lagless.live.loop_link import LoopEndpoint, LoopPipe, freshness_limit
from lagless.live.options import LiveParams, ServeOptions
from lagless.live.pacing import PacedLoop
from lagless.live.registry import get_servable
from lagless.live.remote_process import RemoteLoop
from lagless.live.serve import inbound_channel, live_metrics
from lagless.live.session import LiveSession, SessionClock, open_session
from lagless.metrics import link_metrics
from lagless.results import MetricValue, RunResult
from lagless.run import record_site
from lagless.safety import SafetyParams

__all__ = ["LoopbackRun", "free_tcp_endpoint", "run_loopback"]


def free_tcp_endpoint() -> str:
    """``tcp/127.0.0.1:PORT`` with a port that nothing uses right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
    return f"tcp/127.0.0.1:{port}"


class _Tapped:
    """A :class:`PacketPipe` that shows each packet sent to ``tap`` first."""

    def __init__(self, pipe: PacketPipe, tap: Callable[[bytes], None]) -> None:
        self.pipe = pipe
        self.tap = tap

    def send_bytes(self, data: bytes, t: float) -> None:
        self.tap(data)
        self.pipe.send_bytes(data, t)

    def receive_bytes(self, t: float) -> list[bytes]:
        return self.pipe.receive_bytes(t)

    @property
    def stats_out(self) -> ChannelStats:
        return self.pipe.stats_out

    @property
    def stats_in(self) -> ChannelStats:
        return self.pipe.stats_in


@dataclass
class LoopbackRun:
    """What :func:`run_loopback` returns.

    result: both halves' series and metrics; a side's own live metrics are named with its
        side first (``remote_auth_forged``, ``local_one_way_delay_mean_s``)
    remote, local: the two sides' loops, as they ended
    sessions: the (local, remote) sessions
    endpoint: the endpoint the remote side listened on
    """

    result: RunResult
    remote: RemoteLoop
    local: LocalLoop
    sessions: tuple[LiveSession, LiveSession]
    endpoint: str


def run_loopback(
    config: Any = None,
    *,
    psk: bytes | None,
    scenario: str = "direct",
    seed: int = 0,
    impairments: ChannelConfig | tuple[ChannelConfig, ChannelConfig] | None = None,
    safety: SafetyParams | None = None,
    endpoint: str | None = None,
    session: str = "loopback",
    tap: Callable[[bytes], None] | None = None,
    stop: threading.Event | None = None,
) -> LoopbackRun:
    """Run ``scenario`` live, both sides in this process (see the module notes).

    config: the scenario's config (default: its defaults)
    psk: the pre-shared key (None: unauthenticated)
    impairments: each receiving end's emulated channel, one for both or (forward,
        backward); default: what the config gives
    safety: the remote side's safety layer (default: :class:`SafetyParams` defaults)
    endpoint: where the remote side listens (default: a free port on 127.0.0.1)
    stop: set it to end the run early
    """
    from lagless.scenarios import get_scenario

    entry = get_servable(scenario)
    config = get_scenario(scenario).default_config() if config is None else config
    endpoint = free_tcp_endpoint() if endpoint is None else endpoint
    stop = threading.Event() if stop is None else stop
    if isinstance(impairments, ChannelConfig):
        impairments = (impairments, impairments)
    forward, backward = impairments if impairments is not None else (None, None)
    live = LiveParams(SafetyParams() if safety is None else safety)
    key = None if psk is None else SecretBytes(psk)
    agreed = ServeOptions("remote", scenario, endpoint, "listen", config, live, seed, session, key).agreed()
    remote_in, remote_rng, remote_rngs = inbound_channel(entry, config, "remote", seed, forward)
    local_in, local_rng, local_rngs = inbound_channel(entry, config, "local", seed, backward)

    remote_pipe = ZenohPipe(endpoint, mode="listen", side="remote", session=session)
    local_pipe: ZenohPipe | None = None
    opened: list[RemoteLoop | LocalLoop] = []  # closed at the end, whatever happens
    try:
        local_pipe = ZenohPipe(endpoint, mode="connect", side="local", session=session)
        carrier: PacketPipe = local_pipe if tap is None else _Tapped(local_pipe, tap)
        remote_ep = LoopEndpoint(LoopPipe(remote_pipe, remote_in, remote_rng))
        local_ep = LoopEndpoint(LoopPipe(carrier, local_in, local_rng))
        remote = RemoteLoop(entry, config, remote_ep, remote_rngs, live.safety)
        opened.append(remote)
        local = LocalLoop(entry, config, local_ep, local_rngs, live.link_loss)
        opened.append(local)
        paced = PacedLoop()
        duration = entry.duration(config)
        n = ticks_for(duration)
        local.schedule(paced.scheduler)
        local_recorder = record_site(paced.scheduler, "local_recorder", local, duration, entry.record)
        remote.schedule(paced.scheduler)
        remote_recorder = record_site(paced.scheduler, "remote_recorder", remote, duration, entry.record)
        local_pipe.wait_for_peer(5.0)
        remote_pipe.wait_for_peer(5.0)

        clock = SessionClock()

        def open_side(side: str, pipe: ZenohPipe) -> LiveSession | None:
            caps = entry.capabilities(config, side)
            return open_session(
                pipe,
                role=side,
                scenario=entry.name,
                config=agreed,
                capabilities=caps,
                psk=psk,
                clock=clock,
                stop=stop,
                ready_ahead=0.03,
            )

        with ThreadPoolExecutor(2) as pool:
            opening = [
                pool.submit(open_side, "local", local_pipe),
                pool.submit(open_side, "remote", remote_pipe),
            ]
            local_session, remote_session = (f.result() for f in opening)
        if local_session is None or remote_session is None:
            raise InterruptedError("stopped before the session started")
        for ep, s, side, channel in (
            (local_ep, local_session, "local", local_in),
            (remote_ep, remote_session, "remote", remote_in),
        ):
            ep.pipe.start = s.start
            ep.open(s.loop_keys, side, max_age=freshness_limit(channel), doorman=s.doorman)
        timing = paced.run(n, clock.to_perf(remote_session.start), stop)
    finally:
        for loop in opened:
            loop.close()
        if local_pipe is not None:
            local_pipe.close()
        remote_pipe.close()

    t, series = local_recorder.result()
    remote_series = remote_recorder.result()[1]
    local.finish(series)
    remote.finish(remote_series)
    series.update(remote_series)
    metrics: dict[str, MetricValue] = {
        **local.metrics(series),
        **remote.metrics(series),
        **entry.joint_metrics(config, series),
        **link_metrics(
            ChannelStats.combined(local_ep.stats_out, remote_ep.stats_in, impaired_by="receiver"),
            ChannelStats.combined(remote_ep.stats_out, local_ep.stats_in, impaired_by="receiver"),
            max(timing.sim_time_s, 1e-3),
        ),
    }
    per_side = ("auth_", "clock_offset_s", "handshake_", "one_way_delay_")
    for side, ep, side_session in (("local", local_ep, local_session), ("remote", remote_ep, remote_session)):
        for k, v in live_metrics(timing, ep, side_session).items():
            if k.startswith(per_side):
                metrics[f"{side}_{k}"] = v
            else:
                metrics.setdefault(k, v)
    metrics["start_late_s"] = paced.meter.start_late
    result = entry.result(config, seed, t, series, metrics)
    result.units.update({**local.units, **remote.units})
    result.timing = timing
    return LoopbackRun(result, remote, local, (local_session, remote_session), endpoint)
