"""Tests of the planar system's estimation: the plane model's sources (Sec. III of the vision-augmented
MMT paper), the RANSAC plane fit, and the hierarchical selection (Sec. IV)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.config import apply_overrides
from lagless.errors import ConfigError
from lagless.sensors.camera import StereoCameraModel, look_at
from lagless.systems.planar.ransac import DegenerateInput, PlaneFit, fit_plane
from lagless.systems.planar.ransac_reference import fit_plane_reference
from lagless.systems.planar.selector import PlaneEstimator, PlaneEstimatorParams, select
from lagless.systems.planar.sources import (
    NO_ESTIMATE,
    HistorySource,
    SourceEstimate,
    contact_position,
    force_normal,
)
from lagless.systems.planar.trajectory import ContactBuffer
from lagless.systems.planar.vision import VisionPlaneSource


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """The angle between two vectors [deg]."""
    c = float(a @ b) / float(np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(float(np.clip(c, -1.0, 1.0))))


def _unit2(angle: float) -> np.ndarray:
    return np.array((math.cos(angle), math.sin(angle)))


# --- force normal, contact position, history ------------------------------------------------


def test_force_normal_points_into_the_surface() -> None:
    est = force_normal((-3.0, 0.0))  # the wall, at +x, pushes the tip towards -x
    assert est.reliable and est.measure == pytest.approx(3.0)
    assert est.value == pytest.approx((1.0, 0.0))
    tilted = force_normal((-2.0, 2.0))
    assert tilted.value == pytest.approx(np.array((1.0, -1.0)) / math.sqrt(2.0))


def test_force_normal_needs_a_force() -> None:
    assert force_normal((0.0, 0.0)) == SourceEstimate(None, False, 0.0)
    below = force_normal((0.5, 0.0), threshold=1.0)
    assert below.value is None and not below.reliable
    with pytest.raises(ConfigError):
        force_normal((1.0, math.nan))


def test_contact_position_only_above_the_threshold() -> None:
    tip = np.array((0.1, -0.2))
    assert contact_position(tip, (0.0, 0.9)).value is None
    assert not contact_position(tip, (0.0, 1.0)).reliable  # strictly above F_thres
    above = contact_position(tip, (0.0, -1.1))
    assert above.reliable and above.value == pytest.approx(tip)
    assert above.measure == pytest.approx(1.1)


def test_history_radius() -> None:
    history = HistorySource(0.02)
    assert history.estimate((0.0, 0.0)) == (NO_ESTIMATE, NO_ESTIMATE)
    history.remember((0.01, 0.0), (1.0, 0.0), (0.0, 0.0))
    p, n = history.estimate((0.0, 0.019))
    assert p.reliable and n.reliable and n.value == pytest.approx((1.0, 0.0))
    assert p.value == pytest.approx((0.01, 0.0)) and p.measure == pytest.approx(0.019)
    p, n = history.estimate((0.0, -0.021))
    assert not p.reliable and not n.reliable and p.value is not None  # remembered, too far
    history.clear()
    assert history.empty


# --- trajectory normal ------------------------------------------------------------------------


def _slide_on_circle(buffer: ContactBuffer, radius: float, arc: float, speed: float = 0.02) -> np.ndarray:
    """Feed the tip sliding outside a circle (centre at the origin) from angle 0 over ``arc``
    [m] at 1 kHz; return the inward normal at the last point."""
    steps = round(arc / speed * 1000.0)
    for k in range(steps + 1):
        phi = arc / radius * k / steps
        buffer.add(radius * _unit2(phi))
    return -_unit2(arc / radius)


def test_trajectory_normal_on_an_arc() -> None:
    buffer = ContactBuffer()
    radius = 0.15
    true_n = _slide_on_circle(buffer, radius, 0.04)
    est = buffer.estimate(true_n + 0.5 * np.array((-true_n[1], true_n[0])))  # a rough reference
    assert est.value is not None and est.reliable and est.measure < 0.1
    # the buffer trails the tip: its chord's middle lies about d_T / 2 behind
    assert _angle_deg(est.value, true_n) < 5.0
    assert _angle_deg(est.value, true_n) == pytest.approx(math.degrees(0.0075 / radius), abs=0.5)
    assert len(buffer) <= 50
    assert np.all(np.linalg.norm(buffer.points - buffer.points[-1], axis=1) <= 0.015 + 1e-12)
    flipped = buffer.estimate(-true_n)
    assert flipped.value == pytest.approx(-est.value)


def test_trajectory_normal_needs_spread() -> None:
    buffer = ContactBuffer()
    _slide_on_circle(buffer, 0.15, 0.010)  # 10 mm < 0.75 d_T
    est = buffer.estimate((0.0, 1.0))
    assert est.value is not None and est.measure < 0.25 and not est.reliable
    _slide_on_circle(buffer, 0.15, 0.012)  # 12 mm >= 11.25 mm
    assert buffer.estimate((0.0, 1.0)).reliable


def test_trajectory_zigzag_is_unreliable() -> None:
    buffer = ContactBuffer()
    for k in range(400):
        buffer.add((k * 5e-5, 0.0015 * (-1) ** (k // 10)))  # 1.5 mm zig-zag along x
    est = buffer.estimate((0.0, 1.0))
    assert est.measure > 0.25 and not est.reliable


def test_buffer_at_rest_and_clear() -> None:
    buffer = ContactBuffer()
    for _ in range(100):
        buffer.add((0.0, 0.0))
    assert len(buffer) == 2
    assert buffer.estimate((1.0, 0.0)) == NO_ESTIMATE
    buffer.clear()
    assert len(buffer) == 0 and buffer.estimate((1.0, 0.0)) == NO_ESTIMATE
    with pytest.raises(ConfigError):
        ContactBuffer(capacity=1)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), step=st.floats(1e-5, 3e-3))
def test_buffer_invariants(seed: int, step: float) -> None:
    rng = np.random.default_rng(seed)
    buffer = ContactBuffer(capacity=20, spatial_constant=0.01)
    point = np.zeros(2)
    for _ in range(300):
        point = point + rng.normal(0.0, step, 2)
        buffer.add(point)
        pts = buffer.points
        assert 1 <= len(pts) <= 20
        assert np.array_equal(pts[-1], point)
        assert np.all(np.linalg.norm(pts - point, axis=1) <= 0.01 + 1e-12)
    est = buffer.estimate((1.0, 0.0))
    if est.value is not None:
        assert np.linalg.norm(est.value) == pytest.approx(1.0) and est.value[0] >= 0.0


# --- RANSAC -----------------------------------------------------------------------------------


def _plane_cloud(
    seed: int, n: int = 800, noise: float = 0.001, outliers: float = 0.3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


@pytest.mark.parametrize("seed", range(5))
def test_fit_plane_recovers_a_known_plane(seed: int) -> None:
    pts, normal, p0 = _plane_cloud(seed)
    fit = fit_plane(pts, 0.003, rng=np.random.default_rng(seed))
    assert min(_angle_deg(fit.normal, normal), _angle_deg(fit.normal, -normal)) < 1.0
    assert abs(fit.normal @ p0 + fit.offset) < 0.001  # p0 lies on the fitted plane
    assert fit.offset >= 0.0 and fit.inlier_ratio > 0.6
    assert fit.normal @ fit.point + fit.offset == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("fit", [fit_plane, fit_plane_reference])
def test_fit_plane_is_deterministic(fit: Callable[..., PlaneFit]) -> None:
    pts, _, _ = _plane_cloud(7)
    a = fit(pts, 0.003, rng=np.random.default_rng(3))
    b = fit(pts, 0.003, rng=np.random.default_rng(3))
    assert np.array_equal(a.normal, b.normal) and a.offset == b.offset
    assert np.array_equal(a.inliers, b.inliers)
    assert np.array_equal(fit(pts, 0.003).normal, fit(pts, 0.003).normal)


@pytest.mark.parametrize("fit", [fit_plane, fit_plane_reference])
def test_fit_plane_rejects_bad_input(fit: Callable[..., PlaneFit]) -> None:
    line = np.outer(np.linspace(0.0, 1.0, 20), (1.0, 2.0, 3.0))
    for data in (np.empty((0, 3)), np.ones((2, 3)), line, np.ones((10, 3))):
        with pytest.raises(DegenerateInput):
            fit(data, 0.01)
    pts, _, _ = _plane_cloud(0, n=50)
    pts[3, 1] = math.nan
    with pytest.raises(DegenerateInput):
        fit(pts, 0.01)
    for threshold in (0.0, -1.0, math.nan):
        with pytest.raises(ConfigError):
            fit(np.eye(3), threshold)
    with pytest.raises(ConfigError):
        fit(np.ones((5, 2)), 0.01)
    with pytest.raises(ConfigError):
        fit(np.eye(3), 0.01, max_iterations=0)


@settings(max_examples=50, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(3, 300),
    noise=st.floats(0.0, 0.003),
    outliers=st.floats(0.0, 0.6),
    threshold=st.floats(1e-4, 0.01),
)
def test_fit_plane_properties(seed: int, n: int, noise: float, outliers: float, threshold: float) -> None:
    pts, _, _ = _plane_cloud(seed, n, noise, outliers)
    fit = fit_plane(pts, threshold, rng=np.random.default_rng(seed))
    assert np.linalg.norm(fit.normal) == pytest.approx(1.0)
    assert fit.offset >= 0.0 and fit.inliers.shape == (n,)
    distances = np.abs(pts @ fit.normal + fit.offset)
    assert np.all(distances[fit.inliers] <= threshold)
    assert np.all(distances[~fit.inliers] > threshold)


# --- vision -----------------------------------------------------------------------------------

TIP = np.array((0.0, 0.0, 0.0))


def _camera() -> StereoCameraModel:
    position = (0.0, -0.7, 0.4)
    rotation = look_at(np.array(position), TIP)
    return StereoCameraModel(200, 150, 1000.0, 1000.0, 99.5, 74.5, 0.09, position, rotation)


def _disparity(
    camera: StereoCameraModel, angle: float, rng: np.random.Generator | None = None, noise: float = 0.1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A disparity image of a vertical plane whose inward normal has ``angle`` [rad] from x,
    5 mm behind the tip; also the true n and the true p_V (x/y)."""
    n = np.array((math.cos(angle), math.sin(angle), 0.0))
    p0 = TIP + 0.005 * n
    centre = np.asarray(camera.position)
    rays = camera.pixel_rays()
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((p0 - centre) @ n) / (rays @ n)
    points = centre + t[:, None] * rays
    _, depth = camera.project(points)
    disparity = camera.disparity_of_depth(depth)
    disparity[~(t > 0.0)] = math.nan
    if rng is not None:
        disparity = disparity + rng.normal(0.0, noise, disparity.shape)
    hit = centre + ((p0 - centre) @ n) / ((TIP - centre) @ n) * (TIP - centre)
    return disparity.reshape(camera.height, camera.width), n[:2], hit[:2]


