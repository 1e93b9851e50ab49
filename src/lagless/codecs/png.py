"""A small reader for grayscale PNG images (8- or 16-bit), such as 16-bit depth maps in mm.

Only what depth recordings use is supported: colour type 0 (grayscale), bit depth 8 or 16,
no interlacing. Everything else is refused with a :class:`~lagless.errors.DecodeError`
that names what is supported. The reader checks the signature, every chunk's CRC, the
IHDR fields and the decompressed size, and undoes the five PNG row filters (None, Sub,
Up, Average, Paeth; PNG specification, Sec. 9). It needs only ``zlib`` and NumPy.

Simplification: ancillary chunks (gAMA, tEXt, ...) are skipped unread; a 16-bit image is
returned as the raw stored integers (the caller applies the depth scale, e.g. mm → m).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from lagless.errors import DecodeError

__all__ = ["decode_png", "read_png"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_FILTER_NAMES = ("None", "Sub", "Up", "Average", "Paeth")


def read_png(path: str | Path) -> np.ndarray:
    """The grayscale image in the PNG file at ``path``: (H, W) uint8 or uint16 array."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise DecodeError(f"cannot read PNG file {path}: {exc.strerror or exc}") from exc
    return decode_png(data, name=str(path))


def decode_png(data: bytes, name: str = "PNG data") -> np.ndarray:
    """Decode PNG bytes to an (H, W) uint8 or uint16 array (grayscale, 8/16-bit only)."""
    if not data.startswith(_SIGNATURE):
        raise DecodeError(f"{name}: not a PNG file (bad signature)")
    pos = len(_SIGNATURE)
    header: tuple[int, ...] | None = None
    idat = bytearray()
    ended = False
    while pos < len(data):
        if pos + 8 > len(data):
            raise DecodeError(f"{name}: truncated chunk header at byte {pos}")
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        crc_at = pos + 8 + length
        if crc_at + 4 > len(data):
            raise DecodeError(f"{name}: truncated {kind!r} chunk")
        (crc,) = struct.unpack(">I", data[crc_at : crc_at + 4])
        if zlib.crc32(kind + body) != crc:
            raise DecodeError(f"{name}: CRC mismatch in {kind!r} chunk")
        pos = crc_at + 4
        if kind == b"IHDR":
            if length != 13:
                raise DecodeError(f"{name}: IHDR must have 13 bytes, got {length}")
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            ended = True
            break
        elif kind[0] & 0x20 == 0:  # an unknown critical chunk (upper-case first letter)
            raise DecodeError(f"{name}: unsupported critical chunk {kind!r}")
    if header is None:
        raise DecodeError(f"{name}: no IHDR chunk")
    if not ended:
        raise DecodeError(f"{name}: no IEND chunk (file truncated?)")
    width, height, bit_depth, colour_type, compression, filter_method, interlace = header
    if colour_type != 0 or bit_depth not in (8, 16):
        raise DecodeError(
            f"{name}: only grayscale PNG (colour type 0) with bit depth 8 or 16 is supported, "
            f"got colour type {colour_type}, bit depth {bit_depth}"
        )
    if interlace != 0:
        raise DecodeError(f"{name}: interlaced (Adam7) PNG is not supported, only non-interlaced")
    if compression != 0 or filter_method != 0:
        raise DecodeError(f"{name}: unknown compression/filter method {compression}/{filter_method}")
    if width < 1 or height < 1:
        raise DecodeError(f"{name}: image size must be at least 1x1, got {width}x{height}")
    try:
        raw = zlib.decompress(bytes(idat))
    except zlib.error as exc:
        raise DecodeError(f"{name}: corrupt image data ({exc})") from exc
    bpp = bit_depth // 8  # bytes per pixel (grayscale: one sample)
    stride = width * bpp
    if len(raw) != height * (stride + 1):
        raise DecodeError(f"{name}: image data has {len(raw)} bytes, expected {height * (stride + 1)}")
    pixels = _unfilter(np.frombuffer(raw, dtype=np.uint8).reshape(height, stride + 1), bpp, name)
    if bit_depth == 8:
        return pixels
    return pixels.view(">u2").astype(np.uint16)  # PNG stores 16-bit samples big-endian


def _unfilter(rows: np.ndarray, bpp: int, name: str) -> np.ndarray:
    """Undo the per-row PNG filters (PNG specification, Sec. 9.2); rows: (H, 1 + stride) bytes."""
    height, stride = rows.shape[0], rows.shape[1] - 1
    out = np.zeros((height, stride), dtype=np.uint8)
    prior = np.zeros(stride, dtype=np.int64)
    for r in range(height):
        kind = int(rows[r, 0])
        line = rows[r, 1:].astype(np.int64)
        if kind == 0:  # None
            cur = line
        elif kind == 1:  # Sub: each byte lane (stride bpp) is a running sum modulo 256
            cur = np.cumsum(line.reshape(-1, bpp), axis=0).reshape(-1) & 0xFF
        elif kind == 2:  # Up
            cur = (line + prior) & 0xFF
        elif kind in (3, 4):  # Average, Paeth: sequential along the row
            cur = np.array(_unfilter_sequential(line.tolist(), prior.tolist(), bpp, kind), dtype=np.int64)
        else:
            raise DecodeError(
                f"{name}: unknown row filter {kind} in row {r} (valid: 0-4, {', '.join(_FILTER_NAMES)})"
            )
        out[r] = cur
        prior = cur
    return out


def _unfilter_sequential(line: list[int], prior: list[int], bpp: int, kind: int) -> list[int]:
    """The Average (3) or Paeth (4) filter of one row, byte by byte."""
    cur = [0] * len(line)
    for i, x in enumerate(line):
        a = cur[i - bpp] if i >= bpp else 0
        b = prior[i]
        if kind == 3:
            cur[i] = (x + ((a + b) >> 1)) & 0xFF
            continue
        c = prior[i - bpp] if i >= bpp else 0
        p = a + b - c
        pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
        pred = a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
        cur[i] = (x + pred) & 0xFF
    return cur
