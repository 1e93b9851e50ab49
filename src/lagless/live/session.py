"""Opening a live session over a pipe: the handshake, the session keys, the start instant.

:func:`open_session` runs, in order, before either side's loop starts:

1. the handshake of :mod:`lagless.link.handshake` (plain packets): protocol versions,
   roles, scenario, config digest, device capabilities, and the clock offset; a mismatch
   ends both sides with the same one line (:class:`~lagless.link.HandshakeError`);
2. with a pre-shared key, two sets of session keys from it and the handshake's nonces
   (HKDF-SHA256, :func:`~lagless.link.derive_session_keys`), one for the start agreement,
   one for the loop, so that no packet of one phase is ever accepted in the other;
3. the start agreement of :mod:`lagless.live.start`, sealed with the first set: the instant
   of tick 0, on this side's clock. It doubles as the key confirmation: a side that receives
   :data:`KEY_MISMATCH_PACKETS` packets failing authentication and none passing ends with a
   one-line :class:`~lagless.errors.LinkError` naming the key mismatch; the peer sees the
   same and ends too.

The handshake keeps answering its peer until the loop starts, so a peer whose last
handshake packet was lost can finish. Times are this side's :class:`SessionClock` [s].
Nothing is printed and no key is shown: keys are :class:`~lagless.link.SecretBytes`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from lagless.errors import DecodeError, LinkError
from lagless.link import (
    Capabilities,
    Handshake,
    HandshakeError,
    HandshakeResult,
    PacketOpener,
    PacketPipe,
    PacketSealer,
    SessionKeys,
    derive_session_keys,
    is_handshake_message,
)
from lagless.link.handshake import RefusalReason, decode_handshake
from lagless.live.start import StartAgreement
from lagless.messages import Message, StartSync, decode, encode

__all__ = ["KEY_MISMATCH_PACKETS", "LiveSession", "SessionClock", "open_session"]

KEY_MISMATCH_PACKETS = 3
"""Packets from the peer that fail authentication, with none passing, that prove a key mismatch."""

_POLL = 0.001  # [s] between two looks at the pipe
_LINGER = 0.3  # [s] a side that fails keeps answering, so that the peer learns why
_EARLY = 64  # sealed packets kept while the keys are not known yet


class SessionClock:
    """This side's clock: seconds since it was made (``time.perf_counter`` based)."""

    def __init__(self) -> None:
        self.epoch = time.perf_counter()

    def __call__(self) -> float:
        return time.perf_counter() - self.epoch

    def to_perf(self, t: float) -> float:
        """The ``time.perf_counter`` value of clock time ``t`` [s]."""
        return self.epoch + t


@dataclass(frozen=True)
class LiveSession:
    """What a side knows once the session is open.

    handshake: the handshake's result (peer, clock offset, round-trip delay)
    loop_keys: the session keys of the loop's packets (None: not authenticated)
    start: the instant of tick 0 on this side's clock [s]
    """

    handshake: HandshakeResult
    loop_keys: SessionKeys | None
    start: float


def _context(phase: str, hs: Handshake) -> bytes:
    return b"lagless live v1 " + phase.encode() + b" " + hs.scenario.encode() + b" " + hs.config_digest


class _Conversation:
    """The packets of the session's opening over one pipe: plain handshake messages, and
    StartSync messages, sealed when there are keys."""

    def __init__(self, pipe: PacketPipe, clock: SessionClock, handshake: Handshake) -> None:
        self.pipe = pipe
        self.clock = clock
        self.handshake = handshake
        self.sealer: PacketSealer | None = None
        self.opener: PacketOpener | None = None
        self.secure = False
        self._plain_seq = 0
        self._sealed_seq = 0
        self._early: list[bytes] = []  # sealed packets that came before the keys

    def send_plain(self, message: Message, now: float) -> None:
        self.pipe.send_bytes(encode(message, self._plain_seq, now), now)
        self._plain_seq += 1

    def send_start(self, message: StartSync, now: float) -> None:
        data = encode(message, self._sealed_seq, now)
        self._sealed_seq += 1
        self.pipe.send_bytes(self.sealer.seal(data) if self.sealer is not None else data, now)

    def pump(self, now: float) -> list[StartSync]:
        """Route what arrived: handshake messages to the handshake (and send its answers);
        return the StartSync messages (opened and checked, when secure)."""
        found: list[StartSync] = []
        hs = self.handshake
        arrived = self.pipe.receive_bytes(now)
        if self.opener is not None and self._early:
            arrived, self._early = self._early + arrived, []
        for data in arrived:
            try:
                packet = decode_handshake(data)
            except DecodeError:
                packet = None
            if packet is not None:
                if is_handshake_message(packet.message):
                    hs.on_message(packet.message, now)
                elif isinstance(packet.message, StartSync) and not self.secure:
                    found.append(packet.message)
                continue
            if self.opener is None:
                if len(self._early) < _EARLY:
                    self._early.append(data)  # the peer has its keys already: look again later
                continue
            inner = self.opener.open(data, now)
            if inner is None:
                continue
            try:
                message = decode(inner).message
            except DecodeError:
                continue
            if isinstance(message, StartSync):
                found.append(message)
        for message in hs.step(now):
            self.send_plain(message, now)
        return found


