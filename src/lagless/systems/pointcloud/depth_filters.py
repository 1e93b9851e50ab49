"""Prefiltering of ToF depth maps (Sec. III-C, point-cloud paper) and the geometry update rate.

The paper's chain, applied to every depth map before it becomes the point-cloud model:

1. a 5x5 median filter against outliers (:func:`median5`),
2. a per-pixel temporal average over N = round(50 / r) frames, r the geometry update
   rate (:class:`TemporalAverage`, :func:`frames_for_rate`, Sec. III-E.1),
3. hole filling by isotropic diffusion with the kernels A and B of eq. (1)
   (:func:`inpaint`, after Oliveira et al., "Fast digital image inpainting", ref. [27]).

:class:`DepthPrefilter` holds the temporal state and runs the chain on each frame.

Depth maps are float arrays (H, W) in metres. A pixel is *invalid* where it is NaN, ±inf
or <= 0 (the paper's ToF camera gives 0 for no measurement). All functions here return
float64 maps with NaN marking the pixels that are still invalid.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from typing import Literal, NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import ndimage

from lagless.errors import ConfigError
from lagless.systems.pointcloud.deprojection import ToFIntrinsics, valid_mask

__all__ = [
    "INPAINT_KERNEL_A",
    "INPAINT_KERNEL_B",
    "TOF_FRAME_RATE_HZ",
    "DepthPrefilter",
    "InpaintKernel",
    "PrefilterResult",
    "TemporalAverage",
    "frames_for_rate",
    "geometry_update_rate",
    "inpaint",
    "median5",
    "prefilter",
]

# eq. (1), point-cloud paper (kernels of ref. [27]); the text prints them row by row as
# "a b a / b 0 b / a b a" and "c c c / c 0 c / c c c". Each is a weighted mean of the 8
# neighbours: 4a + 4b = 1 and 8c = 1, with zero weight on the centre pixel.
_A, _B, _C = 0.073235, 0.176765, 0.125
INPAINT_KERNEL_A = np.array([[_A, _B, _A], [_B, 0.0, _B], [_A, _B, _A]])
INPAINT_KERNEL_B = np.array([[_C, _C, _C], [_C, 0.0, _C], [_C, _C, _C]])
INPAINT_KERNEL_A.setflags(write=False)
INPAINT_KERNEL_B.setflags(write=False)

#: the ToF frame rate of the paper's system [Hz] (Sec. III-E.1)
TOF_FRAME_RATE_HZ = 50.0
#: bytes of scratch memory per chunk of rows in :func:`median5`
_MEDIAN_CHUNK_BYTES = 1 << 23


def _as_depth(depth: np.ndarray, name: str = "depth map") -> np.ndarray:
    """A float64 copy (H, W) of ``depth`` [m] with every invalid pixel set to NaN."""
    d = np.array(depth, dtype=float)
    if d.ndim != 2:
        raise ConfigError(f"{name} must be a 2-D array (height, width), got shape {d.shape}")
    with np.errstate(invalid="ignore"):
        d[~(np.isfinite(d) & (d > 0))] = np.nan
    return d


def median5(depth: np.ndarray) -> np.ndarray:
    """The 5x5 median of a depth map (H, W) [m] (Sec. III-C, point-cloud paper).

    Invalid pixels (NaN, ±inf, <= 0) do not vote, and neither does anything beyond the
    image border (the window is cut there). A pixel gets the median of the valid pixels
    in its 5x5 window, so an invalid pixel with valid neighbours is filled; a pixel with
    no valid pixel in its window stays invalid (NaN). With an even number of votes the
    median is the mean of the two middle values. Single-pixel spikes (salt noise) vanish.
    """
    d = _as_depth(depth)
    h, w = d.shape
    padded = np.pad(d, 2, constant_values=np.nan)  # outside the image: no vote
    out = np.empty_like(d)
    rows_per_chunk = max(1, _MEDIAN_CHUNK_BYTES // (25 * 8 * w))
    for r0 in range(0, h, rows_per_chunk):
        r1 = min(h, r0 + rows_per_chunk)
        window = sliding_window_view(padded[r0 : r1 + 4], (5, 5)).reshape(r1 - r0, w, 25)
        ordered = np.sort(window, axis=-1)  # NaNs sort last
        votes = np.count_nonzero(~np.isnan(window), axis=-1)
        lo = np.take_along_axis(ordered, np.maximum((votes - 1) // 2, 0)[..., None], axis=-1)[..., 0]
        hi = np.take_along_axis(ordered, np.maximum(votes // 2, 0)[..., None], axis=-1)[..., 0]
        out[r0:r1] = np.where(votes > 0, 0.5 * (lo + hi), np.nan)
    return out


def geometry_update_rate(tool_speed_m_s: float) -> float:
    """The geometry update rate r [Hz] for a slave (tool) speed [m/s]; eq. (4), point-cloud paper.

    r = min(2 + v_s, 25) with v_s in cm/s, as the paper writes it: the speed is converted
    from m/s to cm/s here, and only here.
    """
    v = float(tool_speed_m_s)
    if not (math.isfinite(v) and v >= 0):
        raise ConfigError(f"tool speed must be a finite magnitude >= 0 [m/s], got {tool_speed_m_s!r}")
    v_cm_s = 100.0 * v  # m/s → cm/s, the paper's unit in eq. (4)
    return min(2.0 + v_cm_s, 25.0)  # eq. (4), point-cloud paper


def frames_for_rate(rate_hz: float, frame_rate_hz: float = TOF_FRAME_RATE_HZ) -> int:
    """The length N of the temporal average for geometry update rate r [Hz] (Sec. III-E.1).

    N = round(50 / r), at least 1; 50 Hz is the ToF frame rate (``frame_rate_hz``).
    Rounding is half up (20 Hz → 2.5 → 3), as MATLAB's/C's round; Python's round would give 2.
    """
    r, f = float(rate_hz), float(frame_rate_hz)
    if not (math.isfinite(r) and r > 0):
        raise ConfigError(f"geometry update rate must be finite and > 0 [Hz], got {rate_hz!r}")
    if not (math.isfinite(f) and f > 0):
        raise ConfigError(f"ToF frame rate must be finite and > 0 [Hz], got {frame_rate_hz!r}")
    return max(1, math.floor(f / r + 0.5))


class TemporalAverage:
    """Per-pixel running average of the last N depth maps (Sec. III-C, point-cloud paper).

    Only valid samples count: a pixel's average is the mean of its valid values among the
    last N frames, and NaN if it had none. :meth:`push` mutates the buffer and returns the
    current average. A caller that reads it once per geometry update (every N frames at
    50 Hz) gets the paper's block average "for every N frames".

    frames: N, the number of frames averaged (>= 1)
    capacity: how many frames are kept (>= frames), so that a later, larger N (after
        :meth:`set_frames`) can use the frames already seen; default ``frames``

    Simplification: the average is recomputed from the stored frames on every push
    (N <= 25 frames in the paper) instead of a running sum, so it never drifts.
    """

    def __init__(self, frames: int, capacity: int | None = None) -> None:
        self._frames = self._check_frames(frames)
        cap = self._frames if capacity is None else self._check_frames(capacity, "capacity")
        self._buffer: deque[np.ndarray] = deque(maxlen=max(cap, self._frames))

    @staticmethod
    def _check_frames(frames: int, name: str = "frames") -> int:
        if isinstance(frames, bool) or not isinstance(frames, int | np.integer) or frames < 1:
            raise ConfigError(f"temporal average {name} must be an integer >= 1, got {frames!r}")
        return int(frames)

    @property
    def frames(self) -> int:
        """N, the number of frames averaged."""
        return self._frames

    def __len__(self) -> int:
        """How many frames are stored now."""
        return len(self._buffer)

    def set_frames(self, frames: int) -> None:
        """Average the last ``frames`` frames from now on (grows the capacity if needed)."""
        self._frames = self._check_frames(frames)
        if self._frames > (self._buffer.maxlen or 0):
            self._buffer = deque(self._buffer, maxlen=self._frames)

    def reset(self) -> None:
        """Forget all frames."""
        self._buffer.clear()

    def push(self, depth: np.ndarray) -> np.ndarray:
        """Add a depth map (H, W) [m]; the per-pixel mean of the valid samples of the last N frames."""
        self.add(depth)
        return self.mean()

    def add(self, depth: np.ndarray) -> None:
        """Add a depth map (H, W) [m] (:meth:`mean` averages it in when asked)."""
        d = _as_depth(depth)
        if self._buffer and self._buffer[-1].shape != d.shape:
            raise ConfigError(
                f"depth map shape {d.shape} differs from the previous frames' {self._buffer[-1].shape}; "
                "call reset() first"
            )
        self._buffer.append(d)

    def mean(self) -> np.ndarray:
        """The per-pixel mean of the valid samples of the last N frames (NaN where none;
        :class:`ConfigError` before the first frame)."""
        if not self._buffer:
            raise ConfigError("the temporal average has no frame yet")
        total = np.zeros_like(self._buffer[-1])
        count = np.zeros(total.shape, dtype=np.int64)
        for frame in list(self._buffer)[-self._frames :]:
            ok = ~np.isnan(frame)
            total += np.where(ok, frame, 0.0)  # the same sums as adding the valid ones only
            count += ok
        with np.errstate(invalid="ignore", divide="ignore"):
            mean: np.ndarray = np.where(count > 0, total / count, np.nan)
        return mean


_NEIGHBOURS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0)]
InpaintKernel = Literal["A", "B", "alternate"]


def _check_iterations(iterations: int) -> int:
    if isinstance(iterations, bool) or not isinstance(iterations, int | np.integer) or iterations < 0:
        raise ConfigError(f"inpainting iterations must be an integer >= 0, got {iterations!r}")
    return int(iterations)


def inpaint(
    depth: np.ndarray, iterations: int = 100, kernel: InpaintKernel = "alternate", tol: float = 1e-6
) -> np.ndarray:
    """Fill the holes of a depth map (H, W) [m] by isotropic diffusion (Sec. III-C, eq. (1)).

    Every hole pixel (invalid: NaN, ±inf, <= 0) is replaced, again and again, by the
    kernel-weighted mean of its 8 neighbours (a convolution with A or B restricted to the
    holes, as in ref. [27]); valid pixels keep their values exactly. It stops after
    ``iterations`` rounds or when no hole changes by more than ``tol`` [m] in a round
    (the paper says "several rounds"; 100 is our default).

    kernel: "A", "B", or "alternate" (A, B, A, ...; the default). The paper names both A
        and B; ref. [27] gives them as two alternatives. Both are weighted means that
        reproduce affine depth ramps, so their results differ very little.

    Choices and simplifications, named:

    - the hole pixels start at the value of their nearest valid pixel (a Euclidean
      distance transform) instead of ref. [27]'s cleared values, so every hole is filled
      after any number of rounds and the diffusion only smooths; a map with no valid
      pixel at all is returned unchanged (all NaN);
    - rounds are Jacobi sweeps (all holes updated from the previous round);
    - at the image border the kernel is cut to the pixels inside and renormalised, so a
      ramp that reaches the border is reproduced only approximately there.
    """
    _check_iterations(iterations)
    if kernel not in ("A", "B", "alternate"):
        raise ConfigError(f"inpainting kernel must be 'A', 'B' or 'alternate', got {kernel!r}")
    if not (math.isfinite(tol) and tol >= 0):
        raise ConfigError(f"inpainting tolerance must be finite and >= 0 [m], got {tol!r}")
    d = _as_depth(depth)
    holes = np.isnan(d)
    if not holes.any() or holes.all():
        return d
    h, w = d.shape
    nearest = ndimage.distance_transform_edt(holes, return_distances=False, return_indices=True)
    values = d[nearest[0], nearest[1]].reshape(-1)  # valid pixels map to themselves
    hole_r, hole_c = np.nonzero(holes)
    hole_flat = hole_r * w + hole_c
    dr = np.array([o[0] for o in _NEIGHBOURS])
    dc = np.array([o[1] for o in _NEIGHBOURS])
    nbr_r = hole_r[:, None] + dr[None, :]
    nbr_c = hole_c[:, None] + dc[None, :]
    inside = (nbr_r >= 0) & (nbr_r < h) & (nbr_c >= 0) & (nbr_c < w)
    nbr_flat = np.where(inside, nbr_r * w + nbr_c, 0)
    chosen = {"A": [INPAINT_KERNEL_A], "B": [INPAINT_KERNEL_B]}.get(
        kernel, [INPAINT_KERNEL_A, INPAINT_KERNEL_B]
    )
    weights = []
    for k in chosen:
        wk = inside * np.array([k[1 + r, 1 + c] for r, c in _NEIGHBOURS])[None, :]  # eq. (1)
        total = wk.sum(axis=1, keepdims=True)
        weights.append(np.divide(wk, total, out=np.zeros_like(wk), where=total > 0))
    # every hole has a neighbour inside the image: a 1x1 map is all hole or no hole (returned above)
    for it in range(int(iterations)):
        new = np.einsum("ij,ij->i", values[nbr_flat], weights[it % len(weights)])
        change = float(np.max(np.abs(new - values[hole_flat])))
        values[hole_flat] = new
        if change <= tol:
            break
    out: np.ndarray = values.reshape(h, w)
    return out


class PrefilterResult(NamedTuple):
    """One prefiltered depth map.

    depth: filtered depth map (H, W) [m]; NaN only where nothing could be filled
    filled: True where this frame had no valid measurement but the output has a value,
        filled by the median, the temporal average or inpainting (H, W)
    frames: N, the number of frames the temporal average used
    """

    depth: np.ndarray
    filled: np.ndarray
    frames: int


class DepthPrefilter:
    """The paper's prefilter chain on a stream of ToF frames: median → temporal average → inpainting.

    intrinsics: the camera (image size and valid range [m]; pixels outside it are invalid)
    inpaint_iterations: diffusion rounds per frame (see :func:`inpaint`)
    frame_rate_hz: the ToF frame rate [Hz] that sets N = round(frame_rate / r)

    :meth:`process` mutates the temporal state. A bad frame (not a float array [m], wrong
    shape, empty, or without a single valid pixel) raises one :class:`ConfigError` line
    and leaves the state untouched, so a running loop can catch it and go on. Where the
    input frame is valid the output is never NaN. A subclass may put another median in
    :meth:`median` (the rest of the chain is the same).
    """

    @staticmethod
    def median(depth: np.ndarray) -> np.ndarray:
        """The chain's outlier filter on one frame (H, W) [m], NaN invalid: :func:`median5`."""
        return median5(depth)

    def __init__(
        self,
        intrinsics: ToFIntrinsics,
        inpaint_iterations: int = 100,
        frame_rate_hz: float = TOF_FRAME_RATE_HZ,
    ) -> None:
        if not isinstance(intrinsics, ToFIntrinsics):
            raise ConfigError(f"intrinsics must be a ToFIntrinsics, got {type(intrinsics).__name__}")
        frames_for_rate(1.0, frame_rate_hz)  # validates the frame rate
        self.intrinsics = intrinsics
        self.inpaint_iterations = _check_iterations(inpaint_iterations)
        self.frame_rate_hz = float(frame_rate_hz)
        # keep enough frames for the slowest update rate of eq. (4), 2 Hz → N = 25
        self._average = TemporalAverage(1, capacity=frames_for_rate(2.0, frame_rate_hz))
        self._pushed = False  # whether a frame went into the temporal average since the reset
        self._measured = np.zeros(intrinsics.shape, dtype=bool)
        self._frames = 1

    def reset(self) -> None:
        """Forget the frames of the temporal average."""
        self._average.reset()
        self._pushed = False

    def process(self, depth: np.ndarray, rate_hz: float) -> PrefilterResult:
        """Filter one depth frame (H, W) [m] for geometry update rate ``rate_hz`` [Hz]:
        :meth:`push`, then :meth:`current`."""
        self.push(depth, rate_hz)
        return self.current()

    def push(self, depth: np.ndarray, rate_hz: float) -> None:
        """Take one depth frame (H, W) [m] into the median and the temporal average (the
        steps every frame needs; inpainting waits for :meth:`current`)."""
        frames = frames_for_rate(rate_hz, self.frame_rate_hz)
        raw = np.asarray(depth)
        if raw.dtype.kind != "f":
            raise ConfigError(
                f"depth frame must be a float array in metres, got dtype {raw.dtype} "
                "(convert a uint16 frame in mm with depth_mm * 1e-3)"
            )
        if raw.size == 0:
            raise ConfigError("depth frame is empty")
        if raw.shape != self.intrinsics.shape:
            raise ConfigError(
                f"depth frame must have shape {self.intrinsics.shape} (height, width), got {raw.shape}"
            )
        measured = valid_mask(raw, self.intrinsics)
        if not measured.any():
            lo, hi = self.intrinsics.min_range, self.intrinsics.max_range
            raise ConfigError(f"depth frame has no valid pixel (all NaN, 0 or outside {lo}-{hi} m)")
        d = np.where(measured, raw, np.nan)
        self._average.set_frames(frames)
        self._average.add(self.median(d))  # averaged when current() is asked
        self._pushed = True
        self._measured = measured
        self._frames = frames

    @property
    def averaged_frames(self) -> int:
        """Frames in the temporal average now (at most N)."""
        return min(len(self._average), self._frames) if self._pushed else 0

    def current(self) -> PrefilterResult:
        """The inpainted temporal average of the frames pushed so far (ConfigError before any)."""
        if not self._pushed:
            raise ConfigError("no depth frame has been pushed yet")
        out = inpaint(self._average.mean(), self.inpaint_iterations)
        return PrefilterResult(out, ~self._measured & ~np.isnan(out), self._frames)


def prefilter(
    frames: Iterable[np.ndarray], intrinsics: ToFIntrinsics, rate_hz: float, inpaint_iterations: int = 100
) -> PrefilterResult:
    """Run a fresh :class:`DepthPrefilter` over consecutive frames [m]; the result of the last one."""
    chain = DepthPrefilter(intrinsics, inpaint_iterations)
    result: PrefilterResult | None = None
    for frame in frames:
        result = chain.process(frame, rate_hz)
    if result is None:
        raise ConfigError("prefilter needs at least one depth frame")
    return result
