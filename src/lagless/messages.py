"""Typed messages between the local and the remote side, and their binary codec.

A packet is a fixed little-endian header, the message payload and a CRC-32 trailer::

    offset size  field
    0      2     magic b"LL"
    2      1     protocol version (PROTOCOL_VERSION)
    3      1     message type id
    4      4     sequence number (uint32, per sender and direction)
    8      8     send time [s] (float64, the sender's clock)
    16     4     payload length [bytes] (uint32)
    20     n     payload (the message's own layout, below)
    20+n   4     CRC-32 of bytes [0, 20+n)

Decoding checks the length, the magic, the version, the type, the payload length and the
CRC before it parses the payload, and refuses non-finite numbers. Anything wrong raises
:class:`~lagless.errors.DecodeError`, never another exception.

Every message type is in one table (:data:`_TABLE`, listed by :func:`message_types`): the
teleoperation messages (:class:`OperatorCommand`, :class:`RobotState`, :class:`TaskCommand`,
:class:`ModelUpdate`), the systems' own (:class:`WaveForward`, :class:`WaveBackward`,
:class:`EnergyReport`, :class:`PodPose`), the live session's (:class:`StartSync`, :class:`Heartbeat`) and the
handshake's, whose wire formats live in :mod:`lagless.link.handshake_messages`. Any process
decodes any of them, whatever it imported. :class:`NewestOnly` keeps the newest messages of
some kinds, as every side does with what it receives.

Messages are plain slotted dataclasses, built and parsed a thousand times a second in
each direction; they are not frozen because a frozen dataclass costs measurably more to
construct (about 0.3 µs more per message). Treat them as read-only values.
"""

from __future__ import annotations

import importlib
import math
import struct
import zlib
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, ClassVar, Generic, NamedTuple, Protocol, TypeVar

from lagless.errors import DecodeError

__all__ = [
    "HEADER_SIZE",
    "MAX_PAYLOAD",
    "OVERHEAD",
    "PROTOCOL_VERSION",
    "EnergyReport",
    "Heartbeat",
    "Message",
    "ModelUpdate",
    "NewestOnly",
    "OperatorCommand",
    "Packet",
    "PodPose",
    "RobotState",
    "StartKind",
    "StartSync",
    "TaskCommand",
    "Vec3",
    "WaveBackward",
    "WaveForward",
    "decode",
    "encode",
    "message_types",
    "peek_header",
]

PROTOCOL_VERSION = 1
MAGIC = b"LL"
_HEADER = struct.Struct("<2sBBIdI")
_TRAILER = struct.Struct("<I")
HEADER_SIZE = _HEADER.size


def peek_header(data: bytes) -> tuple[int, float]:
    """The sequence number and send time [s] in a packet's header, unchecked: for a layer
    below the codec (authentication reads them only after verifying the packet's tag)."""
    if len(data) < HEADER_SIZE:
        raise DecodeError(f"packet of {len(data)} bytes is shorter than its {HEADER_SIZE}-byte header")
    _, _, _, seq, send_time, _ = _HEADER.unpack_from(data)
    return int(seq), float(send_time)


OVERHEAD = _HEADER.size + _TRAILER.size
"""Bytes a packet adds to its payload."""
MAX_PAYLOAD = 64 * 1024 * 1024
"""The largest payload accepted [bytes]; a longer declared length is refused."""

Vec3 = tuple[float, float, float]


class Message(Protocol):
    """What every message type provides."""

    TYPE_ID: ClassVar[int]

    def payload(self) -> bytes:
        """The message's payload bytes."""
        ...

    @classmethod
    def from_payload(cls, payload: bytes) -> Message:
        """Parse a payload; raise :class:`DecodeError` if it is malformed."""
        ...


_Kind = TypeVar("_Kind")


def _finite(values: tuple[float, ...], what: str) -> None:
    if not all(map(math.isfinite, values)):
        bad = next(v for v in values if not math.isfinite(v))
        raise DecodeError(f"{what} holds a non-finite number ({bad})")


_VEC9 = struct.Struct("<9d")


@dataclass(slots=True)
class OperatorCommand:
    """The operator's device state, sent local → remote.

    position: device position in the task frame [m]
    velocity: device velocity [m/s]
    force: force the operator applies to the device, as estimated locally [N]
    enable: the operator's enable (deadman) input
    """

    TYPE_ID: ClassVar[int] = 1
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<9d?")

    position: Vec3
    velocity: Vec3
    force: Vec3
    enable: bool = True

    def payload(self) -> bytes:
        return self._LAYOUT.pack(*self.position, *self.velocity, *self.force, self.enable)

    @classmethod
    def from_payload(cls, payload: bytes) -> OperatorCommand:
        if len(payload) != cls._LAYOUT.size:
            raise DecodeError(f"OperatorCommand payload is {len(payload)} bytes, expected {cls._LAYOUT.size}")
        v = cls._LAYOUT.unpack(payload)
        _finite(v[:9], "OperatorCommand")
        return cls((v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]), bool(v[9]))


