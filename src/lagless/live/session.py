"""Opening a live session over a pipe: the handshake, the session keys, the start instant.

:func:`open_session` runs, in order, before either side's loop starts:

1. the handshake of :mod:`lagless.link.handshake`: protocol versions, roles, scenario,
   config digest, device capabilities, and the clock offset; a mismatch ends the
   operator's side with one line (:class:`~lagless.link.HandshakeError`). With a
   pre-shared key every handshake message is sealed under it (ChaCha20-Poly1305 under a
   fresh salt per handshake, :mod:`lagless.link.handshake_seal`): a message that fails is
   dropped and counted, never acted on or printed, so a stranger can neither read the
   config nor refuse, answer or steer the session. The robot side cannot tell a peer with
   another key from a stranger, so it does not end on such messages; it answers a plain
   (unauthenticated) Hello with a plain refusal naming the mismatch, for that operator's
   side to end with;
2. with a pre-shared key, two sets of session keys from it and the handshake's nonces
   (HKDF-SHA256, :func:`~lagless.link.derive_session_keys`), one for the start agreement,
   one for the loop, so that no packet of one phase is ever accepted in the other;
3. the start agreement of :mod:`lagless.live.start`, sealed with the first set: the instant
   of tick 0, on this side's clock. It doubles as the key confirmation: the operator's side,
   receiving :data:`KEY_MISMATCH_PACKETS` packets (handshake or start) that fail
   authentication over :data:`KEY_MISMATCH_TIME` and none that passes, ends with a one-line
   :class:`~lagless.errors.LinkError` naming the key mismatch; the robot side, which cannot
   tell such a peer from a stranger, does not end on it.

The robot side waits for a valid operator: an attempt that fails for any reason is begun
afresh, until the robot side's own wait is over (:func:`open_session`); while its loop runs,
its :class:`~lagless.live.doorman.Doorman` refuses any other operator. The handshake keeps
answering its peer until the loop starts, so a peer whose last handshake packet was lost
can finish. Times are this side's :class:`SessionClock` [s].
Nothing is printed and no key is shown: keys are :class:`~lagless.link.SecretBytes`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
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
from lagless.link.handshake import Hello, RefusalReason, decode_handshake
from lagless.link.handshake_seal import HandshakeOpener, HandshakeSealer
from lagless.live.doorman import Doorman, plain_refusal
from lagless.live.start import StartAgreement
from lagless.messages import Message, Packet, StartSync, decode, encode

__all__ = ["KEY_MISMATCH_PACKETS", "KEY_MISMATCH_TIME", "LiveSession", "SessionClock", "open_session"]

KEY_MISMATCH_PACKETS = 3
"""Packets from the peer that fail authentication, with none passing, that prove a key mismatch."""
KEY_MISMATCH_TIME = 1.0
"""How long [s] from the first failed packet, with none passing, before a key mismatch is
concluded: a robot side in a session with another operator sends its loop's packets (which
fail) at once, and its sealed refusal within a few tens of milliseconds."""

_POLL = 0.001  # [s] between two looks at the pipe
_HANDSHAKE_CONTEXT = b"lagless live v1 handshake"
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
    rejected: packets of the opening that no key opened (a stranger's, or a peer's with
        another key), dropped
    plain_hellos: unauthenticated Hellos that a keyed side refused
    doorman: the robot side's :class:`~lagless.live.doorman.Doorman`, which refuses the
        operators who come while the session runs (None on the operator's side)
    """

    handshake: HandshakeResult
    loop_keys: SessionKeys | None
    start: float
    rejected: int = 0
    plain_hellos: int = 0
    doorman: Doorman | None = None


def _context(phase: str, hs: Handshake) -> bytes:
    return b"lagless live v1 " + phase.encode() + b" " + hs.scenario.encode() + b" " + hs.config_digest


