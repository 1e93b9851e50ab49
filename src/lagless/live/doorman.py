"""The robot side's answer to operators it cannot take: one who comes while a session runs,
and one without a key when the robot side has one.

While the loop runs, the loop's endpoint hands the :class:`Doorman` what its keys did not
open (or, unauthenticated, the handshake messages that reached the loop). A Hello among them
that opens under the handshake's sealing (:mod:`lagless.link.handshake_seal`) and is not the
session's operator's is answered with a sealed :class:`~lagless.link.Refusal` (BUSY), so
that the late operator's side ends with one line; its packets never reach the running
session. An unauthenticated Hello at a keyed robot side gets the plain refusal of
:func:`plain_refusal`, as in the opening. Nothing else is acted on.

The doorman looks at one packet per :data:`LOOK_INTERVAL` at most, so a flood of packets the
loop rejects costs the loop one look per interval; a late operator retransmits its Hello,
so a skipped one costs it a retransmission.
"""

from __future__ import annotations

import math
from typing import Protocol

from lagless.errors import DecodeError
from lagless.link.handshake import Hello, Refusal, RefusalReason, decode_handshake
from lagless.link.handshake_seal import HandshakeOpener, HandshakeSealer
from lagless.messages import encode

__all__ = ["BUSY_TEXT", "LOOK_INTERVAL", "Doorman", "Sender", "plain_refusal"]

LOOK_INTERVAL = 0.02
"""The least time between two packets the doorman looks at [s]."""
BUSY_TEXT = "the robot side is in a session with another operator; try again when it has ended"
"""The line a late operator's side ends with."""


class Sender(Protocol):
    """Where the doorman sends its refusals: the session's pipe."""

    def send_bytes(self, data: bytes, t: float) -> None: ...


def plain_refusal(hello: Hello) -> Refusal:
    """A keyed robot side's refusal of an unauthenticated Hello: it names the mismatch that
    the operator's side can act on, and nothing the robot side holds."""
    text = "config mismatch in 1 parameter(s): live.authenticated (this side has a --key-file)"
    return Refusal(RefusalReason.CONFIG, hello.nonce, text)


class Doorman:
    """Refuses the operators who come while a session runs (see the module notes).

    pipe: the session's pipe (the refusals do not count in the loop's statistics)
    psk: the pre-shared key (None: an unauthenticated session)
    partner: the nonce of the session's operator's Hello, which is never refused
    context: the handshake's sealing context (the opening's)
    """

    def __init__(self, pipe: Sender, psk: bytes | None, partner: bytes, context: bytes) -> None:
        self.pipe = pipe
        self.partner = partner
        self.sealer = HandshakeSealer(psk, "remote", context) if psk is not None else None
        self.opener = HandshakeOpener(psk, "remote", context) if psk is not None else None
        self.refused = 0  # late operators' Hellos answered with a refusal
        self._seq = 0
        self._next_look = -math.inf

    def look(self, data: bytes, now: float) -> None:
        """``data``: a packet the loop did not accept, at session time ``now`` [s]."""
        if now < self._next_look:
            return
        self._next_look = now + LOOK_INTERVAL
        if self.opener is not None:
            inner = self.opener.open(data, now)
            if inner is not None:
                self._on_packet(inner, now, sealed=True)
                return
        self._on_packet(data, now, sealed=False)

    def on_hello(self, hello: Hello, now: float) -> None:
        """A Hello that reached an unauthenticated loop, at session time ``now`` [s]."""
        if now >= self._next_look:
            self._next_look = now + LOOK_INTERVAL
            self._refuse(hello, now, sealed=False)

    def _on_packet(self, data: bytes, now: float, *, sealed: bool) -> None:
        try:
            message = decode_handshake(data).message
        except DecodeError:
            return
        if isinstance(message, Hello):
            self._refuse(message, now, sealed=sealed)

    def _refuse(self, hello: Hello, now: float, *, sealed: bool) -> None:
        if hello.nonce == self.partner or hello.role != "local":
            return
        if sealed or self.sealer is None:
            refusal = Refusal(RefusalReason.BUSY, hello.nonce, BUSY_TEXT)
        else:
            refusal = plain_refusal(hello)
        data = encode(refusal, self._seq, now)
        self._seq += 1
        self.pipe.send_bytes(self.sealer.seal(data) if sealed and self.sealer is not None else data, now)
        self.refused += 1
