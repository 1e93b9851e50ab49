"""Lossless codecs for depth images (uint8 or uint16, any size): one interface to three codecs.

The point-cloud paper sends the filtered depth map (160x120 px, 8 bit) to the local side and
compresses it losslessly with H.264/AVC (Sec. III-H; Sec. V-B.2, Table III: mean 3.36 kB a
frame, 1.7 ms to compress). The codecs:

* ``h264``: lossless H.264 through PyAV and libx264, as in the paper (:mod:`.h264`);
* ``rvl``: run lengths of zeros and variable-length deltas, after Wilson's RVL (:mod:`.rvl`);
* ``pred-zstd``: spatial prediction, then zstd (:mod:`.predictive`).

:func:`encode` returns self-describing bytes (:mod:`.header`: magic, version, codec, sample
type, size and a CRC-32), so :func:`decode` needs no codec argument. Every round trip is bit
exact. Bad input to :func:`encode` raises :class:`~lagless.errors.ConfigError`; bytes that are
not an intact encoded image raise :class:`~lagless.errors.DecodeError` from :func:`decode`,
never another exception and never a wrong image.

The default codec (``codec=None``) is the smallest that encodes a 160x120 8-bit map in under
2 ms (p99). Measured with ``lagless.systems.pointcloud.bench_codecs.depth_codecs(5)`` on
the development machine (2 shared x86 cores, another job running), over the 9 real frames of the shared
recordings (:mod:`.frames`), one call each, 900 calls per codec:

============= ========== ================== ================== ===============
codec         bytes mean encode p50 / p99   decode p50 / p99   640x480 16-bit
============= ========== ================== ================== ===============
``h264``      3,497      1,156 / 1,835 µs   310 / 633 µs       39,980 bytes
``pred-zstd`` 4,294      206 / 381 µs       218 / 398 µs       47,588 bytes
``rvl``       9,077      454 / 674 µs       332 / 647 µs       183,595 bytes
============= ========== ================== ================== ===============

(the paper: 3.36 kB mean with H.264; a raw map is 19,200 bytes), so the default is ``h264``
where PyAV has libx264 (:func:`available`), else ``pred-zstd``. Most of ``h264``'s encode time
is opening a libx264 encoder (about 0.5 ms), which a stateless call pays every time, and its
p99 is near the 2 ms limit on a loaded machine: where time matters more than 23 % more bytes,
pass ``codec="pred-zstd"`` (5 times faster).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from lagless.codecs import h264, predictive, rvl
from lagless.codecs.header import check_image, pack_image, unpack_image
from lagless.errors import ConfigError, DecodeError

__all__ = ["CODECS", "available", "decode", "default_codec", "encode"]


class _Codec(NamedTuple):
    """One codec: its id in the header, its payload coder and decoder, whether it can run."""

    codec_id: int
    encode: Callable[[np.ndarray], bytes]
    decode: Callable[[bytes, tuple[int, int], np.dtype[np.unsignedinteger]], np.ndarray]
    usable: Callable[[], bool]


def _always() -> bool:
    return True


_REGISTRY: dict[str, _Codec] = {
    "h264": _Codec(1, h264.encode, h264.decode, h264.available),
    "rvl": _Codec(2, rvl.encode, rvl.decode, _always),
    "pred-zstd": _Codec(3, predictive.encode, predictive.decode, _always),
}
CODECS = tuple(_REGISTRY)
"""Every codec's name, usable here or not."""
_BY_ID = {codec.codec_id: name for name, codec in _REGISTRY.items()}
_PREFERENCE = ("h264", "pred-zstd", "rvl")  # smallest first, from the measurements above


def available() -> list[str]:
    """The codecs usable on this machine (``h264`` only if PyAV with libx264 imports)."""
    return [name for name, codec in _REGISTRY.items() if codec.usable()]


def default_codec() -> str:
    """The codec :func:`encode` uses when given none: ``h264`` if usable here, else
    ``pred-zstd`` (the module's measurements say why)."""
    usable = available()
    return next(name for name in _PREFERENCE if name in usable)


def _codec(name: str | None) -> tuple[str, _Codec]:
    name = default_codec() if name is None else name
    codec = _REGISTRY.get(name) if isinstance(name, str) else None
    if codec is None:
        raise ConfigError(f"unknown depth codec {name!r} (valid: {', '.join(CODECS)})")
    if not codec.usable():
        raise ConfigError(f"depth codec {name!r} is not usable here (usable: {', '.join(available())})")
    return name, codec


def encode(depth: np.ndarray, codec: str | None = None) -> bytes:
    """The self-describing lossless encoding of ``depth``, a 2-D uint8 or uint16 image
    (e.g. depth [mm]; 0 = invalid, by convention), with ``codec`` (None: :func:`default_codec`)."""
    image = check_image(depth)
    _, chosen = _codec(codec)
    return pack_image(chosen.codec_id, image, chosen.encode(image))


def decode(data: bytes) -> np.ndarray:
    """The image that :func:`encode` encoded into ``data``, bit for bit; :class:`DecodeError`
    if ``data`` is not an intact encoded image (or its codec is not usable here)."""
    header, payload = unpack_image(data)
    name = _BY_ID.get(header.codec_id)
    if name is None:
        raise DecodeError(f"unknown depth codec id {header.codec_id} (valid: {sorted(_BY_ID)})")
    codec = _REGISTRY[name]
    if not codec.usable():
        raise DecodeError(f"depth image is coded with {name!r}, which is not usable here")
    shape = (header.height, header.width)
    try:
        image = codec.decode(payload, shape, header.dtype)
    except DecodeError:
        raise
    except Exception as exc:  # a trust boundary: whatever a codec library raises is a DecodeError
        raise DecodeError(f"{name} payload could not be decoded: {type(exc).__name__}: {exc}") from exc
    if image.shape != shape or image.dtype != header.dtype:
        raise DecodeError(
            f"{name} payload decoded to {image.dtype} {image.shape}, header says {header.dtype} {shape}"
        )
    return image
