"""Depth frame sequences on the link: an IPPP stream of lossless packets that survives loss.

The point-cloud paper compresses its sequence of depth maps with lossless H.264 in an IPPP
group of pictures with an I-frame every 10 frames (Sec. V-B.2, Table III). Here every frame
is one packet::

    offset size  field
    0      3     magic b"LGS"
    3      1     format version (STREAM_VERSION)
    4      1     codec id (as in lagless.codecs.depth)
    5      1     sample type: 1 = uint8, 2 = uint16
    6      1     kind: 0 = I-frame, 1 = P-frame
    7      2     height [px] (uint16)
    9      2     width [px] (uint16)
    11     4     frame index (uint32, +1 a frame, wrapping at 2^32)
    15     4     index of the reference frame (P-frames: the previous frame; I: 0xFFFFFFFF)
    19     4     CRC-32 of the bytes before it and of the payload
    23     n     payload

An I-frame stands alone; a P-frame is predicted from the frame just before it. With
``h264``, P-frames are x264's own inter pictures (:class:`~.h264.H264StreamEncoder`). With
``pred-zstd`` a P-frame is the difference to the previous frame, mod 2^bits, coded as a
plane of :mod:`.predictive` (spatial predictor ``none`` or better, then zstd); with ``rvl``,
the zig-zagged difference coded by RVL (runs of zeros = unchanged pixels). For these two the
encoder codes each P-frame both ways, temporally and as an intra frame, and sends the smaller
(a mode byte says which; like the intra macroblocks of an H.264 P-picture): a moving camera
makes the temporal difference of real frames larger than their spatial residuals. Either
way the P-frame keeps its reference, so the decoding rule below stays simple.

Decoding rule (:class:`DepthStreamDecoder`): the decoder only moves forward. It holds the
last frame it decoded; a packet whose index is not newer than that one is *stale* (a
duplicate or a late packet) and is ignored. A newer I-frame is always decoded (it
resynchronises). A newer P-frame is decoded only if its reference is exactly the last frame
decoded; otherwise it is *dropped* (its reference was lost, dropped or never seen, e.g. a
decoder started mid-stream): so one lost packet costs the frames after it up to the next
I-frame, and nothing is ever decoded from a wrong reference. Both return None and are counted
(:class:`StreamStats`). Bytes that are not an intact packet raise
:class:`~lagless.errors.DecodeError` (and count as lost for what follows).

Simplification: no reordering buffer. A P-frame that arrives before its reference is dropped,
even if the reference comes later (the reference itself is then still decoded if it is
newer than the last decoded frame).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from lagless.codecs import h264, predictive, rvl
from lagless.codecs.depth import _REGISTRY, default_codec
from lagless.codecs.header import check_image, dtype_code, dtype_of_code
from lagless.codecs.prediction import temporal_difference, undo_difference, unzigzag, zigzag
from lagless.errors import ConfigError, DecodeError

__all__ = [
    "PACKET_HEADER_SIZE",
    "STREAM_VERSION",
    "DepthStreamDecoder",
    "DepthStreamEncoder",
    "StreamStats",
    "default_stream_codec",
]

STREAM_VERSION = 1
_MAGIC = b"LGS"
_HEAD = struct.Struct("<3sBBBBHHII")
_CRC = struct.Struct("<I")
PACKET_HEADER_SIZE = _HEAD.size + _CRC.size
"""Bytes a packet adds to its payload."""
_NO_REFERENCE = 0xFFFFFFFF
_INDEX_MOD = 1 << 32
_I, _P = 0, 1


class _Packet(NamedTuple):
    codec: str
    dtype: np.dtype[np.unsignedinteger]
    intra: bool
    shape: tuple[int, int]
    frame_index: int
    reference: int
    payload: bytes


def _newer(index: int, than: int) -> bool:
    """Whether frame ``index`` comes after ``than`` (serial number arithmetic, RFC 1982)."""
    return 0 < (index - than) % _INDEX_MOD < _INDEX_MOD // 2


def _parse(packet: bytes) -> _Packet:
    if not isinstance(packet, bytes | bytearray | memoryview):
        raise DecodeError(f"a depth stream packet must be bytes, got {type(packet).__name__}")
    data = bytes(packet)
    if len(data) < PACKET_HEADER_SIZE:
        raise DecodeError(
            f"depth stream packet too short: {len(data)} bytes, the header alone is {PACKET_HEADER_SIZE}"
        )
    magic, version, codec_id, code, kind, height, width, index, reference = _HEAD.unpack_from(data)
    if magic != _MAGIC:
        raise DecodeError(f"not a depth stream packet: magic {magic!r}, expected {_MAGIC!r}")
    if version != STREAM_VERSION:
        raise DecodeError(f"depth stream version {version} is not supported (only {STREAM_VERSION})")
    (crc,) = _CRC.unpack_from(data, _HEAD.size)
    payload = data[PACKET_HEADER_SIZE:]
    if zlib.crc32(payload, zlib.crc32(data[: _HEAD.size])) != crc:
        raise DecodeError("depth stream packet is corrupted or truncated: CRC-32 mismatch")
    names = {codec.codec_id: name for name, codec in _REGISTRY.items()}
    if codec_id not in names:
        raise DecodeError(f"unknown depth codec id {codec_id} (valid: {sorted(names)})")
    if kind not in (_I, _P) or (kind == _I) != (reference == _NO_REFERENCE):
        raise DecodeError(f"depth stream packet kind {kind} / reference {reference} is inconsistent")
    if height == 0 or width == 0:
        raise DecodeError(f"depth stream packet declares an empty {height}x{width} frame")
    return _Packet(
        names[codec_id], dtype_of_code(code), kind == _I, (height, width), index, reference, payload
    )


@dataclass(frozen=True)
class StreamStats:
    """What a :class:`DepthStreamDecoder` did with the packets it was given."""

    decoded: int  # frames returned
    dropped: int  # P-frame packets whose reference was not the last decoded frame (a repeat counts again)
    stale: int  # packets not newer than the last decoded frame (duplicates, late arrivals)
    corrupt: int  # packets that raised DecodeError


def default_stream_codec(dtype: np.dtype[np.unsignedinteger]) -> str:
    """The smallest stream codec measured for frames of ``dtype`` (:class:`DepthStreamEncoder`'s
    numbers): ``h264`` for uint8 where it is usable, else ``pred-zstd``."""
    if dtype.itemsize == 1:
        return default_codec()
    return "pred-zstd"


class DepthStreamEncoder:
    """Encodes a sequence of depth frames as one packet each, in an IPPP group of pictures.

    codec: ``h264``, ``rvl`` or ``pred-zstd`` (None: :func:`default_stream_codec` of each
        frame's sample type, chosen at each I-frame)
    gop: frames per group of pictures, an I-frame first (10 in the paper, Sec. V-B.2)

    A frame of another size or sample type than the one before starts a new group.

    Measured (``lagless.systems.pointcloud.bench_codecs``, the 5 Redwood frames looped to 40, bytes a packet):
    160x120 8-bit maps ``h264`` 2,790 (I 2,926, P 2,775), ``pred-zstd`` 3,904, ``rvl`` 8,268;
    640x480 16-bit ``pred-zstd`` 51,507, ``h264`` 90,350 (its byte planes), ``rvl`` 163,182;
    160x120 16-bit (the Redwood frames subsampled) ``pred-zstd`` 5,579, ``h264`` 7,917. Hence
    the defaults of :func:`default_stream_codec`.
    """

    def __init__(self, codec: str | None = None, gop: int = 10) -> None:
        if codec is not None:
            if codec not in _REGISTRY:
                raise ConfigError(f"unknown depth codec {codec!r} (valid: {', '.join(_REGISTRY)})")
            if not _REGISTRY[codec].usable():
                raise ConfigError(f"depth codec {codec!r} is not usable here")
        if isinstance(gop, bool) or not isinstance(gop, int) or gop < 1:
            raise ConfigError(f"gop must be an integer number of frames >= 1, got {gop!r}")
        self.requested, self.gop = codec, gop
        self.codec: str | None = codec  # the codec of the current group (None before a frame)
        self._index = 0
        self._since_intra = 0
        self._reference: np.ndarray | None = None
        self._h264: h264.H264StreamEncoder | None = None

    def encode(self, frame: np.ndarray) -> bytes:
        """The packet of the next ``frame`` (2-D uint8 or uint16)."""
        image = check_image(frame, "depth frame")
        ref = self._reference
        intra = (
            ref is None
            or ref.shape != image.shape
            or ref.dtype != image.dtype
            or self._since_intra >= self.gop
        )
        if intra:
            self.codec = self.requested or default_stream_codec(image.dtype)
        assert self.codec is not None
        if self.codec == "h264":
            if intra:
                self._h264 = h264.H264StreamEncoder(image.shape, image.dtype)
            assert self._h264 is not None
            payload = self._h264.encode(image, intra)
        elif intra:
            payload = _REGISTRY[self.codec].encode(image)
        else:
            assert ref is not None
            payload = _encode_inter(self.codec, image, ref)
        index = self._index
        reference = _NO_REFERENCE if intra else (index - 1) % _INDEX_MOD
        height, width = image.shape
        head = _HEAD.pack(
            _MAGIC,
            STREAM_VERSION,
            _REGISTRY[self.codec].codec_id,
            dtype_code(image.dtype),
            _I if intra else _P,
            height,
            width,
            index,
            reference,
        )
        self._index = (index + 1) % _INDEX_MOD
        self._since_intra = 1 if intra else self._since_intra + 1
        self._reference = image.copy()
        return b"".join((head, _CRC.pack(zlib.crc32(payload, zlib.crc32(head))), payload))


def _encode_inter(codec: str, frame: np.ndarray, reference: np.ndarray) -> bytes:
    """A P-frame's payload for ``pred-zstd`` or ``rvl``: the smaller of the temporal coding
    (mode byte 0) and the frame's own intra coding (mode byte 1)."""
    if codec == "pred-zstd":
        temporal = predictive.encode_inter(frame, reference)
    else:
        temporal = rvl.encode(zigzag(temporal_difference(frame, reference)))
    intra = _REGISTRY[codec].encode(frame)
    return bytes((0,)) + temporal if len(temporal) <= len(intra) else bytes((1,)) + intra


def _decode_inter(codec: str, payload: bytes, reference: np.ndarray) -> np.ndarray:
    if not payload or payload[0] > 1:
        raise DecodeError(f"{codec} P-frame mode is missing or unknown (valid: 0 temporal, 1 intra)")
    if payload[0] == 1:
        return _REGISTRY[codec].decode(payload[1:], reference.shape, reference.dtype)
    if codec == "pred-zstd":
        return predictive.decode_inter(payload[1:], reference)
    code = rvl.decode(payload[1:], reference.shape, reference.dtype)
    return undo_difference(unzigzag(code), reference)


class DepthStreamDecoder:
    """Decodes the packets of a :class:`DepthStreamEncoder` by the rule of this module: a frame,
    or None for a stale or dropped packet."""

    def __init__(self) -> None:
        self._last: tuple[int, np.ndarray, str] | None = None  # index, frame and codec last decoded
        self._h264 = h264.H264StreamDecoder()
        self._decoded = self._dropped = self._stale = self._corrupt = 0

    @property
    def stats(self) -> StreamStats:
        """The counts so far."""
        return StreamStats(self._decoded, self._dropped, self._stale, self._corrupt)

    @property
    def last_index(self) -> int | None:
        """The index of the last frame decoded, None before the first."""
        return None if self._last is None else self._last[0]

    def decode(self, packet: bytes) -> np.ndarray | None:
        """The frame of ``packet``, None if it is stale or its reference is missing;
        :class:`DecodeError` if it is not an intact packet."""
        try:
            parsed = _parse(packet)
        except DecodeError:
            self._corrupt += 1
            raise
        last = self._last
        if last is not None and not _newer(parsed.frame_index, last[0]):
            self._stale += 1
            return None
        if not parsed.intra and (last is None or parsed.reference != last[0]):
            self._dropped += 1
            return None
        try:
            frame = self._decode(parsed, last)
        except DecodeError:
            self._corrupt += 1
            self._last = None  # what follows may depend on this frame: wait for an I-frame
            raise
        except Exception as exc:  # a trust boundary: whatever a codec library raises is a DecodeError
            self._corrupt += 1
            self._last = None
            raise DecodeError(
                f"{parsed.codec} frame could not be decoded: {type(exc).__name__}: {exc}"
            ) from exc
        if frame.shape != parsed.shape or frame.dtype != parsed.dtype:
            self._corrupt += 1
            self._last = None
            raise DecodeError(
                f"{parsed.codec} frame decoded to {frame.dtype} {frame.shape}, packet says {parsed.shape}"
            )
        self._last = (parsed.frame_index, frame, parsed.codec)
        self._decoded += 1
        return frame.copy()

    def _decode(self, packet: _Packet, last: tuple[int, np.ndarray, str] | None) -> np.ndarray:
        reference = None if last is None else last[1]
        if not packet.intra:
            assert last is not None and reference is not None
            if reference.shape != packet.shape or reference.dtype != packet.dtype or last[2] != packet.codec:
                raise DecodeError("a P-frame's size, sample type or codec differs from its reference's")
        if packet.codec == "h264":
            return self._h264.decode(packet.payload, packet.shape, packet.dtype, packet.intra)
        if packet.intra:
            return _REGISTRY[packet.codec].decode(packet.payload, packet.shape, packet.dtype)
        assert reference is not None
        return _decode_inter(packet.codec, packet.payload, reference)
