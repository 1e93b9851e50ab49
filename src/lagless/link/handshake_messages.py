"""The wire formats of the session handshake (:mod:`lagless.link.handshake`): Hello, Welcome,
Refusal, Ping and Pong. The config digest is :mod:`lagless.link.session_config`'s, the
device capabilities a Hello announces :mod:`lagless.link.capabilities`'.

Config: a Hello carries the SHA-256 digest of the canonical JSON of the config
(:func:`config_json`: ``as_dict``, sorted keys, no spaces) and, zlib-compressed, the
JSON itself (about 0.4 kB of payload for the present scenarios), so that both sides name
the differing parameters at once, without another round trip. The JSON may be left out
(``send_config=False`` of the handshake), leaving the digest alone.

Payload layouts (little-endian; the packet header is :mod:`lagless.messages`')::

    Hello (20)    0  1   protocol version (uint8)
                  1  1   role (0 local, 1 remote)
                  2  16  nonce
                  18 32  SHA-256 of the canonical config JSON
                  50 1   degrees of freedom (uint8)
                  51 24  workspace half-extents x, y, z [m] (3 float64)
                  75 8   max force [N] (float64)
                  83 8   max stiffness [N/m] (float64)
                  91 1   scenario name length n (uint8)
                  92 n   scenario name (UTF-8, printable)
                  92+n 4 compressed config length m (uint32; 0: not sent)
                  96+n m zlib-compressed canonical config JSON (its SHA-256 is the digest)
    Welcome (21)  0  16  the nonce of the Hello it accepts
                  16 16  the sender's nonce
    Refusal (22)  0  1   reason (RefusalReason, 1..5 or 7)
                  1  16  the nonce of the Hello it refuses
                  17 2   text length n (uint16, at most MAX_TEXT)
                  19 n   one printable line (UTF-8)
    Ping (23)     0  4   id (uint32)
                  4  8   t0: send time [s] (float64, sender's clock)
                  12 1   done (the sender holds its clock samples)
    Pong (24)     0  4   id (uint32, the Ping's)
                  4  8   t0: the Ping's send time [s] (the Ping sender's clock)
                  12 8   t1: the Ping's receive time [s] (this sender's clock)
                  20 8   t2: this Pong's send time [s] (this sender's clock)
                  28 1   done

The packet header and the Hello and Refusal layouts are frozen across protocol versions:
:func:`decode_handshake` reads a Hello or a Refusal whose header carries another version,
so that a version mismatch is refused by name instead of being dropped as undecodable.
Decoders refuse non-finite numbers, unprintable text, invalid capabilities, a config that
does not match its digest or inflates past :data:`MAX_CONFIG_JSON`; anything wrong raises
:class:`~lagless.errors.DecodeError`, never another exception.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
import zlib
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, ClassVar

from lagless.errors import ConfigError, DecodeError
from lagless.link.capabilities import Capabilities
from lagless.messages import (
    HEADER_SIZE,
    OVERHEAD,
    PROTOCOL_VERSION,
    Message,
    Packet,
    decode,
)

__all__ = [
    "DIGEST_SIZE",
    "HANDSHAKE_TYPES",
    "MAX_CONFIG_JSON",
    "MAX_TEXT",
    "NONCE_SIZE",
    "ROLES",
    "Hello",
    "Ping",
    "Pong",
    "Refusal",
    "RefusalReason",
    "Welcome",
    "decode_handshake",
    "is_handshake_message",
    "one_line",
]

ROLES = ("local", "remote")
"""The valid roles: the operator station and the robot site."""
NONCE_SIZE = 16
"""Bytes of a handshake nonce."""
DIGEST_SIZE = 32
"""Bytes of a config digest (SHA-256)."""
MAX_CONFIG_JSON = 1024 * 1024
"""The longest config JSON a Hello may carry, decompressed [bytes]."""
MAX_TEXT = 1024
"""The longest Refusal text [bytes of UTF-8]."""

Vec3 = tuple[float, float, float]


class RefusalReason(IntEnum):
    """Why a handshake failed. TIMEOUT is never sent: it is a result's reason when the peer
    did not answer in time. BUSY: the robot side is in a session with another operator."""

    VERSION = 1
    ROLE = 2
    SCENARIO = 3
    CONFIG = 4
    CAPABILITIES = 5
    TIMEOUT = 6
    BUSY = 7


_SENT_REASONS = frozenset(r for r in RefusalReason if r is not RefusalReason.TIMEOUT)


# -- config ---------------------------------------------------------------------------------


def _reject_constant(name: str) -> Any:
    raise ValueError(f"non-finite number {name}")


# -- capabilities ---------------------------------------------------------------------------


# -- messages -------------------------------------------------------------------------------


def _check_bytes(name: str, value: bytes, size: int) -> None:
    if not isinstance(value, bytes) or len(value) != size:
        raise ValueError(f"{name} must be {size} bytes")


def one_line(text: str) -> str:
    """``text`` with unprintable characters escaped, cut to fit :data:`MAX_TEXT` bytes: a
    valid :attr:`Refusal.text`."""
    clean = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    if len(clean.encode("utf-8")) <= MAX_TEXT:
        return clean
    while len(clean.encode("utf-8")) > MAX_TEXT - 3:
        clean = clean[: len(clean) * 9 // 10]
    return clean + "…"


_HELLO = struct.Struct("<BB16s32sB3dddB")
_U32 = struct.Struct("<I")


@dataclass(slots=True)
class Hello:
    """A side's introduction; it opens the handshake and is sent until answered.

    protocol: the sender's protocol version (:data:`~lagless.messages.PROTOCOL_VERSION`)
    role: "local" or "remote"
    scenario: the scenario's name (at most 255 bytes of UTF-8, printable)
    config_digest: SHA-256 of the canonical config JSON (32 bytes)
    nonce: random, fresh per handshake (16 bytes)
    capabilities: the sender's device
    config_json: the canonical config JSON itself, or "" when not sent
    """

    TYPE_ID: ClassVar[int] = 20

    protocol: int
    role: str
    scenario: str
    config_digest: bytes
    nonce: bytes
    capabilities: Capabilities
    config_json: str = ""

    def payload(self) -> bytes:
        if self.role not in ROLES:
            raise ValueError(f"Hello.role must be one of {', '.join(ROLES)}, got {self.role!r}")
        if not 0 <= self.protocol <= 255:
            raise ValueError(f"Hello.protocol must be in 0..255, got {self.protocol}")
        _check_bytes("Hello.nonce", self.nonce, NONCE_SIZE)
        _check_bytes("Hello.config_digest", self.config_digest, DIGEST_SIZE)
        name = self.scenario.encode("utf-8")
        if len(name) > 255 or not self.scenario.isprintable():
            raise ValueError("Hello.scenario must be printable and at most 255 bytes")
        blob = b""
        if self.config_json:
            raw = self.config_json.encode("utf-8")
            if len(raw) > MAX_CONFIG_JSON:
                raise ValueError(f"Hello.config_json is longer than {MAX_CONFIG_JSON} bytes")
            if hashlib.sha256(raw).digest() != self.config_digest:
                raise ValueError("Hello.config_json does not match Hello.config_digest")
            blob = zlib.compress(raw, 9)
        c = self.capabilities
        head = _HELLO.pack(
            self.protocol,
            ROLES.index(self.role),
            self.nonce,
            self.config_digest,
            c.dof,
            *c.workspace,
            c.max_force,
            c.max_stiffness,
            len(name),
        )
        return b"".join((head, name, _U32.pack(len(blob)), blob))

    @classmethod
    def from_payload(cls, payload: bytes) -> Hello:
        if len(payload) < _HELLO.size + _U32.size:
            raise DecodeError(f"Hello payload of {len(payload)} bytes is shorter than its header")
        protocol, role, nonce, digest, dof, wx, wy, wz, force, stiffness, n = _HELLO.unpack_from(payload)
        if role >= len(ROLES):
            raise DecodeError(f"Hello role code {role} is not 0 (local) or 1 (remote)")
        at = _HELLO.size + n
        if at + _U32.size > len(payload):
            raise DecodeError(f"Hello declares a {n}-byte scenario name, more than its payload holds")
        try:
            scenario = payload[_HELLO.size : at].decode("utf-8")
        except UnicodeDecodeError:
            raise DecodeError("Hello scenario name is not UTF-8") from None
        if not scenario.isprintable():
            raise DecodeError("Hello scenario name holds unprintable characters")
        (m,) = _U32.unpack_from(payload, at)
        at += _U32.size
        if at + m != len(payload):
            raise DecodeError(f"Hello declares {m} config bytes, its payload holds {len(payload) - at}")
        try:
            caps = Capabilities(dof, (wx, wy, wz), force, stiffness)
        except ConfigError as exc:
            raise DecodeError(f"Hello: {exc}") from None
        text = _inflate_config(payload[at:], digest) if m else ""
        return cls(protocol, ROLES[role], scenario, digest, nonce, caps, text)

    def config_values(self) -> dict[str, Any] | None:
        """The sender's config as a dict, or None when it was not sent."""
        return json.loads(self.config_json) if self.config_json else None  # type: ignore[no-any-return]