def test_vision_finds_the_plane() -> None:
    camera = _camera()
    image, n_true, p_true = _disparity(camera, math.radians(70.0), np.random.default_rng(1))
    source = VisionPlaneSource(rng=np.random.default_rng(2))
    source.update(0.0, image, camera, TIP)
    frame = source.last_frame
    assert frame.reliable and frame.inlier_ratio > 0.9 and frame.valid_fraction == 1.0
    p, n = source.estimate()
    assert p.reliable and n.reliable and n.measure == frame.inlier_ratio
    assert p.value is not None and n.value is not None
    assert _angle_deg(n.value, n_true) < 2.0  # into the surface, away from the camera
    assert np.linalg.norm(p.value - p_true) < 0.003


def test_vision_filter_converges_at_one_hertz() -> None:
    camera = _camera()
    first, n1, _ = _disparity(camera, math.radians(70.0))
    second, n2, _ = _disparity(camera, math.radians(55.0))
    source = VisionPlaneSource()
    dt = 1.0 / 15.0
    for k in range(3):
        source.update(k * dt, first, camera, TIP)
    assert source.estimate()[1].value == pytest.approx(n1, abs=1e-9)
    source.update(3 * dt, second, camera, TIP)
    alpha = 1.0 - math.exp(-2.0 * math.pi * dt)  # 1 Hz, one frame interval
    expected = (1.0 - alpha) * n1 + alpha * n2
    assert source.estimate()[1].value == pytest.approx(expected / np.linalg.norm(expected), abs=1e-9)
    for k in range(4, 4 + 30):  # 2 s more
        source.update(k * dt, second, camera, TIP)
    n = source.estimate()[1]
    assert n.value is not None and _angle_deg(n.value, n2) < 0.1


