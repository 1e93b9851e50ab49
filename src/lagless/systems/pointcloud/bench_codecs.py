"""The depth codecs' rows (:mod:`lagless.codecs`): bytes per frame and encode / decode costs of
every codec usable here, on the real frames, against the point-cloud paper's Table III
(Sec. V-B.2: lossless H.264, 160x120 8-bit maps, mean 3.36 kB a frame, 1.7 ms to compress
on a GPU).

Three sets of frames: the 9 real frames of :func:`lagless.codecs.frames.real_frames` as the
paper's 160x120 8-bit maps and at full size (640x480, 16-bit raw), and a 40-frame sequence for
the stream codecs (IPPP, an I-frame every 10 frames, as in the paper's test of 40 frames):
the 5 consecutive Redwood frames played forwards and backwards (0 1 2 3 4 3 2 1 0 1 ...), so
that each frame follows a neighbour of its own (simplification: the paper's 40 frames are 5 s
of its own camera, still, then moving slowly and fast). Where the recordings are absent, the
frames are synthetic instead: depth ray cast in the book-and-plank scene (MuJoCo) by a
640x480 camera with the PrimeSense's optics (fx = fy = 525 px), the robot's carriage moving
between frames, 1 mm Gaussian noise, and the result says so under ``data``.

Each time is one call, :func:`~lagless.bench.timing.time_each` over passes of the frames
after one pass not counted (warm-up): ``20 * repeat`` passes of the 160x120 maps (so that a
p99 rests on hundreds of samples), ``repeat`` of the full-size frames and of the 8-bit
sequence, ``max(1, repeat // 5)`` of the 16-bit sequence; reported as p50 and p99 [µs]. The ``h264`` image
codec opens a fresh libx264 encoder every call (stateless :func:`~lagless.codecs.encode`);
the stream keeps one open. Targets: the default codec encodes a 160x120 8-bit map in p99 < 2 ms,
with no more bytes than lossless H.264 (both ``met`` or not).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from lagless.bench.timing import percentiles, time_each
from lagless.codecs import DepthStreamDecoder, DepthStreamEncoder, available, decode, default_codec, encode
from lagless.codecs.frames import paper_frames, real_frames, redwood_sequence, to_paper_map
from lagless.datasets import MissingData
from lagless.tables import print_table

__all__ = ["SEQUENCE_LENGTH", "depth_codecs", "looped", "print_codecs", "synthetic_frames"]

SEQUENCE_LENGTH = 40
"""Frames in the stream's test sequence (the paper's 40 filtered depth images, Sec. V-B.2)."""
_GOP = 10  # the paper's I-frame period
_ENCODE_TARGET_US = 2000.0  # p99 of the default codec on a 160x120 8-bit map [µs]
_SMALL_PASSES = 20  # passes per repeat over the 160x120 maps: enough samples for a p99


def looped(frames: list[np.ndarray], length: int) -> list[np.ndarray]:
    """``length`` frames played forwards and backwards through ``frames``: 0 1 2 3 4 3 2 1 0 ..."""
    if len(frames) == 1:
        return frames * length
    cycle = list(range(len(frames))) + list(range(len(frames) - 2, 0, -1))
    return [frames[cycle[i % len(cycle)]] for i in range(length)]


def synthetic_frames(count: int = 5, seed: int = 0) -> list[np.ndarray]:
    """``count`` synthetic 640x480 uint16 depth frames [mm] (0 = nothing within 1.5 m) of the
    book-and-plank scene seen from 0.6 m above the table, the robot's carriage moving 1 cm
    a frame along x, with 1 mm Gaussian noise."""
    import mujoco

    from lagless.sensors.camera import StereoCameraModel, look_at
    from lagless.sensors.raycast import PixelRays
    from lagless.systems.pointcloud.world import build_book_plank_world

    world = build_book_plank_world()
    position = np.array((0.05, -0.35, 0.6))
    camera = StereoCameraModel(
        width=640, height=480, fx=525.0, fy=525.0, cx=319.5, cy=239.5, baseline=0.1,
        position=(0.05, -0.35, 0.6), rotation=look_at(position, np.array((0.05, 0.0, 0.05))),
    )  # fmt: skip
    rays = PixelRays(world.model, world.data, camera, max_range=1.5, all_rays=True)
    axial = rays.rays @ camera.rotation[:, 2]  # depth per unit of range, each pixel [-]
    x = world.model.jnt_qposadr[mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_JOINT, "x")]
    rng = np.random.default_rng(seed)
    frames = []
    for k in range(count):
        world.data.qpos[x] = 0.01 * k
        mujoco.mj_forward(world.model, world.data)
        hits = rays.cast()
        depth_mm = np.where(
            hits.geom >= 0, hits.dist * axial * 1000.0 + rng.normal(0.0, 1.0, axial.shape), 0.0
        )
        frames.append(np.clip(np.rint(depth_mm), 0, 65535).astype(np.uint16).reshape(480, 640))
    return frames


def _frames() -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], str]:
    """The full-size frames, the 8-bit maps, the 5-frame sequence (8-bit), and what they are."""
    try:
        full = [frame.raw for frame in real_frames()]
        sequence = redwood_sequence()
        return full, paper_frames(), sequence, "real: 9 frames of the shared recordings (5 Redwood, 4 others)"
    except MissingData as exc:
        full = synthetic_frames()
        maps = [to_paper_map(np.where(f > 0, f / 1000.0, np.nan)) for f in full]
        return full, maps, full, f"synthetic: book-and-plank scene, ray cast ({exc})"


def _image_row(codec: str, frames: list[np.ndarray], repeat: int) -> dict[str, Any]:
    sizes = [len(encode(f, codec)) for f in frames]  # also the warm-up pass
    packed = [encode(f, codec) for f in frames]
    for f, data in zip(frames, packed, strict=True):
        if not np.array_equal(decode(data), f):
            raise AssertionError(
                f"{codec} round trip is not bit-exact"
            )  # a benchmark of a broken codec is void
    encode_s = time_each(encode, [(f, codec) for f in frames] * repeat)
    decode_s = time_each(decode, [(d,) for d in packed] * repeat)
    return {
        "frames": len(frames),
        "bytes_mean": float(np.mean(sizes)),
        "bytes_max": int(np.max(sizes)),
        "bytes_min": int(np.min(sizes)),
        "raw_bytes": int(frames[0].nbytes),
        "encode": percentiles(encode_s),
        "decode": percentiles(decode_s),
    }


def _stream_pass(codec: str, sequence: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """One pass of ``sequence`` through a fresh stream encoder and decoder: the cost of each
    encode and decode [s], and each packet's size [bytes]."""
    encoder, decoder = DepthStreamEncoder(codec, gop=_GOP), DepthStreamDecoder()
    packets: list[bytes] = []

    def one(frame: np.ndarray) -> None:
        packets.append(encoder.encode(frame))

    encode_s = time_each(one, [(f,) for f in sequence])
    decode_s = time_each(decoder.decode, [(p,) for p in packets])
    if decoder.stats.decoded != len(sequence):
        raise AssertionError(f"{codec} stream lost frames without loss")
    return encode_s, decode_s, [len(p) for p in packets]


