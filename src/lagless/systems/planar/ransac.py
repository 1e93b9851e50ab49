"""RANSAC plane fit on a 3-D point cloud (the local plane search of Sec. III-D).

The vision source of the vision-augmented MMT paper fits a plane to the points deprojected
from a small disparity-image region around the tool tip, with RANSAC. :func:`fit_plane`
draws all candidate triples at once and builds every hypothesis with one cross product, then
scores them in batches, one matrix product each, until the standard bound says enough were
tried, so a 40x20 px region fits in well under a millisecond. The best hypothesis is
refined by least squares on its inliers.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError, LaglessError

__all__ = ["DegenerateInput", "PlaneFit", "fit_plane"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_BATCH = 64  # hypotheses scored per matrix product
_RANK_TOL = 1e-9  # relative singular value below which points count as collinear
_REFINEMENTS = 3  # least-squares refinement rounds at most


class DegenerateInput(LaglessError, ValueError):
    """The data admit no plane: too few points, non-finite values, or all points on a line."""


class PlaneFit(NamedTuple):
    """A fitted plane ``normal · x + offset = 0``.

    normal: unit normal (3,) [-], signed so that the origin lies on its positive side
        (``offset >= 0``)
    offset: the plane's signed distance term [m]
    inliers: which input points lie within the threshold of the plane (N,)
    """

    normal: FloatArray
    offset: float
    inliers: BoolArray

    @property
    def inlier_ratio(self) -> float:
        """The fraction of the points that are inliers [-]."""
        return float(np.count_nonzero(self.inliers)) / max(len(self.inliers), 1)

    @property
    def point(self) -> FloatArray:
        """The point of the plane closest to the origin (3,) [m]."""
        p: FloatArray = -self.offset * self.normal
        return p


def _needed_iterations(inlier_ratio: float, confidence: float) -> float:
    """The standard RANSAC bound: samples needed to draw one all-inlier triple with the
    given confidence, ``log(1 - confidence) / log(1 - w³)`` (inf if w is tiny)."""
    if inlier_ratio >= 1.0:
        return 1.0
    denominator = math.log1p(-(inlier_ratio**3))
    if denominator == 0.0:
        return math.inf
    return math.log1p(-confidence) / denominator


def _check_arguments(points: FloatArray, threshold: float, max_iterations: int, confidence: float) -> None:
    if points.ndim != 2 or points.shape[1] != 3:
        raise ConfigError(f"points must have shape (N, 3), got {points.shape}")
    if isinstance(threshold, bool) or not (math.isfinite(threshold) and threshold > 0.0):
        raise ConfigError(f"threshold [m] must be a finite number > 0, got {threshold!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
        raise ConfigError(f"max_iterations must be a whole number >= 1, got {max_iterations!r}")
    if not (0.0 < confidence < 1.0):
        raise ConfigError(f"confidence must be in (0, 1), got {confidence!r}")


def _search(
    centred: FloatArray, samples: npt.NDArray[np.int64], threshold: float, confidence: float, scale: float
) -> tuple[FloatArray, int]:
    """The best hypothesis ``(normal, offset)`` (4,) of the sampled triples and its inlier
    count (-1 if no triple spans a plane), scored in batches until the bound is met.

    scale: the points' mean squared spread [m²]; a triple whose cross product is below
    ``1e-9`` of it is taken as collinear. Scoring runs in float32 (the coordinates are
    centred, so the rounding is far below any useful threshold).
    """
    n = len(centred)
    triples = centred[samples]  # (M, 3 points, 3)
    a = triples[:, 0]
    normals = np.cross(triples[:, 1] - a, triples[:, 2] - a)  # all hypotheses at once
    norms = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    usable = norms > _RANK_TOL * scale
    planes = np.empty((len(samples), 4))
    np.divide(normals, np.where(usable, norms, 1.0)[:, None], out=planes[:, :3])
    planes[:, 3] = -np.einsum("ij,ij->i", planes[:, :3], a)
    planes32 = planes.astype(np.float32)
    homogeneous = np.vstack((centred.T, np.ones(n))).astype(np.float32)  # a plane scores as a row
    distances = np.empty((_BATCH, n), dtype=np.float32)  # reused: big temporaries are slow
    ones = np.ones(n, dtype=np.float32)
    best_index, best_count = -1, -1
    limit = len(samples)
    start = 0
    while start < limit:
        stop = min(start + _BATCH, limit)
        scores = distances[: stop - start]
        np.matmul(planes32[start:stop], homogeneous, out=scores)
        np.abs(scores, out=scores)
        np.less_equal(scores, threshold, out=scores, casting="unsafe")  # 1.0 for an inlier
        counts = np.rint(scores @ ones).astype(np.int64)
        counts[~usable[start:stop]] = -1
        k = int(np.argmax(counts))  # ties: the first drawn
        if counts[k] > best_count:
            best_index, best_count = start + k, int(counts[k])
            needed = _needed_iterations(best_count / n, confidence)
            if needed < limit:
                limit = max(stop, math.ceil(needed))
        start = stop
    best_plane = planes[best_index] if best_index >= 0 else np.zeros(4)
    return best_plane, best_count


def fit_plane(
    points: npt.ArrayLike,
    threshold: float,
    *,
    rng: np.random.Generator | None = None,
    max_iterations: int = 1000,
    confidence: float = 0.999,
) -> PlaneFit:
    """Fit a plane to ``points`` (N, 3) [m] with RANSAC, then refine it by least squares.

    threshold: a point is an inlier when its distance to the plane is at most this [m].
    rng: the source of the random samples (None: ``np.random.default_rng(0)``), so a fit
    is deterministic for a given generator state.
    max_iterations: the most hypotheses tried. The search stops earlier once the standard
    bound ``log(1 - confidence) / log(1 - w³)`` (w the best inlier ratio so far) says that
    an all-inlier sample has been drawn with probability ``confidence``; the bound is
    checked after each batch of 64 hypotheses.

    Each hypothesis is the plane through 3 sampled points; the one with the most inliers
    wins (ties: the first drawn). Its inliers are refit by least squares (the normal is the
    smallest right singular vector of the centred inliers, found from their 3x3 scatter
    matrix) and the inliers recomputed for the refined plane; this repeats, at most 3
    times, while the inlier set changes (a hypothesis through 3 noisy points is tilted, and
    its inlier band with it).

    Raises :class:`ConfigError` for bad arguments and :class:`DegenerateInput` for data
    with no plane (fewer than 3 points, non-finite values, all points coincident or on one
    line).
    """
    pts = np.asarray(points, dtype=float)
    _check_arguments(pts, threshold, max_iterations, confidence)
    n = len(pts)
    if n < 3:
        raise DegenerateInput(f"a plane needs at least 3 points, got {n}")
    if not np.isfinite(pts).all():
        raise DegenerateInput("points contain NaN or infinite values")
    centroid = pts.mean(axis=0)
    centred = pts - centroid  # all planes below are in centred coordinates
    spread = np.linalg.svd(centred, compute_uv=False)
    if not spread[0] > 0.0 or spread[1] <= _RANK_TOL * spread[0]:
        raise DegenerateInput("the points are coincident or collinear: they span no plane")

    generator = np.random.default_rng(0) if rng is None else rng
    samples = generator.integers(0, n, size=(max_iterations, 3))  # all triples, drawn at once
    best_plane, best_count = _search(centred, samples, threshold, confidence, spread[0] ** 2 / n)
    if best_count < 0:
        raise DegenerateInput("no sampled triple of points spans a plane")

    normal = best_plane[:3]
    offset = float(best_plane[3])
    inliers = np.abs(centred @ normal + offset) <= threshold
    for _ in range(_REFINEMENTS):
        chosen = centred[inliers]
        chosen_centroid = chosen.mean(axis=0)
        deviations = chosen - chosen_centroid
        # squared singular values and right singular vectors of the centred inliers
        values, vectors = np.linalg.eigh(deviations.T @ deviations)
        if not values[1] > _RANK_TOL * values[2]:
            break  # the inliers lie on a line: keep the hypothesis
        normal = vectors[:, 0]
        offset = -float(normal @ chosen_centroid)
        refined = np.abs(centred @ normal + offset) <= threshold
        if np.array_equal(refined, inliers):
            break
        inliers = refined
    offset -= float(normal @ centroid)  # back to the caller's coordinates
    if offset < 0.0:
        normal, offset = -normal, -offset
    normal = np.array(normal, dtype=float)
    inliers = np.abs(pts @ normal + offset) <= threshold  # exactly as a caller would test it
    return PlaneFit(normal, offset, inliers)