def test_vision_occlusion_and_bad_frames() -> None:
    camera = _camera()
    image, n_true, _ = _disparity(camera, math.radians(70.0))
    source = VisionPlaneSource()
    empty = np.full_like(image, math.nan)
    source.update(0.0, empty, camera, TIP)
    assert source.estimate() == (NO_ESTIMATE, NO_ESTIMATE)
    source.update(0.1, image, camera, TIP)
    assert source.estimate()[1].reliable
    occluded = image.copy()
    occluded[60:90, 70:130] = math.nan  # the arm hides the region around the tip
    source.update(0.2, occluded, camera, TIP)
    p, n = source.estimate()
    assert not p.reliable and not n.reliable and n.value == pytest.approx(n_true)  # kept, not used
    source.update(0.3, image, camera, np.array((0.0, -1.0, 0.6)))  # behind the camera
    assert not source.last_frame.reliable
    source.update(0.4, image, camera, np.array((0.5, 0.0, 0.0)))  # outside the image
    assert not source.last_frame.reliable
    rng = np.random.default_rng(4)
    noisy = image.copy()
    junk = rng.random(image.shape) < 0.5
    noisy[junk] = rng.uniform(50.0, 200.0, int(junk.sum()))
    source.update(0.5, noisy, camera, TIP)
    frame = source.last_frame
    assert frame.inlier_ratio < 0.65 and not frame.reliable
    with pytest.raises(ConfigError):
        source.update(0.45, image, camera, TIP)  # time went back
    with pytest.raises(ConfigError):
        source.update(0.6, image[:10], camera, TIP)


