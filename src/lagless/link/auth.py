"""Secrecy, authentication and integrity of every packet: an AEAD seal, a replay window, a
freshness check.

A :mod:`lagless.messages` packet (header, payload, CRC-32) is sealed with one of two
ciphers (:data:`CIPHERS`):

* ``chacha20-poly1305`` (the default): the whole packet encrypted and authenticated with
  ChaCha20-Poly1305 (RFC 8439, from the ``cryptography`` package), under the direction's
  key, the 96-bit nonce the packet's sequence number (which never repeats under one key),
  after a clear prefix that the tag also covers::

      prefix = seq (4 bytes) || send time (8 bytes)
      sealed = prefix || ChaCha20-Poly1305(key, nonce = 0^8 || seq, packet, aad = prefix)

  A peer without the key learns the packet's size and timing (its send time, which the
  receiving end's emulation reads before opening, :func:`clear_send_time`) and the
  sequence number (a counter), nothing else: not the message type or any value.
* ``hmac-sha256`` (authentication only, the baseline, readable by anyone on the path)::

      sealed = packet || HMAC-SHA256(direction key, packet)[:tag_size]

Either tag covers the whole packet, header included, so the sequence number and the send
time that the replay and freshness checks read are authenticated. Tags are 16 bytes
(Poly1305's; HMAC-SHA256 truncated to 128 bits, as RFC 2104 sec. 5 and NIST SP 800-107
allow): a forged packet passes with probability about 2^-128 per try.

:class:`PacketOpener` checks, in this order, each rejection counted in :class:`AuthStats`:

1. length: shorter than a header, a CRC and a tag (and the clear counter) → ``truncated``;
2. tag, in constant time (:func:`hmac.compare_digest`, or the AEAD's own check while it
   decrypts), before any byte is parsed → ``forged``;
3. sequence number against a sliding bitmap window (as IPsec's, RFC 4303 sec. 3.4.3): seen
   already, or older than the window → ``replayed``;
4. send time against the receiver's clock: older than ``max_age`` or further than
   ``max_future`` ahead → ``stale``.

Keys (:mod:`lagless.link.keys`, re-exported here): a pre-shared key (:func:`load_key_file`)
and the two nonces of a handshake give one session key per direction with HKDF-SHA256
(RFC 5869, :func:`derive_session_keys`), so a packet reflected back to its sender fails the
tag check. Every key is a :class:`SecretBytes`, whose repr and str hide it; sealers and
openers keep no key at all, only HMAC states.

:class:`AuthenticatedEndpoint` is an :class:`~lagless.link.Endpoint` over a byte carrier
(a :class:`~lagless.link.pipe.PacketPipe`; a :class:`~lagless.link.SimulatedEndpoint` gives
its own), so the sides' code does not change. Nothing here depends on a transport.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

from cryptography.exceptions import InvalidTag
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305

from lagless.errors import ConfigError, DecodeError, LinkError
from lagless.link.keys import (
    KEY_SIZE,
    MIN_KEY_SIZE,
    MIN_NONCE_SIZE,
    SIDES,
    SecretBytes,
    SessionKeys,
    as_key,
    derive_session_key,
    derive_session_keys,
    hkdf_sha256,
    load_key_file,
    new_nonce,
)
from lagless.link.pipe import PacketPipe
from lagless.link.simulated import SimulatedEndpoint
from lagless.link.stats import ChannelStats
from lagless.messages import OVERHEAD, Message, Packet, decode, encode, peek_header

__all__ = [
    "CIPHERS",
    "DEFAULT_CIPHER",
    "DEFAULT_WINDOW",
    "KEY_SIZE",
    "MIN_KEY_SIZE",
    "MIN_NONCE_SIZE",
    "SIDES",
    "TAG_SIZE",
    "AuthStats",
    "AuthenticatedEndpoint",
    "PacketOpener",
    "PacketSealer",
    "ReplayWindow",
    "SecretBytes",
    "SessionKeys",
    "clear_send_time",
    "derive_session_key",
    "derive_session_keys",
    "hkdf_sha256",
    "load_key_file",
    "new_nonce",
]

TAG_SIZE = 16
"""The default tag size [bytes]: Poly1305's, and HMAC-SHA256 truncated to 128 bits."""
CIPHERS = ("chacha20-poly1305", "hmac-sha256")
"""The seals: encrypted and authenticated, or authenticated only (the baseline)."""
DEFAULT_CIPHER = "chacha20-poly1305"
_PREFIX = struct.Struct("<Id")  # the clear sequence number and send time of an AEAD seal
_COUNTER = _PREFIX.size  # the clear prefix's size [bytes]
DEFAULT_WINDOW = 1024
"""The default replay window [packets]: about 1 s of reordering at 1 kHz."""

