"""The textbook RANSAC of the benchmark finds the same planes as the fast one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lagless.systems.planar.ransac import PlaneFit, fit_plane
from lagless.systems.planar.ransac_reference import fit_plane_reference


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """The angle between two lines (either sign of the direction) [°]."""
    cosine = abs(float(a @ b)) / float(np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(min(cosine, 1.0)))


def _plane_cloud(
    seed: int, n: int = 800, noise: float = 0.001, outliers: float = 0.3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points on a random plane 4 x 4 cm, ``noise`` [m] along its normal, a share of
    ``outliers`` scattered ±3 cm; also the plane's unit normal and a point on it."""
    rng = np.random.default_rng(seed)
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    u = np.cross(normal, rng.normal(size=3))
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    p0 = rng.uniform(-0.5, 0.5, 3) + np.array((0.0, 0.0, 0.8))
    s = rng.uniform(-0.02, 0.02, (n, 2))
    pts = p0 + s[:, :1] * u + s[:, 1:] * w + rng.normal(0.0, noise, (n, 1)) * normal
    bad = rng.random(n) < outliers
    pts[bad] += rng.uniform(-0.03, 0.03, (int(bad.sum()), 3))
    return pts, normal, p0


def _gap_at(a: PlaneFit, b: PlaneFit, point: np.ndarray) -> float:
    """How far apart two nearly parallel planes are near ``point`` [m]: the distance from
    plane ``a`` of the point of plane ``b`` closest to it (far from the data, a tiny tilt
    moves the offsets apart, so they are not compared)."""
    on_b = point - (b.normal @ point + b.offset) * b.normal
    return abs(float(a.normal @ on_b + a.offset))


@pytest.mark.parametrize("seed", range(5))
def test_reference_recovers_a_known_plane(seed: int) -> None:
    pts, normal, p0 = _plane_cloud(seed)
    fit = fit_plane_reference(pts, 0.003, rng=np.random.default_rng(seed))
    assert _angle_deg(fit.normal, normal) < 1.0
    assert abs(fit.normal @ p0 + fit.offset) < 0.001  # p0 lies on the fitted plane
    assert np.linalg.norm(fit.normal) == pytest.approx(1.0)
    assert fit.offset >= 0.0 and fit.inlier_ratio > 0.6
    distances = np.abs(pts @ fit.normal + fit.offset)
    assert np.array_equal(fit.inliers, distances <= 0.003)


@pytest.mark.parametrize("seed", range(5))
def test_reference_agrees_with_fit_plane(seed: int) -> None:
    pts, _, _ = _plane_cloud(100 + seed)
    ours = fit_plane(pts, 0.003, rng=np.random.default_rng(seed))
    reference = fit_plane_reference(pts, 0.003, rng=np.random.default_rng(seed))
    assert _angle_deg(ours.normal, reference.normal) < 1.0
    centre = pts[ours.inliers & reference.inliers].mean(axis=0)
    assert _gap_at(ours, reference, centre) < 0.001
    assert abs(ours.inlier_ratio - reference.inlier_ratio) < 0.05