# --- selector ---------------------------------------------------------------------------------


def _est(name: str, available: bool, reliable: bool) -> SourceEstimate:
    value = np.array((float(len(name)), hash(name) % 7)) if available else None
    return SourceEstimate(value, reliable and available, math.nan)


@pytest.mark.parametrize("case", list(itertools.product((False, True), repeat=7)))
def test_selector_truth_table(case: tuple[bool, ...]) -> None:
    in_contact, vision, history_value, traj_ok, vision_n_ok, history_n_ok, force = case
    sources = {
        "p_P": _est("p_P", in_contact, in_contact),
        "p_V": _est("p_V", True, vision),
        "p_H": _est("p_H", history_value, False),
        "n_T": _est("n_T", True, traj_ok),
        "n_V": _est("n_V", True, vision_n_ok),
        "n_H": _est("n_H", True, history_n_ok),
        "n_F": _est("n_F", force, force),
    }
    chosen = select(in_contact, *sources.values())
    p_expected = "position" if in_contact else "vision" if vision else "history" if history_value else "none"
    if in_contact and traj_ok:
        n_expected = "trajectory"
    elif vision_n_ok:
        n_expected = "vision"
    elif history_n_ok:
        n_expected = "history"
    else:
        n_expected = "force" if force else "none"
    assert (chosen.p_source, chosen.n_source) == (p_expected, n_expected)
    keys = {"position": "p_P", "vision": "p_V", "history": "p_H"}
    assert chosen.p is None if p_expected == "none" else chosen.p is sources[keys[p_expected]].value
    keys = {"trajectory": "n_T", "vision": "n_V", "history": "n_H", "force": "n_F"}
    assert chosen.n is None if n_expected == "none" else chosen.n is sources[keys[n_expected]].value


_estimates = st.builds(
    lambda available, reliable: SourceEstimate(
        np.zeros(2) if available else None, reliable and available, math.nan
    ),
    st.booleans(),
    st.booleans(),
)


@settings(max_examples=200, deadline=None)
@given(in_contact=st.booleans(), ests=st.lists(_estimates, min_size=7, max_size=7))
def test_selector_uses_only_reliable_sources(in_contact: bool, ests: list[SourceEstimate]) -> None:
    p_P, p_V, p_H, n_T, n_V, n_H, n_F = ests
    chosen = select(in_contact, p_P, p_V, p_H, n_T, n_V, n_H, n_F)
    by_name = {"trajectory": n_T, "vision": n_V, "history": n_H}
    if chosen.n_source in by_name:
        assert by_name[chosen.n_source].reliable
    if chosen.n_source == "force":  # the last resort: nothing better was reliable
        assert not (n_V.reliable or n_H.reliable or (in_contact and n_T.reliable))
    assert chosen.p_source != "vision" or p_V.reliable
    assert chosen.p_source != "position" or in_contact
    assert (chosen.n is None) == (chosen.n_source == "none")
    assert (chosen.p is None) == (chosen.p_source == "none")