def open_session(
    pipe: PacketPipe,
    *,
    role: str,
    scenario: str,
    config: Mapping[str, Any],
    capabilities: Capabilities,
    psk: bytes | None,
    clock: SessionClock,
    stop: threading.Event,
    timeout: float = 10.0,
    ready_ahead: float = 0.02,
) -> LiveSession | None:
    """Open the session of ``role`` ("local" or "remote") over ``pipe`` (the module notes
    give the steps); returns ``ready_ahead`` [s] before tick 0 is due (wait for it with
    :meth:`lagless.live.pacing.PacedLoop.run`), or None if ``stop`` was set meanwhile.

    config: what both sides must agree on (the scenario's config and the session's own
        settings), compared by digest
    psk: the pre-shared key (None: unauthenticated, both sides must say so in ``config``)
    timeout: the handshake's, and again the start agreement's, limit [s]

    Raises :class:`~lagless.link.HandshakeError` or :class:`~lagless.errors.LinkError` with
    one line naming what failed.
    """
    hs = Handshake(role, scenario, dict(config), capabilities, timeout=timeout, retry_interval=0.1)
    talk = _Conversation(pipe, clock, hs)
    while hs.result is None:
        if stop.is_set():
            return None
        talk.pump(clock())
        time.sleep(_POLL)
    result = hs.result
    if not result.ok:
        if result.reason is not RefusalReason.TIMEOUT:
            _linger(talk, stop)
        raise HandshakeError(result.error, result.reason or RefusalReason.TIMEOUT)
    loop_keys = None
    if psk is not None:
        assert result.session_nonces is not None
        nonces = result.session_nonces
        start_keys = derive_session_keys(psk, *nonces, _context("start", hs))
        loop_keys = derive_session_keys(psk, *nonces, _context("loop", hs))
        send_key, receive_key = start_keys.for_side(role)
        talk.sealer = PacketSealer(send_key)
        talk.opener = PacketOpener(
            receive_key, max_age=2.0 + result.round_trip, clock_offset=result.clock_offset
        )
        talk.secure = True
    start = _agree_start(talk, role, result, stop, timeout, ready_ahead)
    if start is None:
        return None
    return LiveSession(result, loop_keys, start)


def _agree_start(
    talk: _Conversation,
    role: str,
    result: HandshakeResult,
    stop: threading.Event,
    timeout: float,
    ready_ahead: float,
) -> float | None:
    clock = talk.clock
    agreement = StartAgreement(role, result.clock_offset, result.round_trip)
    deadline = clock() + timeout
    while True:
        if stop.is_set():
            return None
        now = clock()
        for message in talk.pump(now):
            agreement.on_message(message, now)
        for message in agreement.step(now):
            talk.send_start(message, now)
        mismatch = _key_mismatch(talk.opener)
        if mismatch:
            _linger(talk, stop, agreement)  # so that the peer sees enough of it, too
            raise LinkError(mismatch)
        start = agreement.start
        if start is not None and now >= start - ready_ahead:
            return start
        if start is None and now > deadline:
            answer = "no authenticated answer" if talk.secure else "no answer"
            raise LinkError(f"no start agreement with the peer within {timeout:g} s ({answer} as {role!r})")
        time.sleep(_POLL)


def _key_mismatch(opener: PacketOpener | None) -> str:
    """The line naming a key mismatch, if the opener's counts prove one, else ""."""
    if opener is None:
        return ""
    st = opener.stats
    failed = st.forged + st.truncated
    if st.accepted == 0 and failed >= KEY_MISMATCH_PACKETS:
        return (
            f"key mismatch: {failed} packets from the peer failed authentication and none passed; "
            "both sides must use the same --key-file"
        )
    return ""


def _linger(talk: _Conversation, stop: threading.Event, agreement: StartAgreement | None = None) -> None:
    """Keep answering (and proposing) for a moment before ending."""
    clock = talk.clock
    end = clock() + _LINGER
    while (now := clock()) < end and not stop.is_set():
        talk.pump(now)
        if agreement is not None:
            for message in agreement.step(now):
                talk.send_start(message, now)
        time.sleep(_POLL)
