"""The link of a live run's loop: loop time, emulated impairments, authentication.

A side's loop runs on *loop time*: tick × 1 ms from the agreed tick 0
(:mod:`lagless.live.start`), the same instants on both sides. :class:`LoopPipe` carries the
loop's packets over the session's pipe (a :class:`~lagless.link.zenoh_pipe.ZenohPipe`) on
that time base, and puts every packet it receives through a seeded
:class:`~lagless.link.Channel` first: the receiving end's emulated delay, jitter, loss,
bursts, duplicates, reordering and outages, with the simulated link's code. The channel
starts with the loop, so a time-dependent impairment is in loop time, the handshake's
packets take none of its random draws, and with the same seed it draws what the simulated
link's channel of that direction draws.

A packet enters the channel at the first tick that sees it, but never before the loop time
it was sent at (read from its header; at most :data:`HOLD_LIMIT` ahead): as in a
simulated run, where nothing arrives before it is sent. Without that, a side catching up
after a late tick would read, in one tick, commands that the peer sent in the ticks it has
not run yet, and jump ahead. So a packet sent at tick k over a fast network, with an
emulated one-way delay d, comes out at tick k + d / 1 ms if this side had not yet run tick
k's receive when it came, else a tick later. The held packets are not authenticated yet: a
forged send time can delay only itself, by :data:`HOLD_LIMIT` at most.

:class:`LoopEndpoint` is the sides' :class:`~lagless.link.Endpoint`: it seals and opens
every packet with the loop's session keys (or sends them plain in an unauthenticated
run), and keeps what the status line reports: when the peer was last heard, and each
received packet's one-way delay (loop time received − loop time sent, emulated delay
included). Handshake messages never reach the sides' halves: on the robot side, what the
loop's keys do not open, and any handshake message of an unauthenticated run, goes to the
session's :class:`~lagless.live.doorman.Doorman`, which refuses late operators.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable

import numpy as np

from lagless.errors import DecodeError, LinkError
from lagless.link import (
    AuthenticatedEndpoint,
    AuthStats,
    Channel,
    ChannelConfig,
    ChannelStats,
    Hello,
    PacketPipe,
    is_handshake_message,
)
from lagless.link.auth import clear_send_time
from lagless.link.keys import SessionKeys
from lagless.link.pipe import PipeEndpoint
from lagless.live.doorman import Doorman
from lagless.messages import Message, Packet, peek_header

__all__ = ["HOLD_LIMIT", "NETWORK_ALLOWANCE", "LoopEndpoint", "LoopPipe", "freshness_limit"]

NETWORK_ALLOWANCE = 0.5
"""What :func:`freshness_limit` allows the network itself, beyond the emulated delay [s]."""
_EPS = 1e-9  # [s] float rounding of millisecond ticks
HOLD_LIMIT = 0.1
"""The longest a packet sent ahead of this side's loop time is held back [s]."""


def freshness_limit(impairments: ChannelConfig) -> float:
    """The oldest a received packet may be, by its send time, and still be accepted [s]: the
    emulated one-way delay (the largest of a profile), ten jitter scales, the reordering
    hold-back, and :data:`NETWORK_ALLOWANCE`."""
    c = impairments
    base = max((d for _, d in c.delay_profile), default=c.delay)
    return base + 10.0 * c.jitter + c.reorder_delay + NETWORK_ALLOWANCE


class LoopPipe:
    """A :class:`~lagless.link.pipe.PacketPipe` on loop time over the session's pipe.

    pipe: the session's pipe (its own time is the session clock)
    impairments: what the receiving end does to each arriving packet
    rng: the generator of the impairments' draws
    start: the instant of loop time 0 on the session clock [s] (set it once the start is
        agreed, before the loop runs)
    """

    def __init__(
        self, pipe: PacketPipe, impairments: ChannelConfig, rng: np.random.Generator, start: float = 0.0
    ) -> None:
        self.pipe = pipe
        self.channel = Channel(impairments, rng)
        self.start = start
        self._stats_out = ChannelStats()
        self._held: list[tuple[float, int, bytes]] = []  # (release time, order, packet)
        self._order = 0
        self.send_time_of: Callable[[bytes], float] = lambda data: peek_header(data)[1]
        """Reads an arriving packet's send time [s] (a plain header's by default; a sealed
        packet's clear prefix once :meth:`LoopEndpoint.open` has keys)."""

    def send_bytes(self, data: bytes, t: float) -> None:
        """Send ``data`` at loop time ``t`` [s]."""
        self._stats_out.count_sent(len(data), t)
        self.pipe.send_bytes(data, self.start + t)

    def receive_bytes(self, t: float) -> list[bytes]:
        """What the emulated channel delivers by loop time ``t`` [s], after handing it what
        the network brought since the last call."""
        held = self._held
        for data in self.pipe.receive_bytes(self.start + t):
            try:
                sent = self.send_time_of(data)
            except DecodeError:
                sent = t
            release = min(sent, t + HOLD_LIMIT) if sent > t else t  # NaN: at once
            heapq.heappush(held, (release, self._order, data))
            self._order += 1
        channel = self.channel
        limit = t + _EPS
        while held and held[0][0] <= limit:
            channel.send(heapq.heappop(held)[2], t)
        return channel.deliver(t)

    @property
    def stats_out(self) -> ChannelStats:
        """What the loop sent (packets and bytes, per second of loop time)."""
        return self._stats_out

    @property
    def stats_in(self) -> ChannelStats:
        """The receiving channel's statistics: what reached this side in the loop, what the
        emulation lost, and the emulated part of each packet's delay."""
        return self.channel.stats