# --- the estimator ----------------------------------------------------------------------------


def test_params_validate_and_override() -> None:
    params = PlaneEstimatorParams()
    assert (params.force_threshold, params.buffer_size, params.spatial_constant) == (1.0, 50, 0.015)
    assert (params.region_width, params.region_height, params.history_radius) == (40, 20, 0.02)
    assert apply_overrides(params, ["buffer_size=30"]).buffer_size == 30
    with pytest.raises(ConfigError):
        PlaneEstimatorParams(min_inlier_ratio=1.5)
    with pytest.raises(ConfigError):
        PlaneEstimatorParams(buffer_size=1)


def test_estimator_sequence_on_a_curved_surface() -> None:
    """Touch a circle (radius 0.1 m) from outside, slide 30 mm, then lift off and leave."""
    estimator = PlaneEstimator()
    centre, radius = np.array((0.0, 0.15)), 0.1

    def on_surface(phi: float) -> tuple[np.ndarray, np.ndarray]:
        outward = np.array((math.sin(phi), -math.cos(phi)))
        return centre + radius * outward, outward

    out = estimator.step(0.0, (0.0, 0.0), (0.0, 0.0))
    assert not out.valid and (out.p_source, out.n_source) == ("none", "none")
    tip, outward = on_surface(0.0)
    out = estimator.step(0.001, tip, 2.0 * outward)
    assert out.in_contact and (out.p_source, out.n_source) == ("position", "force") and out.valid
    sources = []
    steps = 1500  # 30 mm at 20 mm/s
    for k in range(1, steps + 1):
        phi = 0.03 / radius * k / steps
        tip, outward = on_surface(phi)
        tangent = np.array((outward[1], -outward[0]))  # direction of motion
        force = 2.0 * outward - 0.6 * tangent  # friction opposes the motion
        out = estimator.step(0.001 * (k + 1), tip, force)
        sources.append(out.n_source)
    assert sources[0] == "history" and sources[-1] == "trajectory"
    first_arc = 0.03 * (sources.index("trajectory") + 1) / steps
    assert 0.01125 <= first_arc <= 0.0125  # reliable once the path spans 0.75 d_T
    assert out.n is not None and _angle_deg(out.n, -outward) < 5.0
    n_F = out.sources["n_F"].value
    assert n_F is not None and _angle_deg(n_F, -outward) > 15.0  # friction tilts n_F
    last_n = out.n
    t = 1.6
    out = estimator.step(t, tip - 0.005 * outward, (0.0, 0.0))  # lifted off, 5 mm out
    assert not out.in_contact and len(estimator.buffer) == 0
    assert (out.p_source, out.n_source) == ("history", "history") and out.n == pytest.approx(last_n)
    out = estimator.step(t + 0.1, tip - 0.03 * outward, (0.0, 0.0))  # 30 mm out
    assert (out.p_source, out.n_source) == ("history", "none") and not out.valid
    out = estimator.step(t + 0.2, tip - 0.03 * outward, (0.05, -0.03))  # sensor noise only
    assert out.sources["n_F"].value is None and not out.valid


def test_estimator_uses_vision_before_contact() -> None:
    camera = _camera()
    image, n_true, p_true = _disparity(camera, math.radians(70.0), np.random.default_rng(5))
    estimator = PlaneEstimator(rng=np.random.default_rng(0))
    out = estimator.step(0.0, TIP[:2], (0.0, 0.0), (image, camera, TIP))
    assert out.valid and (out.p_source, out.n_source) == ("vision", "vision")
    assert out.n is not None and _angle_deg(out.n, n_true) < 2.0
    assert out.p is not None and np.linalg.norm(out.p - p_true) < 0.003
    out = estimator.step(0.001, TIP[:2], (0.0, 0.0))  # between frames: the filtered estimate
    assert (out.p_source, out.n_source) == ("vision", "vision")
    out = estimator.step(0.002, TIP[:2] + 0.005 * n_true, -3.0 * n_true)  # touch
    assert (out.p_source, out.n_source) == ("position", "vision")
