"""The session handshake: both sides agree on protocol, scenario, config and devices, and
measure their clock offset, before the session's first message.

Transport-independent: a :class:`Handshake` is a state machine, driven by
``step(now)`` (it returns the messages to send at ``now``) and ``on_message(msg, now)``,
with ``now`` the side's own clock [s]. It runs the same over a
:class:`~lagless.link.SimulatedLink` and over a network transport.

The protocol is symmetric; each side, whatever its role:

1. sends its :class:`Hello` every ``retry_interval`` until it has accepted the peer's
   Hello and the peer has welcomed its own;
2. judges the peer's Hello (protocol version, roles, scenario, config digest, device
   capabilities, in this order) and answers it with a :class:`Welcome` or a
   :class:`Refusal` naming the first mismatch in one line; it answers every retransmitted
   Hello again, so a lost answer costs one retransmission;
3. sends a :class:`Ping` every ``ping_interval`` until it holds ``pings`` clock samples,
   and answers every Ping with a :class:`Pong` (NTP's four timestamps, see
   :mod:`lagless.link.clocksync`); then every ``retry_interval`` a Ping flagged ``done``
   until the peer's Ping or Pong says that it is done too; it ends then, and sends one
   more ``done`` Ping, so that the peer need not wait for its next Ping's answer.

A refusal ends both sides with the same reason and, for the checks both sides make
(version, roles, scenario, config), the same line; the capability check is made by the
side that requires them, and the peer takes its line from the Refusal. A side that hears
nothing conclusive within ``timeout`` ends with a line naming what it waited for.

After it ends, a handshake keeps answering (Welcome or Refusal to a Hello, Pong to a
Ping): route the peer's handshake messages (:func:`is_handshake_message`) to it and send
what ``step`` returns for as long as the session lasts, so that a peer whose last packet
was lost can end too.

The messages and their layouts are in :mod:`lagless.link.handshake_messages`, the config
digest in :mod:`lagless.link.session_config` and the capabilities in
:mod:`lagless.link.capabilities` (re-exported here).

Nonces come from :func:`secrets.token_bytes` unless given (tests give them, for
determinism); :attr:`HandshakeResult.session_nonces` (the local side's first) are what
key derivation takes (``derive_session_keys(psk, *result.session_nonces, context)`` of
:mod:`lagless.link.keys`). The state machine authenticates nothing itself: a live session
seals every handshake message under keys from the pre-shared key
(:mod:`lagless.live.session`), so that only a key holder's messages reach it.
"""

from __future__ import annotations

import hashlib
import json
import math
import secrets
from dataclasses import dataclass
from typing import Any, NamedTuple

from lagless.errors import ConfigError, LinkError
from lagless.link.capabilities import Capabilities, CapabilityRange
from lagless.link.clocksync import ClockEstimator, ClockSample, one_way_delay
from lagless.link.handshake_messages import (
    DIGEST_SIZE,
    HANDSHAKE_TYPES,
    NONCE_SIZE,
    ROLES,
    Hello,
    Ping,
    Pong,
    Refusal,
    RefusalReason,
    Welcome,
    decode_handshake,
    is_handshake_message,
    one_line,
)
from lagless.link.session_config import config_digest, config_json, differing_parameters
from lagless.messages import PROTOCOL_VERSION, Message

__all__ = [
    "DIGEST_SIZE",
    "HANDSHAKE_TYPES",
    "NONCE_SIZE",
    "ROLES",
    "Capabilities",
    "CapabilityRange",
    "Handshake",
    "HandshakeError",
    "HandshakeResult",
    "Hello",
    "Mismatch",
    "Ping",
    "Pong",
    "Refusal",
    "RefusalReason",
    "Welcome",
    "config_digest",
    "config_json",
    "decode_handshake",
    "is_handshake_message",
]

_MAX_NAMES = 12  # differing parameter names listed in a config mismatch line


