"""The textbook RANSAC plane fit, one hypothesis at a time: the baseline of ``lagless bench``.

:func:`fit_plane_reference` answers the same question as
:func:`~lagless.systems.planar.ransac.fit_plane` the straightforward way: a Python loop that
draws three distinct points, builds the plane through them, scores it with one NumPy
distance computation over all points, and keeps the best; then the least-squares refinement
on the winner's inliers. It stops early by the same standard bound as :func:`fit_plane`
(checked after every hypothesis), so the two differ in how the hypotheses are built and
scored, not in how many are needed. It is here to be measured against and to check the fast
one by; the estimator uses :func:`fit_plane`.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError
from lagless.systems.planar.ransac import DegenerateInput, PlaneFit

__all__ = ["fit_plane_reference"]

FloatArray = npt.NDArray[np.float64]

_RANK_TOL = 1e-9  # relative size below which three points count as collinear
_REFINEMENTS = 3  # least-squares refinement rounds at most


def _plane_through(a: FloatArray, b: FloatArray, c: FloatArray, scale: float) -> FloatArray | None:
    """The plane ``(normal, offset)`` (4,) through three points, None if they are collinear."""
    normal = np.cross(b - a, c - a)
    norm = float(np.linalg.norm(normal))
    if not norm > _RANK_TOL * scale:
        return None
    normal = normal / norm
    return np.append(normal, -float(normal @ a))


def _refine(points: FloatArray, inliers: npt.NDArray[np.bool_]) -> FloatArray | None:
    """The least-squares plane (4,) of ``points[inliers]``: through their centroid, normal to
    the direction of their least spread; None if they lie on a line."""
    chosen = points[inliers]
    centroid = chosen.mean(axis=0)
    _, spread, vt = np.linalg.svd(chosen - centroid, full_matrices=False)
    if len(spread) < 3 or not spread[1] > _RANK_TOL * spread[0]:
        return None
    normal = vt[2]
    return np.append(normal, -float(normal @ centroid))


def fit_plane_reference(
    points: npt.ArrayLike,
    threshold: float,
    *,
    rng: np.random.Generator | None = None,
    max_iterations: int = 1000,
    confidence: float = 0.999,
) -> PlaneFit:
    """Fit a plane to ``points`` (N, 3) [m] with textbook RANSAC, then refine it by least squares.

    threshold: a point is an inlier when its distance to the plane is at most this [m].
    rng: the source of the random samples (None: ``np.random.default_rng(0)``).
    max_iterations: the most hypotheses tried; fewer once ``log(1 - confidence) / log(1 - w³)``
    (w the best inlier ratio so far) have been.

    Each iteration draws three distinct points; a collinear triple is skipped (it still
    counts as an iteration). The hypothesis with the most inliers wins (ties: the first).
    Its inliers are refit by least squares (SVD) and recomputed, at most 3 times, while they
    change. The result follows :func:`~lagless.systems.planar.ransac.fit_plane`'s conventions
    (``offset >= 0``) and errors (:class:`ConfigError`, :class:`DegenerateInput`); the
    samples it draws differ, so the fits agree only to within the noise.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ConfigError(f"points must have shape (N, 3), got {pts.shape}")
    if isinstance(threshold, bool) or not (math.isfinite(threshold) and threshold > 0.0):
        raise ConfigError(f"threshold [m] must be a finite number > 0, got {threshold!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
        raise ConfigError(f"max_iterations must be a whole number >= 1, got {max_iterations!r}")
    if not (0.0 < confidence < 1.0):
        raise ConfigError(f"confidence must be in (0, 1), got {confidence!r}")
    n = len(pts)
    if n < 3:
        raise DegenerateInput(f"a plane needs at least 3 points, got {n}")
    if not np.isfinite(pts).all():
        raise DegenerateInput("points contain NaN or infinite values")
    spread = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    if not spread[0] > 0.0 or spread[1] <= _RANK_TOL * spread[0]:
        raise DegenerateInput("the points are coincident or collinear: they span no plane")
    scale = float(spread[0] ** 2) / n  # the mean squared spread [m²]

    generator = np.random.default_rng(0) if rng is None else rng
    best: FloatArray | None = None
    best_count = -1
    limit = max_iterations
    iteration = 0
    while iteration < limit:
        iteration += 1
        i, j, k = generator.choice(n, size=3, replace=False)
        plane = _plane_through(pts[i], pts[j], pts[k], scale)
        if plane is None:
            continue
        distances = np.abs(pts @ plane[:3] + plane[3])
        count = int(np.count_nonzero(distances <= threshold))
        if count > best_count:
            best, best_count = plane, count
            ratio = count / n
            if ratio >= 1.0:
                limit = iteration  # every point is an inlier: nothing better to find
            elif (denominator := math.log1p(-(ratio**3))) < 0.0:  # 0: too few inliers to bound
                needed = math.log1p(-confidence) / denominator
                limit = min(limit, max(iteration, math.ceil(needed)))
    if best is None:
        raise DegenerateInput("no sampled triple of points spans a plane")

    inliers = np.abs(pts @ best[:3] + best[3]) <= threshold
    for _ in range(_REFINEMENTS):
        refined = _refine(pts, inliers)
        if refined is None:
            break  # the inliers lie on a line: keep the hypothesis
        best = refined
        again = np.abs(pts @ best[:3] + best[3]) <= threshold
        if np.array_equal(again, inliers):
            break
        inliers = again
    normal, offset = best[:3].copy(), float(best[3])
    if offset < 0.0:
        normal, offset = -normal, -offset
    return PlaneFit(normal, offset, np.abs(pts @ normal + offset) <= threshold)