class LoopEndpoint:
    """The sides' endpoint of a live run, over a :class:`LoopPipe` (see the module notes).

    pipe: the loop's pipe

    Call :meth:`open` once the session keys are known, before the first send or receive.
    """

    def __init__(self, pipe: LoopPipe) -> None:
        self.pipe = pipe
        self._inner: AuthenticatedEndpoint | PipeEndpoint | None = None
        self._doorman: Doorman | None = None
        self._plain = False  # unauthenticated: handshake messages may reach the loop decoded
        self.last_heard = -np.inf  # loop time of the last packet accepted [s]
        self.received = 0  # packets accepted
        self.delay_sum = 0.0  # of the accepted packets' one-way delays [s]
        self.delay_max = 0.0  # the largest one-way delay [s]
        self._delays: list[float] = []

    def open(
        self, keys: SessionKeys | None, side: str, *, max_age: float, doorman: Doorman | None = None
    ) -> None:
        """Seal and open with this ``side``'s keys of ``keys`` (None: plain packets);
        ``max_age`` [s] is the oldest packet accepted (:func:`freshness_limit`); ``doorman``
        (the robot side's) answers late operators."""
        self._doorman = doorman
        self._plain = keys is None
        if keys is None:
            self._inner = PipeEndpoint(self.pipe)
        else:
            inner = AuthenticatedEndpoint.for_side(self.pipe, keys, side, max_age=max_age)
            if doorman is not None:
                pipe = self.pipe

                def look(data: bytes, t: float) -> None:
                    doorman.look(data, pipe.start + t)  # on the session clock

                inner.on_rejected = look
            self._inner = inner
            self.pipe.send_time_of = clear_send_time

    @property
    def authenticated(self) -> bool:
        """Whether packets are sealed and opened."""
        return isinstance(self._inner, AuthenticatedEndpoint)

    @property
    def auth_stats(self) -> AuthStats:
        """What the opener did with the received packets (all zero when not authenticated)."""
        inner = self._inner
        return inner.auth_stats if isinstance(inner, AuthenticatedEndpoint) else AuthStats()

    @property
    def heard_at(self) -> float:
        """The loop time of the last packet accepted [s] (-1 before the first): recorded as
        the sides' ``last_heard`` series, from which a watchdog's reaction is measured."""
        return self.last_heard if self.received else -1.0

    @property
    def highest_accepted(self) -> int:
        """The highest sequence number the opener accepted (-1 before the first, and when
        not authenticated)."""
        inner = self._inner
        return inner.opener.window.highest if isinstance(inner, AuthenticatedEndpoint) else -1

    def _endpoint(self) -> AuthenticatedEndpoint | PipeEndpoint:
        inner = self._inner
        if inner is None:
            raise LinkError("the loop's endpoint is used before open()")
        return inner

    def send(self, message: Message, t: float) -> int:
        return self._endpoint().send(message, t)

    def receive(self, t: float) -> list[Packet]:
        packets = self._endpoint().receive(t)
        if self._plain and packets and any(is_handshake_message(p.message) for p in packets):
            packets = self._turn_away(packets, t)
        if packets:
            self.last_heard = t
            self.received += len(packets)
            delays = [t - p.send_time for p in packets]
            self._delays.extend(delays)
            self.delay_sum += sum(delays)
            self.delay_max = max(self.delay_max, *delays)
        return packets

    def _turn_away(self, packets: list[Packet], t: float) -> list[Packet]:
        """``packets`` without their handshake messages, whose Hellos go to the doorman."""
        kept = []
        for p in packets:
            if not is_handshake_message(p.message):
                kept.append(p)
            elif isinstance(p.message, Hello) and self._doorman is not None:
                self._doorman.on_hello(p.message, self.pipe.start + t)
        return kept

    def take_delays(self) -> list[float]:
        """The one-way delays [s] of the packets received since the last call."""
        delays, self._delays = self._delays, []
        return delays

    @property
    def stats_out(self) -> ChannelStats:
        return self.pipe.stats_out

    @property
    def stats_in(self) -> ChannelStats:
        return self.pipe.stats_in