class HandshakeError(LinkError):
    """A handshake failed; the message is the one line that names why.

    reason: the :class:`RefusalReason`
    """

    def __init__(self, text: str, reason: RefusalReason) -> None:
        super().__init__(text)
        self.reason = reason


class Mismatch(NamedTuple):
    """Why a Hello is refused: the reason and one line naming the mismatch."""

    reason: RefusalReason
    text: str


@dataclass(frozen=True)
class HandshakeResult:
    """How a handshake ended.

    ok: both sides agreed and the clocks were measured
    peer: the peer's Hello (None if none was accepted or judged)
    session_nonces: (local side's nonce, remote side's nonce) when ok, else None
    clock_offset: peer clock − own clock [s] (NaN unless ok)
    round_trip: round-trip delay of the chosen clock sample(s) [s] (NaN unless ok)
    refusal: the Refusal that ended it, sent or received (None if ok or timed out)
    reason: why it failed (None if ok)
    error: the one line naming why it failed ("" if ok)
    samples: the clock samples taken
    """

    ok: bool
    peer: Hello | None
    session_nonces: tuple[bytes, bytes] | None
    clock_offset: float
    round_trip: float
    refusal: Refusal | None = None
    reason: RefusalReason | None = None
    error: str = ""
    samples: int = 0

    def check(self) -> HandshakeResult:
        """This result if ok; else raise :class:`HandshakeError` with its one line."""
        if not self.ok:
            raise HandshakeError(self.error, self.reason or RefusalReason.TIMEOUT)
        return self

    def one_way_delay(self, send_time_peer_clock: float, receive_time_local_clock: float) -> float:
        """The one-way delay [s] of a packet stamped ``send_time_peer_clock`` [s] by the peer
        (a packet header's send time) and received at ``receive_time_local_clock`` [s]."""
        if not self.ok:
            raise LinkError(f"no clock offset: the handshake failed ({self.error})")
        return one_way_delay(send_time_peer_clock, receive_time_local_clock, self.clock_offset)


def _positive(name: str, value: object) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    if not ok:
        raise ConfigError(f"{name} must be a finite number of seconds > 0, got {value!r}")
    return float(value)  # type: ignore[arg-type]


_MAX_OUTSTANDING = 256  # pings remembered while their pongs are due