_MAX_WINDOW = 1 << 16
_HASH_BLOCK = 64  # SHA-256 block size [bytes]


# -- tags ------------------------------------------------------------------------------------


class _HmacSha256:
    """HMAC-SHA256 (RFC 2104) with the key's inner and outer hash states computed once: each tag
    then costs two state copies instead of re-hashing the padded key (about half of
    :func:`hmac.digest`'s cost on a 100-byte packet). Keeps no key."""

    __slots__ = ("_inner", "_outer")

    def __init__(self, key: bytes) -> None:
        if len(key) > _HASH_BLOCK:
            key = hashlib.sha256(key).digest()
        key = key.ljust(_HASH_BLOCK, b"\0")
        self._inner = hashlib.sha256(bytes(b ^ 0x36 for b in key))
        self._outer = hashlib.sha256(bytes(b ^ 0x5C for b in key))

    def digest(self, data: bytes) -> bytes:
        inner = self._inner.copy()
        inner.update(data)
        outer = self._outer.copy()
        outer.update(inner.digest())
        return outer.digest()

    def __repr__(self) -> str:
        return "_HmacSha256(<key hidden>)"


def _tag_size(tag_size: object, cipher: str) -> int:
    if cipher not in CIPHERS:
        raise ConfigError(f"cipher must be one of {', '.join(CIPHERS)}, got {cipher!r}")
    if not (isinstance(tag_size, int) and not isinstance(tag_size, bool) and 16 <= tag_size <= 32):
        raise ConfigError(f"tag_size must be an integer in 16..32 bytes, got {tag_size!r}")
    if cipher != "hmac-sha256" and tag_size != TAG_SIZE:
        raise ConfigError(f"{cipher}'s tag is {TAG_SIZE} bytes, got tag_size={tag_size!r}")
    return tag_size


def _nonce(prefix: bytes) -> bytes:
    """The 96-bit AEAD nonce of a packet: its 4-byte sequence number, zero-padded."""
    return bytes(8) + prefix[:4]


def clear_send_time(sealed: bytes) -> float:
    """The send time [s] in the clear prefix of a ChaCha20-Poly1305-sealed packet (not yet
    authenticated: only for timing, such as holding a packet until its send time).

    Raises :class:`~lagless.errors.DecodeError` for bytes too short to hold a prefix."""
    if len(sealed) < _PREFIX.size:
        raise DecodeError(f"{len(sealed)} bytes cannot hold a seal's {_PREFIX.size}-byte prefix")
    send_time: float = _PREFIX.unpack_from(sealed)[1]
    return send_time


def _aead(key: bytes) -> ChaCha20Poly1305:
    k = as_key(key, "key")
    return ChaCha20Poly1305(hashlib.sha256(b"lagless aead" + k).digest() if len(k) != 32 else k)


