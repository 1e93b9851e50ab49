"""Sealing the handshake under the pre-shared key alone (lagless.link.handshake_seal): a fresh
salt per handshake, so that no AEAD nonce ever repeats under a key; only the key holder's
packets of the right direction open; replays within a salt are refused; garbage never
evicts a salt that opened."""

from __future__ import annotations

import os

from hypothesis import given
from hypothesis import strategies as st

from lagless.link import Capabilities
from lagless.link.handshake import Handshake, Hello, decode_handshake
from lagless.link.handshake_seal import KEPT_SALTS, SALT_SIZE, HandshakeOpener, HandshakeSealer
from lagless.messages import encode

PSK = bytes(range(64, 112))
CONFIG = {"wall_stiffness": 3000.0}
CAPS = Capabilities(3, (0.1, 0.1, 0.1), 10.0, 2000.0)
CONTEXT = b"test handshake"


def _hello_packet(seq: int = 0) -> bytes:
    hello = Handshake("local", "direct", CONFIG, CAPS, nonce=b"N" * 16).step(0.0)[0]
    assert isinstance(hello, Hello)
    return encode(hello, seq, 0.0)


def test_two_handshakes_never_seal_alike_and_both_open() -> None:
    packet = _hello_packet()
    first, second = (HandshakeSealer(PSK, "local", CONTEXT).seal(packet) for _ in range(2))
    assert first[:SALT_SIZE] != second[:SALT_SIZE]
    assert first[SALT_SIZE:] != second[SALT_SIZE:]  # same packet and sequence number, new key
    opener = HandshakeOpener(PSK, "remote", CONTEXT)
    for sealed in (first, second):
        inner = opener.open(sealed, 0.0)
        assert inner == packet and isinstance(decode_handshake(inner).message, Hello)
    assert opener.stats.accepted == 2
    assert b"N" * 16 in packet and b"N" * 16 not in first  # the nonce travels encrypted


def test_only_the_key_holders_packets_of_the_right_direction_open() -> None:
    sealed = HandshakeSealer(PSK, "local", CONTEXT).seal(_hello_packet())
    assert HandshakeOpener(bytes(48), "remote", CONTEXT).open(sealed, 0.0) is None  # another key
    assert HandshakeOpener(PSK, "local", CONTEXT).open(sealed, 0.0) is None  # reflected to its sender
    assert HandshakeOpener(PSK, "remote", b"other").open(sealed, 0.0) is None  # another context
    opener = HandshakeOpener(PSK, "remote", CONTEXT)
    flipped = bytearray(sealed)
    flipped[-1] ^= 1
    assert opener.open(bytes(flipped), 0.0) is None
    assert opener.open(sealed[:SALT_SIZE], 0.0) is None
    assert (opener.stats.forged, opener.stats.truncated, opener.stats.accepted) == (1, 1, 0)


def test_a_replay_within_a_salt_is_refused_and_garbage_evicts_no_salt() -> None:
    sealer = HandshakeSealer(PSK, "local", CONTEXT)
    sealed = sealer.seal(_hello_packet())
    opener = HandshakeOpener(PSK, "remote", CONTEXT)
    assert opener.open(sealed, 0.0) is not None
    for _ in range(4 * KEPT_SALTS):  # forged packets, each with a salt of its own
        assert opener.open(os.urandom(SALT_SIZE) + sealed[SALT_SIZE:], 0.0) is None
    assert opener.open(sealed, 0.0) is None  # still known: a replay
    assert opener.stats.replayed == 1
    assert opener.open(sealer.seal(_hello_packet(1)), 0.0) is not None


@given(st.binary(max_size=600))
def test_any_bytes_are_refused_without_an_exception(data: bytes) -> None:
    assert HandshakeOpener(PSK, "remote", CONTEXT).open(data, 0.0) is None