def _stream_row(codec: str, sequence: list[np.ndarray], repeat: int) -> dict[str, Any]:
    _stream_pass(codec, sequence)  # warm-up, not counted
    passes = [_stream_pass(codec, sequence) for _ in range(repeat)]
    sizes = passes[-1][2]
    intra = sizes[::_GOP]
    inter = [s for i, s in enumerate(sizes) if i % _GOP]
    return {
        "frames": len(sequence),
        "bytes_mean": float(np.mean(sizes)),
        "bytes_max": int(np.max(sizes)),
        "bytes_min": int(np.min(sizes)),
        "i_frame_bytes_mean": float(np.mean(intra)),
        "p_frame_bytes_mean": float(np.mean(inter)) if inter else 0.0,
        "encode": percentiles(np.concatenate([p[0] for p in passes])),
        "decode": percentiles(np.concatenate([p[1] for p in passes])),
    }


def depth_codecs(repeat: int) -> dict[str, Any]:
    """Per usable codec: bytes per frame (mean / max / min) and encode / decode p50 / p99 [µs]
    of the 160x120 8-bit maps (``paper_8bit``) and full-size 16-bit frames (``full_16bit``);
    the stream codecs over the 40-frame sequence, 8-bit and 16-bit (``stream_8bit``,
    ``stream_16bit``); the ``default`` codec and the ``targets``."""
    full, maps, sequence, source = _frames()
    sequence_maps = [to_paper_map(np.where(f > 0, f / 1000.0, np.nan)) for f in sequence]
    codecs = available()
    result: dict[str, Any] = {
        "data": source,
        "sequence": f"{len(sequence)} consecutive frames played forwards and backwards to {SEQUENCE_LENGTH}",
        "repeat": repeat,
        "default": default_codec(),
        "paper_8bit": {c: _image_row(c, maps, _SMALL_PASSES * repeat) for c in codecs},
        "full_16bit": {c: _image_row(c, full, repeat) for c in codecs},
        "stream_8bit": {c: _stream_row(c, looped(sequence_maps, SEQUENCE_LENGTH), repeat) for c in codecs},
        "stream_16bit": {
            c: _stream_row(c, looped(sequence, SEQUENCE_LENGTH), max(1, repeat // 5)) for c in codecs
        },
    }
    row = result["paper_8bit"][result["default"]]
    p99 = row["encode"]["p99_us"]
    targets: dict[str, Any] = {
        "default_encode_p99": {
            "text": f"{result['default']} 160x120 8-bit encode p99 < 2 ms",
            "value_us": p99,
            "met": p99 < _ENCODE_TARGET_US,
        }
    }
    if "h264" in codecs:
        h264_bytes = result["paper_8bit"]["h264"]["bytes_mean"]
        targets["default_bytes_vs_h264"] = {
            "text": f"{result['default']} mean bytes <= lossless H.264's ({h264_bytes:.0f})",
            "value": row["bytes_mean"],
            "met": row["bytes_mean"] <= h264_bytes,
        }
    result["targets"] = targets
    return result


def print_codecs(console: Console, result: dict[str, Any]) -> None:
    """The depth codecs' table, from :func:`depth_codecs`'s result."""
    table = Table(
        title="depth codecs (point-cloud paper, Table III: H.264 3.36 kB mean, 1.7 ms)",
        caption=(
            f"data: {result['data']}; stream: {result['sequence']}, IPPP, I every {_GOP}. "
            f"Times p50 / p99 of single calls (repeat {result['repeat']}). "
            f"Default codec: {result['default']}."
        ),
    )
    for column in ("codec", "frames", "bytes mean", "max", "min", "encode p50 / p99", "decode p50 / p99"):
        table.add_column(column, justify="left" if column == "codec" else "right")

    def us(row: dict[str, float]) -> str:
        return f"{row['p50_us']:.0f} / {row['p99_us']:.0f} µs"

    for key, label in (
        ("paper_8bit", "160x120 8-bit"),
        ("full_16bit", "640x480 16-bit"),
        ("stream_8bit", "stream 8-bit"),
        ("stream_16bit", "stream 16-bit"),
    ):
        for codec, row in result[key].items():
            extra = (
                f" (I {row['i_frame_bytes_mean']:.0f}, P {row['p_frame_bytes_mean']:.0f})"
                if "i_frame_bytes_mean" in row
                else ""
            )
            table.add_row(
                f"{label}: {codec}",
                str(row["frames"]),
                f"{row['bytes_mean']:.0f}{extra}",
                str(row["bytes_max"]),
                str(row["bytes_min"]),
                us(row["encode"]),
                us(row["decode"]),
            )
        table.add_section()
    for target in result["targets"].values():
        table.add_row(f"target: {target['text']}", "", "", "", "", "yes" if target["met"] else "no", "")
    print_table(console, table)