class PacketSealer:
    """Seals each outgoing packet (see the module notes).

    key: this direction's session key (at least 32 bytes)
    tag_size: bytes of the tag: 16 (default); with ``hmac-sha256``, 16 to 32 bytes of it kept
    cipher: one of :data:`CIPHERS` (default ``chacha20-poly1305``); the opener must use the same

    The sealer refuses a packet whose sequence number does not exceed the last one sealed
    (:class:`~lagless.errors.LinkError`): the sequence number is the replay counter, so it must
    never repeat under one key; after 2^32 packets (49.7 days at 1 kHz) a new handshake is needed.
    """

    __slots__ = ("_aead", "_last_seq", "_mac", "_tag_size", "cipher", "sealed")

    def __init__(self, key: bytes, *, tag_size: int = TAG_SIZE, cipher: str = DEFAULT_CIPHER) -> None:
        self._tag_size = _tag_size(tag_size, cipher)
        self.cipher = cipher
        self._mac = _HmacSha256(as_key(key, "key")) if cipher == "hmac-sha256" else None
        self._aead = _aead(key) if cipher == "chacha20-poly1305" else None
        self._last_seq = -1
        self.sealed = 0

    @property
    def tag_size(self) -> int:
        """Bytes the sealer adds to each packet (the clear counter included)."""
        return self._tag_size + (_COUNTER if self._aead is not None else 0)

    def seal(self, packet: bytes) -> bytes:
        """``packet`` (a :func:`lagless.messages.encode` packet) with its tag appended."""
        if len(packet) < OVERHEAD:
            raise LinkError(f"cannot seal {len(packet)} bytes: a packet has at least {OVERHEAD}")
        seq = peek_header(packet)[0]
        if seq <= self._last_seq:
            raise LinkError(
                f"sequence number {seq} does not exceed the last sealed ({self._last_seq}); "
                "a sequence number must never repeat under one key (after 2**32 packets, re-key)"
            )
        self._last_seq = seq
        self.sealed += 1
        if self._aead is not None:
            prefix = _PREFIX.pack(seq, peek_header(packet)[1])
            return prefix + self._aead.encrypt(_nonce(prefix), packet, prefix)
        assert self._mac is not None
        return packet + self._mac.digest(packet)[: self._tag_size]

    def __repr__(self) -> str:
        return (
            f"PacketSealer(key=<hidden>, cipher={self.cipher}, tag_size={self._tag_size}, "
            f"sealed={self.sealed})"
        )


@dataclass(slots=True)
class AuthStats:
    """Counts of what a :class:`PacketOpener` did with each packet, one reason per packet.

    forged: the tag did not verify (corrupted, forged, wrong key, reflected, cut short)
    replayed: a sequence number seen already or older than the replay window
    stale: a send time older than ``max_age`` or further than ``max_future`` ahead
    truncated: shorter than a header, a CRC and a tag
    accepted: passed every check
    """

    forged: int = 0
    replayed: int = 0
    stale: int = 0
    truncated: int = 0
    accepted: int = 0

    @property
    def rejected(self) -> int:
        """Packets rejected, all reasons together."""
        return self.forged + self.replayed + self.stale + self.truncated

    def counters(self) -> dict[str, int]:
        """Every counter, by name."""
        return {
            "forged": self.forged,
            "replayed": self.replayed,
            "stale": self.stale,
            "truncated": self.truncated,
            "accepted": self.accepted,
        }


class ReplayWindow:
    """The sequence numbers accepted so far, as a sliding bitmap (RFC 4303 sec. 3.4.3).

    size: how many sequence numbers below the highest accepted one are still tracked [packets];
        anything older is refused as a replay
    """

    __slots__ = ("_bits", "_mask", "_top", "size")

    def __init__(self, size: int = DEFAULT_WINDOW) -> None:
        if not (isinstance(size, int) and not isinstance(size, bool) and 1 <= size <= _MAX_WINDOW):
            raise ConfigError(f"window must be an integer in 1..{_MAX_WINDOW} packets, got {size!r}")
        self.size = size
        self._mask = (1 << size) - 1
        self._top = -1  # the highest accepted sequence number; bit i of _bits is _top - i
        self._bits = 0

    @property
    def highest(self) -> int:
        """The highest sequence number accepted, -1 before the first."""
        return self._top

    def check(self, seq: int) -> bool:
        """Whether ``seq`` is new: above the highest, or inside the window and not seen."""
        back = self._top - seq
        if back < 0:
            return True
        return back < self.size and not (self._bits >> back) & 1

    def mark(self, seq: int) -> None:
        """Record ``seq`` as accepted (call only after :meth:`check` said it is new)."""
        back = self._top - seq
        if back < 0:
            shift = -back
            self._bits = ((self._bits << shift) | 1) & self._mask if shift < self.size else 1
            self._top = seq
        else:
            self._bits |= 1 << back


