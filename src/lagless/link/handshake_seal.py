"""Sealing the handshake's messages when the sides share nothing yet but the pre-shared key.

The loop's keys come from both sides' fresh nonces (:mod:`lagless.link.keys`); the
handshake, which exchanges those nonces, cannot wait for them. A key from the pre-shared key
alone would be the same every session, and its AEAD nonces (the sequence numbers, from 0
each session) would repeat under it: two messages under one nonce give their XOR and the
authenticator's key away. So each handshake's sender draws a fresh 16-byte salt, seals
every message of that handshake under the key of that salt,

    key = HKDF-SHA256(psk, salt=salt, info=len|label|len|context)

(the label names the direction, local → remote or remote → local), with the cipher of
:mod:`lagless.link.auth`, and sends the salt in clear in front of each sealed packet::

    salt (16 bytes) | sealed packet (lagless.link.auth)

The receiver derives the key of each salt it meets and keeps the openers of the last
:data:`KEPT_SALTS` salts that opened a packet, each with its own replay window. A salt
reveals nothing; a stranger learns the packet sizes and times, and that a handshake is
under way.
"""

from __future__ import annotations

import secrets

from lagless.link.auth import AuthStats, PacketOpener, PacketSealer
from lagless.link.keys import KEY_SIZE, as_key, hkdf_sha256

__all__ = ["KEPT_SALTS", "SALT_SIZE", "HandshakeOpener", "HandshakeSealer"]

SALT_SIZE = 16
"""Bytes of a handshake salt."""
KEPT_SALTS = 8
"""Salts whose openers a :class:`HandshakeOpener` keeps (the oldest is dropped first)."""
_LABELS = {
    "local": b"lagless live v1 handshake local->remote",
    "remote": b"lagless live v1 handshake remote->local",
}
_ANY_AGE = 1e9  # [s]: no freshness check (the clocks are not compared yet)


def _key(psk: bytes, salt: bytes, sender: str, context: bytes) -> bytes:
    label = _LABELS[sender]
    info = len(label).to_bytes(2, "big") + label + len(context).to_bytes(2, "big") + context
    return hkdf_sha256(as_key(psk, "psk"), salt=salt, info=info, length=KEY_SIZE)


class HandshakeSealer:
    """Seals the handshake messages ``sender`` ("local" or "remote") sends, under a fresh salt.

    psk: the pre-shared key
    context: what the handshake is for (both sides must give the same)
    """

    def __init__(self, psk: bytes, sender: str, context: bytes) -> None:
        self.salt = secrets.token_bytes(SALT_SIZE)
        self._sealer = PacketSealer(_key(psk, self.salt, sender, context))

    def seal(self, packet: bytes) -> bytes:
        """``packet`` (a :func:`lagless.messages.encode` packet) sealed, salt in front."""
        return self.salt + self._sealer.seal(packet)


class HandshakeOpener:
    """Opens the handshake messages of the peer of ``receiver`` ("local" or "remote").

    psk, context: as the peer's :class:`HandshakeSealer`'s

    :attr:`stats` counts for every packet, whatever its salt (a packet too short to hold a
    salt counts as truncated).
    """

    def __init__(self, psk: bytes, receiver: str, context: bytes) -> None:
        self._psk = as_key(psk, "psk")
        self._sender = "remote" if receiver == "local" else "local"
        self._context = context
        self._openers: dict[bytes, PacketOpener] = {}
        self.stats = AuthStats()

    def open(self, data: bytes, now: float) -> bytes | None:
        """The inner packet of ``data``, or None if it does not open (counted); never raises."""
        if len(data) <= SALT_SIZE:
            self.stats.truncated += 1
            return None
        salt = bytes(data[:SALT_SIZE])
        opener = self._openers.get(salt)
        if opener is not None:
            return opener.open(data[SALT_SIZE:], now)
        opener = PacketOpener(
            _key(self._psk, salt, self._sender, self._context), max_age=_ANY_AGE, max_future=_ANY_AGE
        )
        opener.stats = self.stats
        inner = opener.open(data[SALT_SIZE:], now)
        if inner is not None:  # only a salt that opened a packet is kept
            if len(self._openers) >= KEPT_SALTS:
                del self._openers[next(iter(self._openers))]
            self._openers[salt] = opener
        return inner