def _inflate_config(blob: bytes, digest: bytes) -> str:
    inflater = zlib.decompressobj()
    try:
        raw = inflater.decompress(blob, MAX_CONFIG_JSON + 1)
    except zlib.error as exc:
        raise DecodeError(f"Hello config is not zlib data: {exc}") from None
    if len(raw) > MAX_CONFIG_JSON or inflater.unconsumed_tail:
        raise DecodeError(f"Hello config inflates to more than {MAX_CONFIG_JSON} bytes")
    if not inflater.eof or inflater.unused_data:
        raise DecodeError("Hello config is truncated or followed by extra bytes")
    if hashlib.sha256(raw).digest() != digest:
        raise DecodeError("Hello config does not match its digest")
    try:
        text = raw.decode("utf-8")
        values = json.loads(text, parse_constant=_reject_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise DecodeError(f"Hello config is not JSON: {type(exc).__name__}") from None
    if not isinstance(values, dict):
        raise DecodeError("Hello config is not a JSON object")
    return text


_WELCOME = struct.Struct("<16s16s")


@dataclass(slots=True)
class Welcome:
    """The answer to an accepted Hello.

    echo: the nonce of the Hello it accepts (16 bytes)
    nonce: the sender's own nonce (16 bytes)
    """

    TYPE_ID: ClassVar[int] = 21

    echo: bytes
    nonce: bytes

    def payload(self) -> bytes:
        _check_bytes("Welcome.echo", self.echo, NONCE_SIZE)
        _check_bytes("Welcome.nonce", self.nonce, NONCE_SIZE)
        return _WELCOME.pack(self.echo, self.nonce)

    @classmethod
    def from_payload(cls, payload: bytes) -> Welcome:
        if len(payload) != _WELCOME.size:
            raise DecodeError(f"Welcome payload is {len(payload)} bytes, expected {_WELCOME.size}")
        echo, nonce = _WELCOME.unpack(payload)
        return cls(echo, nonce)


_REFUSAL = struct.Struct("<B16sH")


@dataclass(slots=True)
class Refusal:
    """The answer to a refused Hello.

    reason: why (any :class:`RefusalReason` but TIMEOUT)
    echo: the nonce of the Hello it refuses (16 bytes)
    text: one printable line naming the mismatch (at most :data:`MAX_TEXT` bytes)
    """

    TYPE_ID: ClassVar[int] = 22

    reason: RefusalReason
    echo: bytes
    text: str

    def payload(self) -> bytes:
        if self.reason not in _SENT_REASONS:
            raise ValueError(f"Refusal.reason must be one of {sorted(r.name for r in _SENT_REASONS)}")
        _check_bytes("Refusal.echo", self.echo, NONCE_SIZE)
        raw = self.text.encode("utf-8")
        if len(raw) > MAX_TEXT or not self.text.isprintable():
            raise ValueError(f"Refusal.text must be one printable line of at most {MAX_TEXT} bytes")
        return _REFUSAL.pack(self.reason, self.echo, len(raw)) + raw

    @classmethod
    def from_payload(cls, payload: bytes) -> Refusal:
        if len(payload) < _REFUSAL.size:
            raise DecodeError(f"Refusal payload of {len(payload)} bytes is shorter than its header")
        reason, echo, n = _REFUSAL.unpack_from(payload)
        if reason not in _SENT_REASONS:
            raise DecodeError(f"Refusal reason code {reason} is unknown")
        if _REFUSAL.size + n != len(payload) or n > MAX_TEXT:
            raise DecodeError(
                f"Refusal declares {n} text bytes, its payload holds {len(payload) - _REFUSAL.size}"
            )
        try:
            text = payload[_REFUSAL.size :].decode("utf-8")
        except UnicodeDecodeError:
            raise DecodeError("Refusal text is not UTF-8") from None
        if not text.isprintable():
            raise DecodeError("Refusal text is not one printable line")
        return cls(RefusalReason(reason), echo, text)


_PING = struct.Struct("<Id?")
_PONG = struct.Struct("<I3d?")


@dataclass(slots=True)
class Ping:
    """A clock probe.

    id: the probe's number (uint32)
    t0: send time [s], the sender's clock
    done: the sender holds all the clock samples it wants
    """

    TYPE_ID: ClassVar[int] = 23

    id: int
    t0: float
    done: bool = False

    def payload(self) -> bytes:
        return _PING.pack(self.id, self.t0, self.done)

    @classmethod
    def from_payload(cls, payload: bytes) -> Ping:
        if len(payload) != _PING.size:
            raise DecodeError(f"Ping payload is {len(payload)} bytes, expected {_PING.size}")
        pid, t0, done = _PING.unpack(payload)
        if not math.isfinite(t0):
            raise DecodeError("Ping t0 is not finite")
        return cls(pid, t0, bool(done))


@dataclass(slots=True)
class Pong:
    """The answer to a :class:`Ping`; its receive time is t3.

    id: the Ping's id
    t0: the Ping's send time [s], the Ping sender's clock
    t1: the Ping's receive time [s], this sender's clock
    t2: this Pong's send time [s], this sender's clock
    done: the sender holds all the clock samples it wants
    """

    TYPE_ID: ClassVar[int] = 24

    id: int
    t0: float
    t1: float
    t2: float
    done: bool = False

    def payload(self) -> bytes:
        return _PONG.pack(self.id, self.t0, self.t1, self.t2, self.done)

    @classmethod
    def from_payload(cls, payload: bytes) -> Pong:
        if len(payload) != _PONG.size:
            raise DecodeError(f"Pong payload is {len(payload)} bytes, expected {_PONG.size}")
        pid, t0, t1, t2, done = _PONG.unpack(payload)
        if not all(map(math.isfinite, (t0, t1, t2))):
            raise DecodeError("Pong holds a non-finite time")
        return cls(pid, t0, t1, t2, bool(done))


HANDSHAKE_TYPES = frozenset(cls.TYPE_ID for cls in (Hello, Welcome, Refusal, Ping, Pong))
"""The type ids of the handshake's messages."""


def is_handshake_message(message: Message) -> bool:
    """Whether ``message`` belongs to the handshake (and should go to :meth:`Handshake.on_message`)."""
    return message.TYPE_ID in HANDSHAKE_TYPES


_HEADER = struct.Struct("<2sBBIdI")  # the frozen packet header of lagless.messages
_FROZEN: dict[int, Any] = {Hello.TYPE_ID: Hello, Refusal.TYPE_ID: Refusal}


def decode_handshake(data: bytes) -> Packet:
    """Like :func:`lagless.messages.decode`, but a Hello or a Refusal whose header carries
    another protocol version is decoded too (their layouts are frozen), so that the
    handshake can refuse the version by name. Raises :class:`DecodeError` for the rest."""
    try:
        return decode(data)
    except DecodeError:
        if len(data) < OVERHEAD:
            raise
        magic, version, type_id, seq, send_time, length = _HEADER.unpack_from(data)
        if magic != b"LL" or version == PROTOCOL_VERSION or type_id not in _FROZEN:
            raise
    if len(data) != OVERHEAD + length:
        raise DecodeError(f"packet is {len(data)} bytes but its header declares {OVERHEAD + length}")
    end = HEADER_SIZE + length
    (crc,) = _U32.unpack_from(data, end)
    if zlib.crc32(data[:end]) != crc:
        raise DecodeError("CRC mismatch: the packet is corrupted")
    if not math.isfinite(send_time):
        raise DecodeError("send time is not finite")
    message: Message = _FROZEN[type_id].from_payload(data[HEADER_SIZE:end])
    return Packet(seq, send_time, message, len(data))
