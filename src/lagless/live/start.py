"""The start agreement: both sides of a live run start their loops at one instant.

After the handshake (:mod:`lagless.link.handshake`) both sides know the clock offset
between them. The remote side then proposes the instant of tick 0 on its own clock, at
least ``lead`` seconds ahead; the local side acknowledges it and converts it to its own
clock with the offset. From then on the two loops' times (tick × 1 ms) name the same
instants, as in a simulated run, so packet send times compare across the link without any
further conversion, and a time-dependent emulated impairment (an outage from 1 s to 2 s)
means the same loop time on both sides.

The protocol, one :class:`StartSync` message type (id 25) with three kinds:

* the local side sends ``READY`` every ``interval`` until it has a proposal;
* the remote side sends ``START(t0)`` every ``interval`` until ``ACK(t0)`` arrives; if
  ``margin`` before ``t0`` it still has none, it proposes a later ``t0`` (``lead`` ahead);
* the local side answers every ``START(t0)`` with ``ACK(t0)`` and keeps the newest one.

Sent sealed with the session keys, these messages are also the key confirmation: a side
that receives only packets failing authentication knows that the two keys differ (see
:mod:`lagless.live.session`). ``lead`` and ``margin`` grow with the network's round-trip
delay, so that a re-proposal reaches the local side before the one it replaces is due.
"""

from __future__ import annotations

import math

from lagless.errors import ConfigError
from lagless.messages import StartKind, StartSync

__all__ = ["StartAgreement"]


class StartAgreement:
    """One side's start agreement (the protocol is in the module docstring).

    role: "remote" (proposes) or "local" (follows)
    clock_offset: the peer's clock minus this side's clock [s], from the handshake
    round_trip: the network's round-trip delay [s], from the handshake
    interval: retransmission interval [s]

    Driven like the handshake: :meth:`on_message` with each received :class:`StartSync`,
    :meth:`step` for the messages to send; times are this side's clock [s].
    """

    def __init__(self, role: str, clock_offset: float, round_trip: float, interval: float = 0.02) -> None:
        if role not in ("local", "remote"):
            raise ConfigError(f"role must be one of local, remote, got {role!r}")
        for name, value in (("clock_offset", clock_offset), ("round_trip", round_trip)):
            if not math.isfinite(value):
                raise ConfigError(f"{name} must be a finite number of seconds, got {value!r}")
        self.role = role
        self.clock_offset = clock_offset
        self.interval = interval
        rtt = max(0.0, round_trip)
        self.lead = 0.5 + 4.0 * rtt
        self.margin = 0.05 + 2.0 * rtt
        self._plan: float | None = None  # remote: own clock; local: the remote's clock
        self._acked = False
        self._last_sent = -math.inf
        self._outbox: list[StartSync] = []
        self.proposals = 0

    @property
    def start(self) -> float | None:
        """The instant of tick 0 on this side's clock [s]: on the remote side once the local
        side acknowledged it, on the local side the newest proposal (None before)."""
        if self._plan is None:
            return None
        if self.role == "remote":
            return self._plan if self._acked else None
        return self._plan - self.clock_offset

    def on_message(self, message: StartSync, now: float) -> None:
        """Take ``message`` from the peer, received at ``now`` [s]."""
        if self.role == "remote":
            if message.kind == StartKind.ACK and message.time == self._plan:
                self._acked = True
        elif message.kind == StartKind.START:
            self._plan = message.time
            self._outbox.append(StartSync(StartKind.ACK, message.time))

    def step(self, now: float) -> list[StartSync]:
        """The messages to send at ``now`` [s]."""
        out, self._outbox = self._outbox, []
        due = now - self._last_sent >= self.interval
        if self.role == "remote":
            if self._plan is None or (not self._acked and now > self._plan - self.margin):
                self._plan = now + self.lead
                self.proposals += 1
                due = True
            if not self._acked and due:
                out.append(StartSync(StartKind.START, self._plan))
                self._last_sent = now
        elif self._plan is None and due:
            out.append(StartSync(StartKind.READY))
            self._last_sent = now
        return out