class Handshake:
    """One side's handshake (the protocol is in the module docstring).

    role: "local" or "remote"
    scenario: the scenario's name
    config: the scenario's config (a config dataclass or a mapping)
    capabilities: this side's device
    requires: the capabilities required of the peer's device (None: any)
    timeout: the handshake fails if it has not ended this long after its first call [s]
    retry_interval: Hello retransmission interval; also the interval of the done Pings [s]
    pings: the clock samples to collect (>= 1)
    ping_interval: interval between Pings while collecting [s]
    estimator: "min_delay" or "median" (see :class:`~lagless.link.clocksync.ClockEstimator`)
    send_config: send the config JSON with the digest, so the peer can name the differing
        parameters
    nonce: this side's 16-byte nonce (default: :func:`secrets.token_bytes`)
    protocol_version: the version announced in Hello (change it only to test a mismatch)
    """

    def __init__(
        self,
        role: str,
        scenario: str,
        config: object,
        capabilities: Capabilities,
        *,
        requires: CapabilityRange | None = None,
        timeout: float = 10.0,
        retry_interval: float = 0.5,
        pings: int = 8,
        ping_interval: float = 0.05,
        estimator: str = "min_delay",
        send_config: bool = True,
        nonce: bytes | None = None,
        protocol_version: int = PROTOCOL_VERSION,
    ) -> None:
        if role not in ROLES:
            raise ConfigError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
        if not isinstance(capabilities, Capabilities):
            raise ConfigError(f"capabilities must be Capabilities, got {type(capabilities).__name__}")
        if requires is not None and not isinstance(requires, CapabilityRange):
            raise ConfigError(f"requires must be a CapabilityRange or None, got {type(requires).__name__}")
        if not isinstance(scenario, str) or not scenario.isprintable() or len(scenario.encode()) > 255:
            raise ConfigError(f"scenario must be a printable name of at most 255 bytes, got {scenario!r}")
        if isinstance(pings, bool) or not isinstance(pings, int) or pings < 1:
            raise ConfigError(f"pings must be a whole number >= 1, got {pings!r}")
        if nonce is None:
            nonce = secrets.token_bytes(NONCE_SIZE)
        if not isinstance(nonce, bytes) or len(nonce) != NONCE_SIZE:
            raise ConfigError(f"nonce must be {NONCE_SIZE} bytes")
        if isinstance(protocol_version, bool) or not isinstance(protocol_version, int):
            raise ConfigError(f"protocol_version must be a whole number, got {protocol_version!r}")
        if not 0 <= protocol_version <= 255:
            raise ConfigError(f"protocol_version must be in 0..255, got {protocol_version}")
        self.role = role
        self.scenario = scenario
        self.capabilities = capabilities
        self.requires = requires
        self.timeout = _positive("timeout", timeout)
        self.retry_interval = _positive("retry_interval", retry_interval)
        self.ping_interval = _positive("ping_interval", ping_interval)
        self.pings = pings
        self.nonce = nonce
        self.protocol_version = protocol_version
        self.config_json = config_json(config)
        self.config_digest = hashlib.sha256(self.config_json.encode("ascii")).digest()
        self._config_values: dict[str, Any] = json.loads(self.config_json)
        self.hello = Hello(
            protocol_version,
            role,
            scenario,
            self.config_digest,
            nonce,
            capabilities,
            self.config_json if send_config else "",
        )
        self._clock = ClockEstimator(estimator)
        self._now = -math.inf
        self._start: float | None = None
        self._outbox: list[Message] = []
        self._pongs: list[tuple[int, float, float]] = []  # (id, t0, t1) of Pings to answer
        self._peer: Hello | None = None
        self._welcomed_by: bytes | None = None
        self._hellos_sent = 0
        self._last_hello = -math.inf
        self._next_ping = 0
        self._last_ping = -math.inf
        self._outstanding: dict[int, float] = {}
        self._peer_done = False
        self._refusal: Refusal | None = None  # the Refusal this side sent, answered again
        self._pending: HandshakeResult | None = None
        self._result: HandshakeResult | None = None

    # -- state --------------------------------------------------------------------------

    @property
    def done(self) -> bool:
        """The handshake has ended (see :attr:`result`)."""
        return self._result is not None

    @property
    def result(self) -> HandshakeResult | None:
        """How it ended, once :attr:`done`; published by the :meth:`step` that sends the
        last messages (a Refusal, say), so a loop that stops at ``done`` still sends them."""
        return self._result

    @property
    def peer(self) -> Hello | None:
        """The peer's Hello that this side accepted, if any."""
        return self._peer

    @property
    def phase(self) -> str:
        """Where it stands: "hello" (agreeing), "sync" (measuring the clocks) or "done"."""
        if self._result is not None or self._pending is not None:
            return "done"
        return "sync" if self._agreed() else "hello"

    def _agreed(self) -> bool:
        return self._peer is not None and self._welcomed_by == self._peer.nonce

    def _ended(self) -> bool:
        return self._pending is not None or self._result is not None

    def _tick(self, now: float) -> None:
        if not math.isfinite(now):
            raise LinkError(f"handshake time must be finite, got {now!r}")
        if now < self._now:
            raise LinkError(f"handshake time must not decrease: {now!r} s after {self._now!r} s")
        self._now = now
        if self._start is None:
            self._start = now

    # -- judging a Hello --------------------------------------------------------------------

    def mismatch(self, peer: Hello) -> Mismatch | None:
        """The first mismatch between ``peer`` and this side, or None if it is acceptable.

        A line names the local side's value first, then the remote's, so that both sides
        word a mismatch alike.
        """

        def both(verb: str, ours: object, theirs: object) -> str:
            if peer.role == self.role:
                return f"this side {verb} {ours}, the peer {verb} {theirs}"
            first, second = ((self.role, ours), (peer.role, theirs))[:: 1 if self.role == "local" else -1]
            return f"{first[0]} {verb} {first[1]}, {second[0]} {verb} {second[1]}"

        if peer.protocol != self.protocol_version:
            text = "protocol version mismatch: " + both("speaks", self.protocol_version, peer.protocol)
            return Mismatch(RefusalReason.VERSION, text)
        if peer.role == self.role:
            text = f"role mismatch: both sides are {self.role!r}; one must be 'local', the other 'remote'"
            return Mismatch(RefusalReason.ROLE, text)
        if peer.scenario != self.scenario:
            text = "scenario mismatch: " + both("runs", repr(self.scenario), repr(peer.scenario))
            return Mismatch(RefusalReason.SCENARIO, one_line(text))
        if peer.config_digest != self.config_digest:
            theirs = peer.config_values()
            if theirs is None:
                digests = both("has", self.config_digest[:4].hex(), peer.config_digest[:4].hex())
                text = f"config mismatch: digests differ ({digests}); the parameters were not sent"
            else:
                text = self._config_text(theirs)
            return Mismatch(RefusalReason.CONFIG, one_line(text))
        if self.requires is not None:
            missing = self.requires.violation(peer.capabilities)
            if missing is not None:
                text = f"capabilities out of range: {self.role} requires of the {peer.role} device {missing}"
                return Mismatch(RefusalReason.CAPABILITIES, text)
        return None

    def _config_text(self, theirs: dict[str, Any]) -> str:
        names = differing_parameters(self._config_values, theirs)
        if not names:
            return "config mismatch: the digests differ but no parameter value does (different encodings)"
        shown = ", ".join(n if n.isprintable() else repr(n) for n in names[:_MAX_NAMES])
        more = f" and {len(names) - _MAX_NAMES} more" if len(names) > _MAX_NAMES else ""
        return f"config mismatch in {len(names)} parameter(s): {shown}{more}"

    # -- driving -------------------------------------------------------------------------------

    def on_message(self, message: Message, now: float) -> bool:
        """Take ``message`` from the peer, received at ``now`` [s] (own clock); return
        whether it was a handshake message. Answers go out with the next :meth:`step`."""
        self._tick(now)
        if isinstance(message, Hello):
            self._on_hello(message)
        elif isinstance(message, Welcome):
            if message.echo == self.nonce and not self._ended():
                self._welcomed_by = message.nonce
        elif isinstance(message, Refusal):
            self._on_refusal(message)
        elif isinstance(message, Ping):
            if self._peer is not None and self._refusal is None:
                self._pongs.append((message.id, message.t0, now))
                if message.done:
                    self._peer_done = True
                    self._maybe_finish()
        elif isinstance(message, Pong):
            self._on_pong(message, now)
        else:
            return False
        return True

    def _on_hello(self, hello: Hello) -> None:
        if hello.nonce == self.nonce:
            return  # our own Hello, looped back
        if self._refusal is not None:
            if hello.nonce == self._refusal.echo:
                self._outbox.append(self._refusal)  # our Refusal was lost: say it again
            return
        if hello == self._peer:
            self._outbox.append(Welcome(hello.nonce, self.nonce))  # our Welcome was lost
            return
        if self._ended():
            return  # a stranger after the session is settled
        found = self.mismatch(hello)
        if found is not None:
            self._refusal = Refusal(found.reason, hello.nonce, found.text)
            self._outbox.append(self._refusal)
            self._fail(hello, self._refusal)
            return
        if self._peer is not None:  # the peer restarted: start over with it
            self._clock.clear()
            self._outstanding.clear()
            self._pongs.clear()
            self._peer_done = False
        self._peer = hello
        self._outbox.append(Welcome(hello.nonce, self.nonce))

    def _on_refusal(self, refusal: Refusal) -> None:
        if refusal.echo != self.nonce or self._ended():
            return
        self._fail(self._peer, refusal)

    def _on_pong(self, pong: Pong, now: float) -> None:
        t0 = self._outstanding.get(pong.id)
        if t0 is None or t0 != pong.t0 or self._peer is None:
            return
        del self._outstanding[pong.id]
        self._clock.add(ClockSample(t0, pong.t1, pong.t2, now))
        if pong.done:
            self._peer_done = True
        self._maybe_finish()

    def _fail(self, peer: Hello | None, refusal: Refusal) -> None:
        self._pending = HandshakeResult(
            False, peer, None, math.nan, math.nan, refusal, refusal.reason, refusal.text, len(self._clock)
        )

    def _maybe_finish(self) -> None:
        if self._ended() or not self._agreed() or not self._peer_done or len(self._clock) < self.pings:
            return
        estimate = self._clock.estimate()
        peer = self._peer
        if estimate is None or peer is None:
            return
        nonces = (self.nonce, peer.nonce) if self.role == "local" else (peer.nonce, self.nonce)
        self._pending = HandshakeResult(
            True, peer, nonces, estimate.offset, estimate.round_trip, samples=estimate.samples
        )
        # Tell the peer at once that this side is done, rather than at its next Ping.
        self._outbox.append(Ping(self._next_ping, self._now, True))
        self._next_ping = (self._next_ping + 1) & 0xFFFFFFFF

    def step(self, now: float) -> list[Message]:
        """Advance to ``now`` [s] (own clock); return the messages to send at ``now``."""
        self._tick(now)
        if not self._ended():
            self._advance(now)
        done = len(self._clock) >= self.pings
        out: list[Message] = [Pong(i, t0, t1, now, done) for i, t0, t1 in self._pongs]
        self._pongs.clear()
        out.extend(self._outbox)
        self._outbox.clear()
        if self._result is None and self._pending is not None:
            self._result = self._pending
        return out

    def _advance(self, now: float) -> None:
        assert self._start is not None
        if now - self._start >= self.timeout:
            self._pending = self._timeout_result()
            return
        if not self._agreed():
            if now - self._last_hello >= self.retry_interval:
                self._outbox.append(self.hello)
                self._hellos_sent += 1
                self._last_hello = now
            return
        collecting = len(self._clock) < self.pings
        if now - self._last_ping >= (self.ping_interval if collecting else self.retry_interval):
            pid = self._next_ping
            self._next_ping = (pid + 1) & 0xFFFFFFFF
            self._outstanding[pid] = now
            if len(self._outstanding) > _MAX_OUTSTANDING:
                del self._outstanding[next(iter(self._outstanding))]
            self._outbox.append(Ping(pid, now, not collecting))
            self._last_ping = now

    def _timeout_result(self) -> HandshakeResult:
        if self._peer is None and self._welcomed_by is None:
            what = f"no answer from the peer to {self._hellos_sent} Hello(s)"
        elif self._peer is None:
            what = "the peer welcomed this side's Hello but its own Hello never arrived"
        elif not self._agreed():
            what = "the peer's Hello arrived but the peer never welcomed this side's"
        elif len(self._clock) < self.pings:
            what = f"{len(self._clock)} of {self.pings} clock samples taken"
        else:
            what = "the peer never finished its clock samples"
        text = f"handshake timed out after {self.timeout:g} s as {self.role!r}: {what}"
        return HandshakeResult(
            False, self._peer, None, math.nan, math.nan, None, RefusalReason.TIMEOUT, text, len(self._clock)
        )