def _seconds(value: object, what: str, bound: str) -> float:
    """``value`` as a float of seconds if it is finite and ``bound`` (">0", ">=0" or "") holds."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok and bound:
        ok = value > 0 if bound == ">0" else value >= 0  # type: ignore[operator]
    if not ok:
        where = {">0": " > 0", ">=0": " >= 0"}.get(bound, "")
        raise ConfigError(f"{what} must be a finite number of seconds{where}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


class PacketOpener:
    """Checks each incoming sealed packet and returns the inner packet, or None.

    key: the session key of the direction this side receives (at least 32 bytes)
    max_age: the oldest send time accepted, relative to the receiver's clock [s]; it must
        exceed the link's largest one-way delay plus jitter plus the clock offset's error
    max_future: how far ahead of the receiver's clock a send time may be [s] (the clock
        offset's error; default 0.1 s)
    window: the replay window [packets] (default 1024)
    clock_offset: the sender's clock minus the receiver's clock [s], as the handshake measured
        it; settable at any time (default 0: one clock)
    tag_size, cipher: as the sealer's

    A send time ``s`` on the sender's clock is ``s - clock_offset`` on the receiver's, so a
    packet opened at ``now`` is ``age = now + clock_offset - s`` old; it is accepted when
    ``-max_future <= age <= max_age``. A rejected packet never moves the replay window.
    """

    __slots__ = (
        "_aead",
        "_clock_offset",
        "_mac",
        "_max_age",
        "_max_future",
        "_min_size",
        "_tag_size",
        "_window",
        "cipher",
        "stats",
    )

    def __init__(
        self,
        key: bytes,
        *,
        max_age: float,
        max_future: float = 0.1,
        window: int = DEFAULT_WINDOW,
        clock_offset: float = 0.0,
        tag_size: int = TAG_SIZE,
        cipher: str = DEFAULT_CIPHER,
    ) -> None:
        self._tag_size = _tag_size(tag_size, cipher)
        self.cipher = cipher
        self._mac = _HmacSha256(as_key(key, "key")) if cipher == "hmac-sha256" else None
        self._aead = _aead(key) if cipher == "chacha20-poly1305" else None
        self._min_size = OVERHEAD + self._tag_size + (_COUNTER if self._aead is not None else 0)
        self._max_age = _seconds(max_age, "max_age", ">0")
        self._max_future = _seconds(max_future, "max_future", ">=0")
        self._clock_offset = _seconds(clock_offset, "clock_offset", "")
        self._window = ReplayWindow(window)
        self.stats = AuthStats()

    @property
    def clock_offset(self) -> float:
        """The sender's clock minus the receiver's clock [s]."""
        return self._clock_offset

    @clock_offset.setter
    def clock_offset(self, value: float) -> None:
        self._clock_offset = _seconds(value, "clock_offset", "")

    @property
    def window(self) -> ReplayWindow:
        """The replay window (read it; do not mark in it)."""
        return self._window

    def open(self, data: bytes, now: float) -> bytes | None:
        """The inner packet of ``data`` (for :func:`lagless.messages.decode`), or None if any
        check fails (counted in :attr:`stats`); ``now`` is the receiver's clock [s]. Never raises
        for any bytes."""
        st = self.stats
        n = len(data)
        if n < self._min_size:
            st.truncated += 1
            return None
        if self._aead is not None:
            prefix = bytes(data[:_COUNTER])
            try:
                packet = self._aead.decrypt(_nonce(prefix), bytes(data[_COUNTER:]), prefix)
            except InvalidTag:
                st.forged += 1
                return None
            seq, send_time = peek_header(packet)
            # a sender seals the header's own values in the prefix: nothing else passes the tag
            if prefix != _PREFIX.pack(seq, send_time):
                st.forged += 1
                return None
        else:
            assert self._mac is not None
            end = n - self._tag_size
            packet = bytes(data[:end])
            if not hmac.compare_digest(self._mac.digest(packet)[: self._tag_size], data[end:]):
                st.forged += 1
                return None
            seq, send_time = peek_header(packet)
        # Authenticated from here on: the header is the sender's own.
        window = self._window
        if not window.check(seq):
            st.replayed += 1
            return None
        age = now + self._clock_offset - send_time
        if not -self._max_future <= age <= self._max_age:  # NaN fails too
            st.stale += 1
            return None
        window.mark(seq)
        st.accepted += 1
        return packet

    def __repr__(self) -> str:
        return (
            f"PacketOpener(key=<hidden>, max_age={self._max_age!r}, max_future={self._max_future!r}, "
            f"window={self._window.size}, clock_offset={self._clock_offset!r}, cipher={self.cipher}, "
            f"tag_size={self._tag_size})"
        )


# -- endpoint --------------------------------------------------------------------------------


class AuthenticatedEndpoint:
    """An :class:`~lagless.link.Endpoint` whose every packet is sealed and opened.

    inner: the byte carrier, a :class:`~lagless.link.pipe.PacketPipe`, or a
        :class:`~lagless.link.SimulatedEndpoint` (its pipe of two channels is used; do not use
        the wrapped endpoint any more)
    sealer: seals what this side sends
    opener: opens what this side receives

    ``send`` encodes with its own sequence numbers from 0 and seals; ``receive`` opens with the
    receive time as the receiver's clock, and drops what fails, counted in :attr:`auth_stats`
    (an authentic packet that does not decode goes to ``stats_in.decode_errors``), never raised;
    :attr:`on_rejected`, if set, is called with each dropped packet and the receive time.
    A received packet's ``size`` is its size on the wire, tag included.
    """

    __slots__ = ("_pipe", "_seq", "on_rejected", "opener", "sealer")

    def __init__(
        self, inner: PacketPipe | SimulatedEndpoint, sealer: PacketSealer, opener: PacketOpener
    ) -> None:
        pipe = inner.pipe if isinstance(inner, SimulatedEndpoint) else inner
        if not isinstance(pipe, PacketPipe):
            raise ConfigError(
                f"inner must be a PacketPipe (send_bytes, receive_bytes, stats_out, stats_in) or a "
                f"SimulatedEndpoint, got {type(inner).__name__}"
            )
        if not isinstance(sealer, PacketSealer):
            raise ConfigError(f"sealer must be a PacketSealer, got {type(sealer).__name__}")
        if not isinstance(opener, PacketOpener):
            raise ConfigError(f"opener must be a PacketOpener, got {type(opener).__name__}")
        self._pipe = pipe
        self._seq = 0
        self.sealer = sealer
        self.opener = opener
        self.on_rejected: Callable[[bytes, float], None] | None = None

    @classmethod
    def for_side(
        cls,
        inner: PacketPipe | SimulatedEndpoint,
        keys: SessionKeys,
        side: str,
        *,
        max_age: float,
        max_future: float = 0.1,
        window: int = DEFAULT_WINDOW,
        clock_offset: float = 0.0,
        tag_size: int = TAG_SIZE,
        cipher: str = DEFAULT_CIPHER,
    ) -> AuthenticatedEndpoint:
        """The endpoint of ``side`` ("local" or "remote"), sealing and opening with its keys of
        ``keys``; the other arguments are :class:`PacketOpener`'s."""
        send_key, receive_key = keys.for_side(side)
        opener = PacketOpener(
            receive_key,
            max_age=max_age,
            max_future=max_future,
            window=window,
            clock_offset=clock_offset,
            tag_size=tag_size,
            cipher=cipher,
        )
        return cls(inner, PacketSealer(send_key, tag_size=tag_size, cipher=cipher), opener)

    @property
    def next_seq(self) -> int:
        """The sequence number the next message will carry."""
        return self._seq

    @property
    def auth_stats(self) -> AuthStats:
        """What the opener did with the received packets."""
        return self.opener.stats

    def send(self, message: Message, t: float) -> int:
        data = self.sealer.seal(encode(message, self._seq, t))
        self._seq += 1
        self._pipe.send_bytes(data, t)
        return len(data)

    def receive(self, t: float) -> list[Packet]:
        raw = self._pipe.receive_bytes(t)
        if not raw:
            return []
        opener = self.opener
        packets: list[Packet] = []
        for data in raw:
            inner = opener.open(data, t)
            if inner is None:
                if self.on_rejected is not None:
                    self.on_rejected(data, t)
                continue
            try:
                p = decode(inner)
            except DecodeError:
                self._pipe.stats_in.decode_errors += 1
                continue
            packets.append(Packet(p.seq, p.send_time, p.message, len(data)))
        return packets

    @property
    def stats_out(self) -> ChannelStats:
        return self._pipe.stats_out

    @property
    def stats_in(self) -> ChannelStats:
        return self._pipe.stats_in

    def __repr__(self) -> str:
        return f"AuthenticatedEndpoint({type(self._pipe).__name__}, {self.sealer!r}, {self.opener!r})"