@dataclass(slots=True)
class RobotState:
    """The remote robot's state and measured force, sent remote → local.

    position: tool position in the task frame [m]
    velocity: tool velocity [m/s]
    force: force the environment applies to the tool, from the force sensor [N]
    """

    TYPE_ID: ClassVar[int] = 2

    position: Vec3
    velocity: Vec3
    force: Vec3

    def payload(self) -> bytes:
        return _VEC9.pack(*self.position, *self.velocity, *self.force)

    @classmethod
    def from_payload(cls, payload: bytes) -> RobotState:
        if len(payload) != _VEC9.size:
            raise DecodeError(f"RobotState payload is {len(payload)} bytes, expected {_VEC9.size}")
        v = _VEC9.unpack(payload)
        _finite(v, "RobotState")
        return cls((v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]))


_TASK = struct.Struct("<6d?")


@dataclass(slots=True)
class TaskCommand:
    """The operator's task, sent local → remote in model-mediated teleoperation.

    position: x_task, where the operator wants the slave: the proxy on the model [m]
    force: F_task, the force the operator applies against the model [N]
    in_contact: the operator is touching the model (the proxy is constrained)
    """

    TYPE_ID: ClassVar[int] = 4

    position: Vec3
    force: Vec3
    in_contact: bool = False

    def payload(self) -> bytes:
        return _TASK.pack(*self.position, *self.force, self.in_contact)

    @classmethod
    def from_payload(cls, payload: bytes) -> TaskCommand:
        if len(payload) != _TASK.size:
            raise DecodeError(f"TaskCommand payload is {len(payload)} bytes, expected {_TASK.size}")
        v = _TASK.unpack(payload)
        _finite(v[:6], "TaskCommand")
        return cls((v[0], v[1], v[2]), (v[3], v[4], v[5]), bool(v[6]))


_UPDATE_HEAD = struct.Struct("<BII")  # name length, revision, number of float64 values


@dataclass(slots=True)
class ModelUpdate:
    """An environment-model update of any size, sent remote → local.

    model: the model's name (at most 255 bytes of UTF-8), for example "plane"
    revision: the model revision this update produces
    values: the model's numeric parameters (SI units; their meaning depends on the model)
    data: an opaque blob (for example, compressed geometry)
    """

    TYPE_ID: ClassVar[int] = 3

    model: str
    revision: int
    values: tuple[float, ...] = ()
    data: bytes = b""

    def payload(self) -> bytes:
        name = self.model.encode("utf-8")
        if len(name) > 255:
            raise ValueError("ModelUpdate.model is longer than 255 bytes")
        head = _UPDATE_HEAD.pack(len(name), self.revision, len(self.values))
        return b"".join((head, name, struct.pack(f"<{len(self.values)}d", *self.values), self.data))

    @classmethod
    def from_payload(cls, payload: bytes) -> ModelUpdate:
        if len(payload) < _UPDATE_HEAD.size:
            raise DecodeError("ModelUpdate payload is shorter than its header")
        name_len, revision, n_values = _UPDATE_HEAD.unpack_from(payload)
        start = _UPDATE_HEAD.size
        values_at = start + name_len
        data_at = values_at + 8 * n_values
        if data_at > len(payload):
            raise DecodeError(
                f"ModelUpdate declares {name_len} name bytes and {n_values} values, "
                f"more than its {len(payload)}-byte payload holds"
            )
        try:
            name = payload[start:values_at].decode("utf-8")
        except UnicodeDecodeError as exc:
            raise DecodeError(f"ModelUpdate name is not UTF-8: {exc}") from None
        values = struct.unpack_from(f"<{n_values}d", payload, values_at)
        _finite(values, "ModelUpdate")
        return cls(name, revision, values, bytes(payload[data_at:]))


# --- the point-cloud system's wave comparator (wave variables, both directions) ---------------

_VEC3 = struct.Struct("<3d")


def _wave_from_payload(name: str, payload: bytes) -> Vec3:
    if len(payload) != _VEC3.size:
        raise DecodeError(f"{name} payload is {len(payload)} bytes, expected {_VEC3.size}")
    x, y, z = _VEC3.unpack(payload)
    if not all(map(math.isfinite, (x, y, z))):
        raise DecodeError(f"{name} holds a non-finite number")
    return (x, y, z)