class _Conversation:
    """The packets of the session's opening over one pipe: handshake messages (sealed under
    the pre-shared key, :mod:`lagless.link.handshake_seal`, when there is one), and
    StartSync messages, sealed with the start keys when there are keys.

    rejected, plain_hellos: the counts of an earlier attempt to carry on from
    """

    def __init__(
        self,
        pipe: PacketPipe,
        clock: SessionClock,
        handshake: Handshake,
        psk: bytes | None,
        role: str,
        rejected: int = 0,
        plain_hellos: int = 0,
    ) -> None:
        self.pipe = pipe
        self.clock = clock
        self.handshake = handshake
        self.role = role
        self.sealer: PacketSealer | None = None
        self.opener: PacketOpener | None = None
        self.hs_sealer: HandshakeSealer | None = None
        self.hs_opener: HandshakeOpener | None = None
        if psk is not None:
            self.hs_sealer = HandshakeSealer(psk, role, _HANDSHAKE_CONTEXT)
            self.hs_opener = HandshakeOpener(psk, role, _HANDSHAKE_CONTEXT)
        self.rejected = rejected  # packets that no key opened and that were not a plain handshake
        self.plain_hellos = plain_hellos  # unauthenticated Hellos a keyed side answered with a refusal
        self.secure = False
        self.first_failure: float | None = None  # when the first packet failed authentication [s]
        self._plain_seq = 0
        self._sealed_seq = 0
        self.early: list[bytes] = []  # packets that may be sealed with keys not known yet

    def send_plain(self, message: Message, now: float) -> None:
        """Send a handshake message: sealed under the pre-shared key, if there is one."""
        data = encode(message, self._plain_seq, now)
        self._plain_seq += 1
        self.pipe.send_bytes(self.hs_sealer.seal(data) if self.hs_sealer is not None else data, now)

    def _answer_plain_hello(self, hello: Hello, now: float) -> None:
        """A keyed side's answer to an unauthenticated Hello: a plain refusal naming the
        mismatch (the operator's side ends with it); nothing else follows from it."""
        self.plain_hellos += 1
        self.pipe.send_bytes(encode(plain_refusal(hello), 0, now), now)

    def _open_handshake(self, data: bytes, now: float) -> Packet | None:
        """The handshake packet in ``data`` (opened under the pre-shared key when there is
        one), or None."""
        if self.hs_opener is not None:
            inner = self.hs_opener.open(data, now)
            if inner is None:
                return None
            data = inner
        try:
            return decode_handshake(data)
        except DecodeError:
            return None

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
        if self.opener is not None and self.early:
            arrived, self.early = self.early + arrived, []
        for data in arrived:
            packet = self._open_handshake(data, now)
            if packet is not None:
                if is_handshake_message(packet.message):
                    hs.on_message(packet.message, now)
                elif isinstance(packet.message, StartSync) and not self.secure:
                    found.append(packet.message)
                continue
            if self.hs_opener is not None:
                try:
                    plain = decode_handshake(data)
                except DecodeError:
                    plain = None
                if plain is not None and isinstance(plain.message, Hello):
                    self._answer_plain_hello(plain.message, now)  # an --insecure operator
                    continue
            if self.opener is None:
                if len(self.early) < _EARLY:
                    self.early.append(data)  # the peer has its keys already: look again later
                else:
                    self.rejected += 1
                continue
            inner = self.opener.open(data, now)
            if inner is None:
                self.rejected += 1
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


