"""The trajectory normal ``n_T`` (Sec. III-C of the vision-augmented MMT paper).

Sliding on a rigid surface, the tip moves along it, so the surface normal is perpendicular
to the recent path. :class:`ContactBuffer` is the paper's spatial filter: it keeps up to
``n_b`` contact points spread along the path over the spatial constant ``d_T`` and
estimates the normal from the two of them that lie farthest apart within ``d_T``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lagless.config import check_range
from lagless.errors import ConfigError
from lagless.systems.planar.sources import NO_ESTIMATE, SourceEstimate, planar

__all__ = ["ContactBuffer"]

FloatArray = npt.NDArray[np.float64]


class ContactBuffer:
    """Contact points along the recent path, and the normal they imply.

    capacity: ``n_b``, the most points kept (at least 2)
    spatial_constant: ``d_T`` [m], the span the points cover
    max_measure: the estimate is reliable only if the error measure of eq. (1) is below this
    min_spread: ... and only if the chosen pair is at least this fraction of ``d_T`` apart

    Replacement rule, applied by :meth:`add` (the paper leaves it open):

    1. The newest entry always is the latest contact point. When a new point arrives, the
       previous newest entry stays only if it is at least ``d_T / (n_b - 1)`` from every
       other kept point; otherwise that stretch of path is already covered and it is
       dropped. A tip resting in place therefore keeps only two points, and kept points
       are spaced along the path however slowly or often it is sampled.
    2. Points farther than ``d_T`` from the newest are dropped: the buffer describes the
       path within ``d_T`` of the current contact point (so, moving steadily one way, it
       trails the tip by up to ``d_T``; this is the hysteresis the paper reports).
    3. If more than ``n_b`` points remain (the path went back and forth), the most crowded
       one goes: the older of the closest pair, never the newest.
    """

    def __init__(
        self,
        capacity: int = 50,
        spatial_constant: float = 0.015,
        max_measure: float = 0.25,
        min_spread: float = 0.75,
    ) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or not 2 <= capacity <= 100_000:
            raise ConfigError(f"capacity must be a whole number in [2, 100000], got {capacity!r}")
        check_range("spatial_constant [m]", spatial_constant, 0.0, 10.0, low_open=True)
        check_range("max_measure [-]", max_measure, 0.0, 1e6)
        check_range("min_spread [-]", min_spread, 0.0, 1.0)
        self.capacity = capacity
        self.spatial_constant = float(spatial_constant)
        self.max_measure = float(max_measure)
        self.min_spread = float(min_spread)
        self.spacing = self.spatial_constant / (capacity - 1)
        """The least distance between kept points, newest aside [m]."""
        self._points = np.empty((capacity + 1, 2))
        self._count = 0

    def __len__(self) -> int:
        return self._count

    @property
    def points(self) -> FloatArray:
        """A copy of the kept points, oldest first (n, 2) [m]."""
        return self._points[: self._count].copy()

    def clear(self) -> None:
        """Forget all points (call when contact is lost)."""
        self._count = 0

    def add(self, point: npt.ArrayLike) -> None:
        """Add the latest contact point (2,) [m] by the replacement rule of the class."""
        p = planar(point, "point")
        pts = self._points
        n = self._count
        if n >= 2:  # rule 1: keep the previous newest only where it covers new ground
            gaps = pts[: n - 1] - pts[n - 1]
            if np.einsum("ij,ij->i", gaps, gaps).min() < self.spacing**2:
                n -= 1
        pts[n] = p
        n += 1
        offsets = pts[:n] - p
        far = np.einsum("ij,ij->i", offsets, offsets) > self.spatial_constant**2
        if far.any():  # rule 2: only the path within d_T of the newest point
            kept = pts[:n][~far]
            n = len(kept)
            pts[:n] = kept
        if n > self.capacity:  # rule 3: drop the most crowded point, never the newest
            d2 = self._squared_distances(pts[:n])
            np.fill_diagonal(d2, np.inf)
            nearest = d2[:-1].min(axis=1)
            drop = int(np.argmin(nearest))
            pts[drop : n - 1] = pts[drop + 1 : n].copy()
            n -= 1
        self._count = n

    @staticmethod
    def _squared_distances(pts: FloatArray) -> FloatArray:
        """The matrix of squared distances between the points (n, n) [m²]."""
        x, y = pts[:, 0], pts[:, 1]
        d2: FloatArray = np.subtract.outer(x, x)
        dy = np.subtract.outer(y, y)
        d2 *= d2
        dy *= dy
        d2 += dy
        return d2

    def estimate(self, reference_normal: npt.ArrayLike | None) -> SourceEstimate:
        """The trajectory normal ``n_T`` and its reliability.

        reference_normal: a rough inward normal (2,) (for example ``n_F`` or the previous
        model normal) that fixes the sign: ``n_T`` is perpendicular to the chosen segment and
        points the same way as the reference (into the surface). None: no value is given.

        The chosen pair is the farthest-apart pair of points whose distance is at most
        ``d_T``. The measure is eq. (1), ``sqrt(Σ d_i²) / L``, with ``d_i`` the distance of
        point i to the line through the pair and ``L`` the pair's distance, the largest
        distance in the buffer that respects ``d_T``. Reliable iff the measure is below
        ``max_measure`` and ``L >= min_spread · d_T``.
        """
        n = self._count
        if n < 2:
            return NO_ESTIMATE
        pts = self._points[:n]
        d2 = self._squared_distances(pts)
        d2[d2 > self.spatial_constant**2] = -1.0
        i, j = divmod(int(np.argmax(d2)), n)
        length = math.sqrt(d2[i, j])
        if not length > 0.0:
            return NO_ESTIMATE
        tx, ty = (pts[j] - pts[i]) / length
        normal = np.array((-ty, tx))
        d = (pts - pts[i]) @ normal  # signed distance of each point to the line
        measure = math.sqrt(float(d @ d)) / length  # eq. (1), vision-augmented MMT paper
        if reference_normal is None:
            return SourceEstimate(None, False, measure)
        reference = planar(reference_normal, "reference_normal")
        if normal @ reference < 0.0:
            normal = -normal
        reliable = measure < self.max_measure and length >= self.min_spread * self.spatial_constant
        return SourceEstimate(normal, reliable, measure)
