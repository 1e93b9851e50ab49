"""The robot side's doorman (lagless.live.doorman): a late operator's sealed Hello gets a
sealed BUSY refusal that its side opens; the session's operator, garbage, other handshake
messages and a flood get nothing; an unauthenticated Hello at a keyed side gets the plain
refusal naming the missing key."""

from __future__ import annotations

import os

from lagless.link import Capabilities
from lagless.link.handshake import Handshake, Hello, Ping, Refusal, RefusalReason, decode_handshake
from lagless.link.handshake_seal import HandshakeOpener, HandshakeSealer
from lagless.live.doorman import BUSY_TEXT, LOOK_INTERVAL, Doorman
from lagless.messages import encode

PSK = bytes(range(64, 112))
CAPS = Capabilities(3, (0.1, 0.1, 0.1), 10.0, 2000.0)
CONTEXT = b"lagless live v1 handshake"


class _Wire:
    """A pipe that keeps what is sent."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def send_bytes(self, data: bytes, t: float) -> None:
        self.sent.append(data)


def _hello(nonce: bytes) -> Hello:
    hello = Handshake("local", "direct", {"a": 1}, CAPS, nonce=nonce).step(0.0)[0]
    assert isinstance(hello, Hello)
    return hello


def test_a_late_operator_is_refused_in_its_own_sealed_words() -> None:
    wire = _Wire()
    doorman = Doorman(wire, PSK, partner=b"P" * 16, context=CONTEXT)
    late = HandshakeSealer(PSK, "local", CONTEXT)
    doorman.look(late.seal(encode(_hello(b"L" * 16), 0, 0.0)), 1.0)
    assert doorman.refused == 1 and len(wire.sent) == 1
    inner = HandshakeOpener(PSK, "local", CONTEXT).open(wire.sent[0], 0.0)  # the late side opens it
    assert inner is not None
    refusal = decode_handshake(inner).message
    assert refusal == Refusal(RefusalReason.BUSY, b"L" * 16, BUSY_TEXT)


def test_the_partner_garbage_and_other_messages_get_nothing() -> None:
    wire = _Wire()
    doorman = Doorman(wire, PSK, partner=b"P" * 16, context=CONTEXT)
    sealer = HandshakeSealer(PSK, "local", CONTEXT)
    now = 0.0
    for k, data in enumerate(
        (
            sealer.seal(encode(_hello(b"P" * 16), 0, 0.0)),  # the session's own operator
            sealer.seal(encode(Ping(1, 0.0, False), 1, 0.0)),
            os.urandom(300),
            HandshakeSealer(bytes(48), "local", CONTEXT).seal(encode(_hello(b"X" * 16), 0, 0.0)),
        )
    ):
        now = k * LOOK_INTERVAL
        doorman.look(data, now)
    assert wire.sent == [] and doorman.refused == 0


def test_a_flood_costs_one_look_per_interval() -> None:
    wire = _Wire()
    doorman = Doorman(wire, PSK, partner=b"P" * 16, context=CONTEXT)
    sealer = HandshakeSealer(PSK, "local", CONTEXT)
    for k in range(100):  # 100 Hellos of late operators within one interval
        doorman.look(sealer.seal(encode(_hello(bytes([k]) * 16), k, 0.0)), 0.5 * LOOK_INTERVAL * k / 100)
    assert doorman.refused == 1


def test_an_unauthenticated_hello_gets_the_plain_refusal() -> None:
    wire = _Wire()
    doorman = Doorman(wire, PSK, partner=b"P" * 16, context=CONTEXT)
    doorman.look(encode(_hello(b"L" * 16), 0, 0.0), 0.0)
    refusal = decode_handshake(wire.sent[0]).message  # plain: the operator's side has no key
    assert isinstance(refusal, Refusal) and refusal.reason is RefusalReason.CONFIG
    assert "live.authenticated" in refusal.text
    open_doorman = Doorman(wire, None, partner=b"P" * 16, context=CONTEXT)
    open_doorman.on_hello(_hello(b"M" * 16), 0.0)
    busy = decode_handshake(wire.sent[1]).message
    assert isinstance(busy, Refusal) and busy.reason is RefusalReason.BUSY