class _WaitOver(Exception):
    """The robot side's wait for an operator is over."""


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
    wait_until: float | None = None,
    log: Callable[[str], None] | None = None,
) -> LiveSession | None:
    """Open the session of ``role`` ("local" or "remote") over ``pipe`` (the module notes
    give the steps); returns ``ready_ahead`` [s] before tick 0 is due (wait for it with
    :meth:`lagless.live.pacing.PacedLoop.run`), or None if ``stop`` was set meanwhile.

    config: what both sides must agree on (the scenario's config and the session's own
        settings), compared by digest
    psk: the pre-shared key (None: unauthenticated, both sides must say so in ``config``)
    timeout: the handshake's, and again the start agreement's, limit [s]

    The operator's side ("local") makes one attempt; a failure raises
    :class:`~lagless.link.HandshakeError` or :class:`~lagless.errors.LinkError` with one
    line naming it. The robot side ("remote") keeps waiting for a valid operator: an attempt
    that fails (no answer, a peer that stops halfway, a Hello it refuses, no authenticated
    start) is said in one line to ``log`` (a line once, however often it repeats) and
    begun afresh, with a new nonce, until ``clock`` reads ``wait_until`` [s] (None: until
    ``stop``); then a :class:`~lagless.errors.LinkError` names the last failure.
    """

    def new_handshake() -> Handshake:  # a fresh nonce each time
        return Handshake(role, scenario, dict(config), capabilities, timeout=timeout, retry_interval=0.1)

    if role != "remote":
        talk = _Conversation(pipe, clock, new_handshake(), psk, role)
        return _attempt(talk, psk, stop, timeout, ready_ahead, math.inf)
    give_up = math.inf if wait_until is None else wait_until
    last = ""
    rejected = plain_hellos = 0
    while True:
        talk = _Conversation(pipe, clock, new_handshake(), psk, role, rejected, plain_hellos)
        try:
            return _attempt(talk, psk, stop, timeout, ready_ahead, give_up)
        except _WaitOver:
            why = f"; the last attempt: {last}" if last else ""
            raise LinkError(f"no operator opened a session within {give_up:g} s{why}") from None
        except LinkError as failed:  # a HandshakeError too
            if str(failed) != last and log is not None:
                log(f"lagless serve remote: an opening failed ({failed}); waiting for an operator")
            last = str(failed)
        # what waited for keys that never came was a stranger's (or a failed peer's): rejected
        rejected, plain_hellos = talk.rejected + len(talk.early), talk.plain_hellos


def _attempt(
    talk: _Conversation,
    psk: bytes | None,
    stop: threading.Event,
    timeout: float,
    ready_ahead: float,
    give_up: float,
) -> LiveSession | None:
    """One attempt at the opening; raises :class:`_WaitOver` at clock time ``give_up`` [s]."""
    hs, role, clock = talk.handshake, talk.role, talk.clock
    while hs.result is None:
        if stop.is_set():
            return None
        if clock() > give_up:
            raise _WaitOver
        talk.pump(clock())
        mismatch = _key_mismatch(talk, talk.hs_opener, "handshake packets")
        if mismatch:
            raise LinkError(mismatch)
        time.sleep(_POLL)
    result = hs.result
    if not result.ok:
        if result.reason is not RefusalReason.TIMEOUT and role == "local":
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
        talk.first_failure = None  # the start keys' failures count afresh
    start = _agree_start(talk, role, result, stop, timeout, ready_ahead, give_up)
    if start is None:
        return None
    doorman = None
    if role == "remote":
        assert result.peer is not None
        doorman = Doorman(talk.pipe, psk, result.peer.nonce, _HANDSHAKE_CONTEXT)
    return LiveSession(result, loop_keys, start, talk.rejected, talk.plain_hellos, doorman)


def _agree_start(
    talk: _Conversation,
    role: str,
    result: HandshakeResult,
    stop: threading.Event,
    timeout: float,
    ready_ahead: float,
    give_up: float,
) -> float | None:
    clock = talk.clock
    agreement = StartAgreement(role, result.clock_offset, result.round_trip)
    deadline = clock() + timeout
    while True:
        if stop.is_set():
            return None
        now = clock()
        if now > give_up:
            raise _WaitOver
        for message in talk.pump(now):
            agreement.on_message(message, now)
        for message in agreement.step(now):
            talk.send_start(message, now)
        mismatch = _key_mismatch(talk, talk.opener, "packets")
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


def _key_mismatch(talk: _Conversation, opener: PacketOpener | HandshakeOpener | None, what: str) -> str:
    """The line naming a key mismatch, if ``opener``'s counts prove one (``what`` packets
    from the peer failed authentication for :data:`KEY_MISMATCH_TIME`, none passed), else "".
    Only the operator's side ends on it: the robot side cannot tell a peer with another key
    from a stranger."""
    if opener is None or talk.role != "local":
        return ""
    st = opener.stats
    failed = st.forged + st.truncated
    if st.accepted or not failed:
        return ""
    now = talk.clock()
    if talk.first_failure is None:
        talk.first_failure = now
    if failed >= KEY_MISMATCH_PACKETS and now - talk.first_failure >= KEY_MISMATCH_TIME:
        return (
            f"key mismatch: {failed} {what} from the peer failed authentication and none passed; "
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