@dataclass(slots=True)
class WaveForward:
    """One sample of the master's wave variable u_m (3 axes) [√W], sent local → remote."""

    TYPE_ID: ClassVar[int] = 10

    wave: Vec3

    def payload(self) -> bytes:
        return _VEC3.pack(*self.wave)

    @classmethod
    def from_payload(cls, payload: bytes) -> WaveForward:
        return cls(_wave_from_payload("WaveForward", payload))


@dataclass(slots=True)
class WaveBackward:
    """One sample of the slave's wave variable v_s (3 axes) [√W], sent remote → local."""

    TYPE_ID: ClassVar[int] = 11

    wave: Vec3

    def payload(self) -> bytes:
        return _VEC3.pack(*self.wave)

    @classmethod
    def from_payload(cls, payload: bytes) -> WaveBackward:
        return cls(_wave_from_payload("WaveBackward", payload))


# --- the two-port passivity controller's energy exchange (either direction) -------------------

_ENERGY = struct.Struct("<d")


@dataclass(slots=True)
class EnergyReport:
    """The energy that has flowed into the channel at the sender's port so far [J] (≥ 0): the
    two-port time-domain passivity controller's budget for the other side
    (:mod:`lagless.couplings.tdpa2`)."""

    TYPE_ID: ClassVar[int] = 13

    energy: float

    def payload(self) -> bytes:
        return _ENERGY.pack(self.energy)

    @classmethod
    def from_payload(cls, payload: bytes) -> EnergyReport:
        if len(payload) != _ENERGY.size:
            raise DecodeError(f"EnergyReport payload is {len(payload)} bytes, expected {_ENERGY.size}")
        (energy,) = _ENERGY.unpack(payload)
        if not (math.isfinite(energy) and energy >= 0.0):
            raise DecodeError(f"EnergyReport energy must be a finite number of joules >= 0, got {energy!r}")
        return cls(energy)


# --- the space system: the tracked pod's pose, remote -> local ----------------------------------

_POSE = struct.Struct("<4d")


@dataclass(slots=True)
class PodPose:
    """One fiducial pose of the pod, remote → local: the capture time [s] (remote clock),
    the position in the world frame [m] and the yaw [rad]."""

    TYPE_ID: ClassVar[int] = 12

    t: float
    x: float
    y: float
    yaw: float

    def payload(self) -> bytes:
        return _POSE.pack(self.t, self.x, self.y, self.yaw)

    @classmethod
    def from_payload(cls, payload: bytes) -> PodPose:
        if len(payload) != _POSE.size:
            raise DecodeError(f"PodPose payload is {len(payload)} bytes, expected {_POSE.size}")
        t, x, y, yaw = _POSE.unpack(payload)
        if not all(math.isfinite(v) for v in (t, x, y, yaw)):
            raise DecodeError("PodPose carries a non-finite value")
        return cls(t, x, y, yaw)


# --- the live session: the start agreement and the operator station's heartbeat ---------------

_LAYOUT = struct.Struct("<Bd")


class StartKind(IntEnum):
    """What a :class:`StartSync` says."""

    READY = 0  # local → remote: keys in use, waiting for a proposal
    START = 1  # remote → local: tick 0 at ``time`` on the remote's clock
    ACK = 2  # local → remote: will start at the remote's ``time``


@dataclass(slots=True)
class StartSync:
    """A message of the start agreement (type id 25).

    kind: READY, START or ACK
    time: START and ACK: the instant of tick 0 on the remote side's clock [s]; READY: 0
    """

    TYPE_ID: ClassVar[int] = 25

    kind: StartKind
    time: float = 0.0

    def payload(self) -> bytes:
        return _LAYOUT.pack(int(self.kind), self.time)

    @classmethod
    def from_payload(cls, payload: bytes) -> StartSync:
        if len(payload) != _LAYOUT.size:
            raise DecodeError(f"StartSync payload is {len(payload)} bytes, expected {_LAYOUT.size}")
        kind, t = _LAYOUT.unpack(payload)
        if kind not in StartKind._value2member_map_:
            raise DecodeError(f"StartSync kind must be 0, 1 or 2, got {kind}")
        if not math.isfinite(t):
            raise DecodeError("StartSync time is not finite")
        return cls(StartKind(kind), t)


@dataclass(slots=True)
class Heartbeat:
    """A liveness message, local → remote: "the operator station is alive". No payload; its
    header's send time orders it (a heartbeat older than the newest one is ignored)."""

    TYPE_ID: ClassVar[int] = 30

    def payload(self) -> bytes:
        return b""

    @classmethod
    def from_payload(cls, payload: bytes) -> Heartbeat:
        if payload:
            raise DecodeError(f"Heartbeat payload is {len(payload)} bytes, expected 0")
        return cls()


