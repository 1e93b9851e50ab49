"""The vision source ``p_V``, ``n_V`` (Sec. III-D of the vision-augmented MMT paper).

Each disparity frame, a plane is searched in a small image region around the projection of
the tool tip: the region's valid pixels are deprojected to 3-D points and a plane fitted by
RANSAC (:func:`~lagless.systems.planar.ransac.fit_plane`). Its inlier ratio is the reliability
measure. The raw estimates are noisy, so both are low-pass filtered (first order, 1 Hz
in the paper), which limits this source to quasi-static use.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.config import check_range
from lagless.errors import ConfigError
from lagless.sensors.camera import StereoCameraModel
from lagless.systems.planar.ransac import DegenerateInput, fit_plane
from lagless.systems.planar.sources import NO_ESTIMATE, SourceEstimate

__all__ = ["VisionFrame", "VisionPlaneSource"]

FloatArray = npt.NDArray[np.float64]


class VisionFrame(NamedTuple):
    """The unfiltered outcome of one frame's local plane search.

    reliable: whether the frame passed the reliability rule
    inlier_ratio: the fitted plane's inlier ratio [-] (nan if no plane was fitted)
    valid_fraction: valid pixels over the nominal region size [-]
    p: the surface point on the tip's camera ray, x/y (2,) [m], or None
    n: the inward normal projected to x/y, unit (2,) [-], or None
    """

    reliable: bool
    inlier_ratio: float
    valid_fraction: float
    p: FloatArray | None
    n: FloatArray | None


_NO_FRAME = VisionFrame(False, math.nan, 0.0, None, None)


class VisionPlaneSource:
    """Local plane search around the tip in a disparity image, low-pass filtered.

    threshold: RANSAC inlier distance [m]
    region: (width, height) of the search region around the tip's pixel [px]
    min_inlier_ratio: a frame is reliable iff its inlier ratio exceeds this [-]
    cutoff_hz: bandwidth of the first-order low-pass filter on ``p_V`` and ``n_V`` [Hz]
    min_valid_fraction: a frame also needs at least this fraction of the region's pixels
        valid [-] (an occluded or textureless region is unreliable)
    rng: the RANSAC sample source (None: ``np.random.default_rng(0)``)
    """

    def __init__(
        self,
        threshold: float = 0.004,
        region: tuple[int, int] = (40, 20),
        min_inlier_ratio: float = 0.65,
        cutoff_hz: float = 1.0,
        *,
        min_valid_fraction: float = 0.3,
        max_tilt_deg: float = 30.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        check_range("vision threshold [m]", threshold, 0.0, 1.0, low_open=True)
        width, height = region
        if not all(isinstance(k, int) and not isinstance(k, bool) and 3 <= k <= 4096 for k in region):
            raise ConfigError(f"region must be two whole numbers of pixels in [3, 4096], got {region!r}")
        check_range("min_inlier_ratio [-]", min_inlier_ratio, 0.0, 1.0)
        check_range("cutoff_hz [Hz]", cutoff_hz, 0.0, 1e6, low_open=True)
        check_range("min_valid_fraction [-]", min_valid_fraction, 0.0, 1.0)
        check_range("max_tilt_deg [°]", max_tilt_deg, 0.0, 90.0)
        # Our addition to the paper's rule: in the planar task only a (nearly) vertical
        # surface can be touched, so a fitted plane tilted more than this from vertical
        # (the table, the arm seen from above) is not a surface estimate.
        self.min_horizontal = math.cos(math.radians(max_tilt_deg))
        self.threshold = float(threshold)
        self.region = (width, height)
        self.min_inlier_ratio = float(min_inlier_ratio)
        self.cutoff_hz = float(cutoff_hz)
        self.min_valid_fraction = float(min_valid_fraction)
        self._rng = np.random.default_rng(0) if rng is None else rng
        self._frame = _NO_FRAME
        self._p: FloatArray | None = None  # filter state
        self._n: FloatArray | None = None  # filter state (unnormalised mean direction)
        self._t_filter = -math.inf  # time of the last reliable frame [s]
        self._t_frame = -math.inf  # time of the last frame [s]

    @property
    def last_frame(self) -> VisionFrame:
        """The unfiltered outcome of the latest frame."""
        return self._frame

    def reset(self) -> None:
        """Forget the filter state and the latest frame."""
        self._frame = _NO_FRAME
        self._p = self._n = None
        self._t_filter = self._t_frame = -math.inf

    def search(
        self, disparity: npt.ArrayLike, camera: StereoCameraModel, tip_position: npt.ArrayLike
    ) -> VisionFrame:
        """The local plane search of one frame, around the tip's pixel (unfiltered; this
        source's state is left alone, but for the RANSAC generator's draws).

        disparity: (H, W) [px], NaN (or <= 0) for pixels without a match
        camera: the stereo camera that took it
        tip_position: the tool tip in the world frame (3,) [m]
        """
        image = np.asarray(disparity, dtype=float)
        if image.shape != (camera.height, camera.width):
            raise ConfigError(
                f"disparity must have the camera's shape {(camera.height, camera.width)}, got {image.shape}"
            )
        tip = np.asarray(tip_position, dtype=float)
        if tip.shape != (3,) or not np.isfinite(tip).all():
            raise ConfigError(f"tip_position must be 3 finite numbers, got {tip_position!r}")
        return self._search(image, camera, tip)

    def _search(self, disparity: FloatArray, camera: StereoCameraModel, tip: FloatArray) -> VisionFrame:
        uv, depth = camera.project(tip)
        u, v = float(uv[0, 0]), float(uv[0, 1])
        if not (depth[0] > 0.0 and math.isfinite(u) and math.isfinite(v)):
            return _NO_FRAME  # the tip is behind the camera
        uc, vc = round(u), round(v)
        if not (0 <= uc < camera.width and 0 <= vc < camera.height):
            return _NO_FRAME  # the tip is outside the image
        width, height = self.region
        u0, v0 = max(uc - width // 2, 0), max(vc - height // 2, 0)
        u1, v1 = min(uc - width // 2 + width, camera.width), min(vc - height // 2 + height, camera.height)
        patch = disparity[v0:v1, u0:u1]
        rows, cols = np.nonzero(np.isfinite(patch) & (patch > 0.0))
        valid_fraction = len(rows) / (width * height)
        if valid_fraction < self.min_valid_fraction or len(rows) < 3:
            return VisionFrame(False, math.nan, valid_fraction, None, None)
        points = camera.deproject(cols + u0, rows + v0, patch[rows, cols])
        try:
            fit = fit_plane(points, self.threshold, rng=self._rng)
        except DegenerateInput:
            return VisionFrame(False, math.nan, valid_fraction, None, None)
        ratio = fit.inlier_ratio
        centre = np.asarray(camera.position, dtype=float)
        normal = fit.normal
        if normal @ centre + fit.offset > 0.0:  # the camera is in front: point away from it
            normal = -normal
        offset = -float(normal @ fit.point)
        ray = tip - centre  # the camera ray through the tip's pixel
        along = float(normal @ ray)
        horizontal = math.hypot(normal[0], normal[1])
        # a ray (nearly) parallel to the plane meets it nowhere useful; a floor has no x/y normal
        if not (along > 1e-3 * float(np.linalg.norm(ray)) and horizontal >= self.min_horizontal):
            return VisionFrame(False, ratio, valid_fraction, None, None)
        hit = centre - (normal @ centre + offset) / along * ray
        n_xy = normal[:2] / horizontal
        return VisionFrame(ratio > self.min_inlier_ratio, ratio, valid_fraction, hit[:2].copy(), n_xy)

    def update(
        self, t: float, disparity: npt.ArrayLike, camera: StereoCameraModel, tip_position: npt.ArrayLike
    ) -> None:
        """Process one frame at time ``t`` [s]: :meth:`search`, then :meth:`accept`."""
        if not (math.isfinite(t) and t >= self._t_frame):
            raise ConfigError(f"frame time must be finite and not go back, got {t!r} after {self._t_frame!r}")
        self.accept(t, self.search(disparity, camera, tip_position))

    def accept(self, t: float, frame: VisionFrame) -> None:
        """Take the outcome of one frame's :meth:`search` at time ``t`` [s] (it may have been
        searched elsewhere, for example in a :class:`~lagless.systems.planar.vision_worker.VisionWorker`).

        A reliable frame moves the filter state towards its estimates by
        ``1 - exp(-2π f_c Δt)``, the exact discretisation of the first-order filter over
        ``Δt``, the time since the last reliable frame; the first reliable frame seeds the
        state. Unreliable frames leave it alone.
        """
        if not (math.isfinite(t) and t >= self._t_frame):
            raise ConfigError(f"frame time must be finite and not go back, got {t!r} after {self._t_frame!r}")
        self._t_frame = t
        self._frame = frame
        if not frame.reliable or frame.p is None or frame.n is None:
            return
        if self._p is None or self._n is None:
            self._p, self._n = frame.p.copy(), frame.n.copy()
        else:
            alpha = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * (t - self._t_filter))
            self._p += alpha * (frame.p - self._p)
            self._n += alpha * (frame.n - self._n)
        self._t_filter = t

    def estimate(self) -> tuple[SourceEstimate, SourceEstimate]:
        """``(p_V, n_V)``: the filtered estimates, reliable iff the latest frame was.

        The measure of both is the latest frame's inlier ratio [-]. The values are the
        filter state (None before the first reliable frame), even when unreliable.
        """
        if self._p is None or self._n is None:
            nothing = NO_ESTIMATE._replace(measure=self._frame.inlier_ratio)
            return nothing, nothing
        norm = math.hypot(self._n[0], self._n[1])
        reliable = self._frame.reliable and norm > 1e-9
        ratio = self._frame.inlier_ratio
        n = self._n / norm if norm > 0.0 else None
        return SourceEstimate(self._p.copy(), reliable, ratio), SourceEstimate(n, reliable, ratio)