class Packet(NamedTuple):
    """A decoded packet."""

    seq: int
    send_time: float  # [s], the sender's clock
    message: Message
    size: int  # bytes on the wire


class NewestOnly(Generic[_Kind]):
    """Keeps only the newest messages of some kinds: a packet whose message is one of
    ``kinds`` passes when it was sent after every packet that passed before it. One that a
    newer packet overtook on the link (jitter, reordering, duplication) is stale and is
    dropped, as is any message of another kind.

    kinds: the message types to pass (the kind ``newest`` returns)
    """

    def __init__(self, *kinds: type[_Kind]) -> None:
        if not kinds:
            raise ValueError("NewestOnly needs at least one message type")
        self.kinds = kinds
        self.newest_send_time = -math.inf  # [s], the sender's clock

    def take(self, packet: Packet) -> _Kind | None:
        """``packet``'s message if it is of ``kinds`` and newer than all before; else None."""
        msg = packet.message
        if isinstance(msg, self.kinds) and packet.send_time > self.newest_send_time:
            self.newest_send_time = packet.send_time
            return msg
        return None


# --- every message type, one table ------------------------------------------------------------

_HANDSHAKE = "lagless.link.handshake_messages"  # the session handshake's own wire formats
_TABLE: dict[int, tuple[str, str]] = {
    1: (__name__, "OperatorCommand"),
    2: (__name__, "RobotState"),
    3: (__name__, "ModelUpdate"),
    4: (__name__, "TaskCommand"),
    10: (__name__, "WaveForward"),
    11: (__name__, "WaveBackward"),
    12: (__name__, "PodPose"),
    13: (__name__, "EnergyReport"),
    20: (_HANDSHAKE, "Hello"),
    21: (_HANDSHAKE, "Welcome"),
    22: (_HANDSHAKE, "Refusal"),
    23: (_HANDSHAKE, "Ping"),
    24: (_HANDSHAKE, "Pong"),
    25: (__name__, "StartSync"),
    30: (__name__, "Heartbeat"),
}
"""Every message type by its type id: the module and class that define it. :func:`decode`
knows them all whatever the process imported; a module named here is imported the first
time a packet of its type arrives."""
_TYPES: dict[int, Any] = {}  # the classes of the table looked up so far, by type id


def _message_type(type_id: int) -> Any | None:
    """The class of ``type_id`` (importing its module if need be), or None if it has none."""
    cls = _TYPES.get(type_id)
    if cls is None and type_id in _TABLE:
        module, name = _TABLE[type_id]
        cls = getattr(importlib.import_module(module), name)
        _TYPES[type_id] = cls
    return cls


def message_types() -> dict[int, Any]:
    """Every message type, by type id."""
    return {type_id: _message_type(type_id) for type_id in _TABLE}


def encode(message: Message, seq: int, send_time: float) -> bytes:
    """The packet bytes of ``message`` with sequence number ``seq`` and send time [s]."""
    payload = message.payload()
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds MAX_PAYLOAD ({MAX_PAYLOAD})")
    head = _HEADER.pack(MAGIC, PROTOCOL_VERSION, message.TYPE_ID, seq & 0xFFFFFFFF, send_time, len(payload))
    crc = zlib.crc32(payload, zlib.crc32(head))
    return b"".join((head, payload, _TRAILER.pack(crc)))


def decode(data: bytes) -> Packet:
    """Parse one packet; raise :class:`DecodeError` for anything malformed."""
    n = len(data)
    if n < OVERHEAD:
        raise DecodeError(f"packet of {n} bytes is shorter than the {OVERHEAD}-byte minimum")
    magic, version, type_id, seq, send_time, length = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise DecodeError(f"bad magic {magic!r}, expected {MAGIC!r}")
    if version != PROTOCOL_VERSION:
        raise DecodeError(f"unsupported protocol version {version}, this side speaks {PROTOCOL_VERSION}")
    cls = _TYPES.get(type_id) or _message_type(type_id)
    if cls is None:
        raise DecodeError(f"unknown message type {type_id}; known: {sorted(_TABLE)}")
    if length > MAX_PAYLOAD:
        raise DecodeError(f"declared payload of {length} bytes exceeds MAX_PAYLOAD ({MAX_PAYLOAD})")
    if n != OVERHEAD + length:
        raise DecodeError(f"packet is {n} bytes but its header declares {OVERHEAD + length}")
    end = HEADER_SIZE + length
    (crc,) = _TRAILER.unpack_from(data, end)
    if zlib.crc32(data[:end]) != crc:
        raise DecodeError("CRC mismatch: the packet is corrupted")
    if not math.isfinite(send_time):
        raise DecodeError("send time is not finite")
    message: Message = cls.from_payload(data[HEADER_SIZE:end])
    return Packet(seq, send_time, message, n)
