"""Tests of the ToF depth-map prefilter (Sec. III-C of the point-cloud paper: median,
temporal average, inpainting), the geometry update rate (Sec. III-E.1), the deprojection
and frame transforms (Sec. III-D, eqs. (2)-(3)) and the small PNG reader, on synthetic
maps and on real PrimeSense depth frames."""

from __future__ import annotations

import math
import struct
import warnings
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from lagless.codecs.png import decode_png, read_png
from lagless.datasets import MissingData, data_file
from lagless.errors import ConfigError, DecodeError
from lagless.sensors.camera import StereoCameraModel
from lagless.systems.pointcloud.deprojection import (
    RigidTransform,
    ToFIntrinsics,
    camera_to_world,
    deproject,
    deproject_pixels,
    project,
    valid_mask,
)
from lagless.systems.pointcloud.depth_filters import (
    INPAINT_KERNEL_A,
    INPAINT_KERNEL_B,
    DepthPrefilter,
    TemporalAverage,
    frames_for_rate,
    geometry_update_rate,
    inpaint,
    median5,
    prefilter,
)

SMALL = ToFIntrinsics(width=160, height=120, fx=140.0, fy=140.0, cx=79.5, cy=59.5)
PRIMESENSE = ToFIntrinsics(width=640, height=480, fx=525.0, fy=525.0, cx=319.5, cy=239.5, max_range=10.0)


def _plane_depth(intr: ToFIntrinsics, normal: np.ndarray, offset: float) -> np.ndarray:
    """The depth map [m] of the plane normal·p = offset seen by the camera."""
    u, v = np.meshgrid(np.arange(intr.width, dtype=float), np.arange(intr.height, dtype=float))
    rays = np.stack(((u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)), axis=-1)
    depth: np.ndarray = offset / (rays @ (normal / np.linalg.norm(normal)))
    return depth


def _plane_residual(points: np.ndarray) -> float:
    """The largest distance [m] of points (N, 3) from their least-squares plane."""
    centred = points - points.mean(axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][2]
    return float(np.max(np.abs(centred @ normal)))


def _median5_reference(depth: np.ndarray) -> np.ndarray:
    """A plain loop: the median of the valid (finite, > 0) pixels in each cut 5x5 window."""
    h, w = depth.shape
    out = np.full((h, w), np.nan)
    for r in range(h):
        for c in range(w):
            win = depth[max(0, r - 2) : r + 3, max(0, c - 2) : c + 3].ravel()
            win = win[np.isfinite(win) & (win > 0)]
            if win.size:
                out[r, c] = np.median(win)
    return out


def _inpaint_reference(depth: np.ndarray, iterations: int, kernels: list[np.ndarray]) -> np.ndarray:
    """The definition with whole-image convolutions: nearest-valid start, then normalised
    diffusion rounds on the holes only."""
    holes = ~(np.isfinite(depth) & (depth > 0))
    idx = ndimage.distance_transform_edt(holes, return_distances=False, return_indices=True)
    x = np.where(holes, 0.0, depth)[idx[0], idx[1]]
    ones = np.ones_like(x)
    for it in range(iterations):
        k = kernels[it % len(kernels)]
        num = ndimage.convolve(x, k, mode="constant", cval=0.0)
        den = ndimage.convolve(ones, k, mode="constant", cval=0.0)
        x = np.where(holes, num / den, x)
    out: np.ndarray = x
    return out


# --- median5 ---------------------------------------------------------------------------------


def test_median_removes_single_pixel_salt_noise() -> None:
    rng = np.random.default_rng(1)
    depth = np.full((40, 50), 1.25)
    spikes = rng.random(depth.shape) < 0.03
    depth[spikes] = rng.uniform(0.2, 4.0, spikes.sum())
    assert spikes.sum() > 20
    np.testing.assert_array_equal(median5(depth), 1.25)


def test_median_matches_plain_loop_with_holes_and_border() -> None:
    rng = np.random.default_rng(2)
    depth = rng.uniform(0.5, 2.0, (23, 31))
    depth[rng.random(depth.shape) < 0.3] = 0.0
    depth[rng.random(depth.shape) < 0.1] = np.nan
    depth[0:6, 0:6] = 0.0  # a corner whose pixel (0, 0) has no valid pixel in its window
    fast = median5(depth)
    np.testing.assert_allclose(fast, _median5_reference(depth), rtol=0, atol=1e-15)
    assert np.isnan(fast[0, 0])


def test_median_invalid_pixels_do_not_vote() -> None:
    depth = np.zeros((7, 7))
    depth[3, 3] = 2.0  # the only valid pixel: every pixel within 2 px gets its value
    out = median5(depth)
    assert np.all(out[1:6, 1:6] == 2.0)
    assert np.isnan(out[0, 0]) and np.isnan(out[6, 6])  # no valid neighbour: stays invalid
    np.testing.assert_array_equal(median5(np.where(depth > 0, depth, np.nan)), out)  # 0 ≡ NaN
    assert np.all(np.isnan(median5(np.zeros((5, 4)))))


def test_median_keeps_an_affine_ramp_inside_and_fills_holes() -> None:
    v, u = np.mgrid[0:30, 0:40].astype(float)
    ramp = 1.0 + 0.002 * u + 0.001 * v
    holes = ramp.copy()
    holes[10, 12] = holes[20, 30] = 0.0
    out = median5(holes)
    np.testing.assert_allclose(out[2:-2, 2:-2], ramp[2:-2, 2:-2], atol=1e-12)


def test_median_rejects_non_2d() -> None:
    with pytest.raises(ConfigError, match="2-D"):
        median5(np.ones((2, 3, 4)))


# --- temporal average and the geometry update rate --------------------------------------------


def test_temporal_average_is_the_mean_of_the_last_n_frames() -> None:
    rng = np.random.default_rng(3)
    frames = [rng.uniform(0.5, 2.0, (6, 8)) for _ in range(9)]
    avg = TemporalAverage(4)
    for i, frame in enumerate(frames):
        out = avg.push(frame)
        np.testing.assert_allclose(out, np.mean(frames[max(0, i - 3) : i + 1], axis=0), rtol=1e-14)
    assert len(avg) == 4 and avg.frames == 4


def test_temporal_average_counts_only_valid_samples() -> None:
    rng = np.random.default_rng(4)
    frames = []
    for _ in range(6):
        f = rng.uniform(0.5, 2.0, (5, 5))
        f[rng.random(f.shape) < 0.4] = 0.0
        frames.append(f)
    avg = TemporalAverage(3)
    for f in frames:
        out = avg.push(f)
    last = np.stack([np.where(f > 0, f, np.nan) for f in frames[-3:]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # nanmean of an all-NaN pixel
        expected = np.nanmean(last, axis=0)
    assert np.all(np.isnan(last), axis=0).any()
    np.testing.assert_allclose(out, expected, rtol=1e-14)  # NaN where none of the 3 was valid
    assert np.isnan(out).sum() == np.all(np.isnan(last), axis=0).sum()


def test_temporal_average_reset_resize_and_errors() -> None:
    avg = TemporalAverage(2, capacity=5)
    for k in range(5):
        avg.push(np.full((3, 3), float(k + 1)))
    assert np.all(avg.push(np.full((3, 3), 6.0)) == 5.5)
    avg.set_frames(5)  # the kept frames are used at once
    assert np.all(avg.push(np.full((3, 3), 7.0)) == 5.0)  # mean of 3..7
    avg.set_frames(8)  # grows beyond the capacity
    assert avg.frames == 8
    avg.reset()
    assert len(avg) == 0
    assert np.all(avg.push(np.full((4, 4), 2.0)) == 2.0)
    with pytest.raises(ConfigError, match="reset"):
        avg.push(np.ones((3, 3)))
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ConfigError, match="integer >= 1"):
            TemporalAverage(bad)  # type: ignore[arg-type]


def test_geometry_update_rate_values() -> None:
    assert geometry_update_rate(0.0) == 2.0
    assert geometry_update_rate(0.10) == pytest.approx(12.0)  # 10 cm/s
    assert geometry_update_rate(0.05) == pytest.approx(7.0)  # the paper's example, 5 cm/s
    assert geometry_update_rate(1.0) == 25.0  # 100 cm/s: capped
    assert geometry_update_rate(0.23) == 25.0
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ConfigError, match="tool speed"):
            geometry_update_rate(bad)


def test_frames_for_rate_values() -> None:
    assert frames_for_rate(2.0) == 25
    assert frames_for_rate(25.0) == 2
    assert frames_for_rate(7.0) == 7  # the paper's example
    assert frames_for_rate(12.0) == 4
    assert frames_for_rate(20.0) == 3  # 2.5 rounds half up
    assert frames_for_rate(1000.0) == 1  # at least one frame
    assert frames_for_rate(5.0, frame_rate_hz=100.0) == 20
    for bad in (0.0, -2.0, math.nan, math.inf):
        with pytest.raises(ConfigError, match="update rate"):
            frames_for_rate(bad)


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=0.0, max_value=5.0))
def test_frames_for_rate_is_round_50_over_r(speed: float) -> None:
    r = geometry_update_rate(speed)
    n = frames_for_rate(r)
    assert 2.0 <= r <= 25.0 and 2 <= n <= 25
    assert abs(n - 50.0 / r) <= 0.5 + 1e-12


# --- inpainting -------------------------------------------------------------------------------


def test_kernels_are_the_papers() -> None:
    a, b, c = 0.073235, 0.176765, 0.125
    np.testing.assert_array_equal(INPAINT_KERNEL_A, [[a, b, a], [b, 0, b], [a, b, a]])
    np.testing.assert_array_equal(INPAINT_KERNEL_B, [[c, c, c], [c, 0, c], [c, c, c]])
    assert INPAINT_KERNEL_A.sum() == pytest.approx(1.0, abs=1e-12)
    assert INPAINT_KERNEL_B.sum() == pytest.approx(1.0, abs=1e-12)


def test_inpaint_fills_holes_and_keeps_valid_pixels_exactly() -> None:
    rng = np.random.default_rng(5)
    depth = rng.uniform(0.5, 2.0, (30, 40))
    depth[rng.random(depth.shape) < 0.2] = 0.0
    depth[5:15, 10:25] = np.nan
    depth[0, :] = np.inf
    out = inpaint(depth)
    valid = np.isfinite(depth) & (depth > 0)
    assert not np.isnan(out).any()
    np.testing.assert_array_equal(out[valid], depth[valid])
    lo, hi = depth[valid].min(), depth[valid].max()
    assert np.all((out >= lo) & (out <= hi))  # a weighted mean never leaves the data's range


@settings(max_examples=40, deadline=None)
@given(
    st.integers(min_value=1, max_value=12),
    st.integers(min_value=1, max_value=12),
    st.floats(min_value=0.0, max_value=0.95),
    st.integers(min_value=0, max_value=2**32 - 1),
    st.sampled_from(["A", "B", "alternate"]),
)
def test_inpaint_invariants(h: int, w: int, hole_fraction: float, seed: int, kernel: str) -> None:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.2, 3.0, (h, w))
    depth[rng.random((h, w)) < hole_fraction] = 0.0
    out = inpaint(depth, iterations=30, kernel=kernel)  # type: ignore[arg-type]
    valid = depth > 0
    np.testing.assert_array_equal(out[valid], depth[valid])
    assert np.isnan(out).any() == (not valid.any())


def test_inpaint_with_no_valid_pixel_stays_invalid() -> None:
    assert np.all(np.isnan(inpaint(np.zeros((6, 7)))))
    assert np.all(np.isnan(inpaint(np.full((3, 3), np.nan))))


def test_inpaint_matches_whole_image_convolution_reference() -> None:
    rng = np.random.default_rng(6)
    depth = rng.uniform(0.5, 2.0, (25, 33))
    depth[rng.random(depth.shape) < 0.35] = 0.0
    depth[:, -4:] = 0.0  # holes on the border
    for kernel, kernels in (
        ("A", [INPAINT_KERNEL_A]),
        ("B", [INPAINT_KERNEL_B]),
        ("alternate", [INPAINT_KERNEL_A, INPAINT_KERNEL_B]),
    ):
        fast = inpaint(depth, iterations=17, kernel=kernel, tol=0.0)  # type: ignore[arg-type]
        np.testing.assert_allclose(fast, _inpaint_reference(depth, 17, kernels), rtol=0, atol=1e-13)


def test_inpaint_reproduces_an_affine_ramp_inside() -> None:
    v, u = np.mgrid[0:40, 0:50].astype(float)
    ramp = 1.0 + 0.003 * u - 0.002 * v
    holed = ramp.copy()
    holed[10:20, 15:30] = 0.0
    holed[30, 40] = np.nan
    out = inpaint(holed, iterations=2000, tol=1e-12)
    np.testing.assert_allclose(out, ramp, atol=1e-9)


def test_inpaint_rejects_bad_arguments() -> None:
    with pytest.raises(ConfigError, match="kernel"):
        inpaint(np.ones((3, 3)), kernel="C")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="iterations"):
        inpaint(np.ones((3, 3)), iterations=-1)
    with pytest.raises(ConfigError, match="tolerance"):
        inpaint(np.ones((3, 3)), tol=math.nan)


# --- deprojection and transforms --------------------------------------------------------------


def test_intrinsics_validate() -> None:
    assert SMALL.shape == (120, 160)
    good = {"width": 4, "height": 3, "fx": 1.0, "fy": 1.0, "cx": 1.5, "cy": 1.0}
    for change, match in (
        ({"width": 0}, "width"),
        ({"height": 2.5}, "height"),
        ({"fx": 0.0}, "focal"),
        ({"cy": math.nan}, "finite"),
        ({"min_range": 0.0}, "range"),
        ({"min_range": 2.0, "max_range": 1.0}, "range"),
    ):
        with pytest.raises(ConfigError, match=match):
            ToFIntrinsics(**{**good, **change})  # type: ignore[arg-type]


@settings(max_examples=200, deadline=None)
@given(
    st.floats(min_value=0.0, max_value=159.0),
    st.floats(min_value=0.0, max_value=119.0),
    st.floats(min_value=0.1, max_value=5.0),
)
def test_project_inverts_deproject(u: float, v: float, d: float) -> None:
    points = deproject_pixels([u], [v], [d], SMALL)
    uv, z = project(points, SMALL)
    np.testing.assert_allclose(uv[0], [u, v], rtol=0, atol=1e-9)
    assert z[0] == pytest.approx(d, rel=1e-15)


@settings(max_examples=30, deadline=None)
@given(st.integers(min_value=0, max_value=2**32 - 1))
def test_depth_map_round_trip(seed: int) -> None:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.05, 6.0, SMALL.shape)  # some outside the 0.1-5 m range
    depth[rng.random(SMALL.shape) < 0.1] = 0.0
    depth[rng.random(SMALL.shape) < 0.05] = np.nan
    points = deproject(depth, SMALL)
    mask = valid_mask(depth, SMALL)
    assert points.shape == (mask.sum(), 3)
    uv, z = project(points, SMALL)
    cols, rows = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    np.testing.assert_allclose(uv, np.column_stack((cols, rows)), atol=1e-9)
    rebuilt = np.full(SMALL.shape, np.nan)
    rebuilt[rows, cols] = z
    np.testing.assert_array_equal(rebuilt[mask], depth[mask])
    assert np.all(np.isnan(rebuilt[~mask]))


def test_deproject_agrees_with_the_stereo_camera_convention() -> None:
    stereo = StereoCameraModel(160, 120, 140.0, 140.0, 79.5, 59.5, 0.1, (0.0, 0.0, 0.0), np.eye(3))
    u, v, z = np.array([0.0, 80.0, 159.0]), np.array([0.0, 30.0, 119.0]), np.array([0.5, 1.0, 2.0])
    ours = deproject_pixels(u, v, z, SMALL)
    np.testing.assert_allclose(ours, stereo.deproject(u, v, stereo.disparity_of_depth(z)), atol=1e-12)
    with pytest.raises(ConfigError, match="shape"):
        deproject(np.ones((3, 3)), SMALL)


def _rotation(q: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = np.asarray(q) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


_unit = st.floats(min_value=-1.0, max_value=1.0)
_quaternions = st.tuples(_unit, _unit, _unit, _unit).filter(lambda q: sum(c * c for c in q) > 0.01)
_translations = st.tuples(*(st.floats(min_value=-3.0, max_value=3.0) for _ in range(3)))
_transforms = st.builds(lambda q, t: RigidTransform(_rotation(q), np.array(t)), _quaternions, _translations)


@settings(max_examples=100, deadline=None)
@given(_transforms, _transforms, _transforms)
def test_transform_identities(a: RigidTransform, b: RigidTransform, c: RigidTransform) -> None:
    p = np.array([[0.3, -1.2, 2.0], [1.0, 0.0, 0.5]])
    ident = RigidTransform.identity()
    for t in (a.compose(a.inverse()), a.inverse().compose(a)):
        np.testing.assert_allclose(t.as_matrix(), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(a.compose(ident).as_matrix(), a.as_matrix(), atol=0)
    np.testing.assert_allclose(a.inverse().inverse().as_matrix(), a.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(
        a.compose(b).compose(c).as_matrix(), a.compose(b.compose(c)).as_matrix(), atol=1e-12
    )
    np.testing.assert_allclose(a.compose(b).apply(p), a.apply(b.apply(p)), atol=1e-12)
    np.testing.assert_allclose(a.compose(b).as_matrix(), a.as_matrix() @ b.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(a.inverse().apply(a.apply(p)), p, atol=1e-12)
    np.testing.assert_allclose(RigidTransform.from_matrix(a.as_matrix()).as_matrix(), a.as_matrix())
    np.testing.assert_allclose(a.apply(p[0]), a.apply(p)[0])


@settings(max_examples=50, deadline=None)
@given(_transforms, _transforms)
def test_camera_to_world_is_eq_3(camera_in_tool: RigidTransform, tool_in_world: RigidTransform) -> None:
    rng = np.random.default_rng(7)
    pc = rng.uniform(-1.0, 1.0, (10, 3))
    (r1, t1), (r2, t2) = camera_in_tool, tool_in_world
    expected = (r2 @ (r1 @ pc.T + t1[:, None]) + t2[:, None]).T  # eq. (3)
    np.testing.assert_allclose(camera_to_world(pc, camera_in_tool, tool_in_world), expected, atol=1e-12)
    as_matrices = camera_to_world(pc, camera_in_tool.as_matrix(), tool_in_world.as_matrix())
    as_pairs = camera_to_world(pc, (r1, t1), (np.asarray(r2), list(t2)))
    np.testing.assert_allclose(as_matrices, expected, atol=1e-12)
    np.testing.assert_allclose(as_pairs, expected, atol=1e-12)


def test_transform_validation() -> None:
    t = RigidTransform(np.eye(3), [1.0, 2.0, 3.0])
    assert not t.rotation.flags.writeable and not t.translation.flags.writeable
    with pytest.raises(ConfigError, match="proper rotation"):
        RigidTransform(np.diag([1.0, 1.0, -1.0]), np.zeros(3))  # a reflection
    with pytest.raises(ConfigError, match="proper rotation"):
        RigidTransform(2 * np.eye(3), np.zeros(3))
    with pytest.raises(ConfigError, match="finite"):
        RigidTransform(np.eye(3), [0.0, math.nan, 0.0])
    with pytest.raises(ConfigError, match="shape"):
        RigidTransform(np.eye(2), np.zeros(2))
    with pytest.raises(ConfigError, match="translation"):
        RigidTransform(np.eye(3), np.zeros(4))
    with pytest.raises(ConfigError, match="last row"):
        RigidTransform.from_matrix(np.ones((4, 4)))
    with pytest.raises(ConfigError, match="tool_in_world"):
        camera_to_world(np.zeros((1, 3)), t, "up")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="points"):
        t.apply(np.zeros((2, 2)))


# --- the whole chain --------------------------------------------------------------------------


def test_chain_keeps_a_fronto_parallel_plane_exactly() -> None:
    rng = np.random.default_rng(8)
    chain = DepthPrefilter(SMALL)
    for _ in range(4):
        depth = np.full(SMALL.shape, 0.8)
        depth[rng.random(SMALL.shape) < 0.1] = 0.0
        depth[rng.random(SMALL.shape) < 0.01] = 3.5  # salt
        depth[50:60, 70:90] = np.nan
        result = chain.process(depth, rate_hz=12.0)
    assert result.frames == 4
    np.testing.assert_allclose(result.depth, 0.8, rtol=0, atol=1e-12)


def _window_range(depth: np.ndarray) -> float:
    """A bound [m] on the depth range inside any 5x5 window of a smooth map: 2 px each way."""
    return 2.0 * float(np.abs(np.diff(depth, axis=0)).max() + np.abs(np.diff(depth, axis=1)).max())


def test_chain_keeps_a_tilted_plane_a_plane() -> None:
    rng = np.random.default_rng(9)
    truth = _plane_depth(SMALL, np.array([0.3, -0.2, 1.0]), 1.0)  # 0.85-1.43 m, up to 4 mm/px
    chain = DepthPrefilter(SMALL)
    any_hole = np.zeros(SMALL.shape, dtype=bool)
    for _ in range(3):
        depth = truth.copy()
        depth[rng.random(SMALL.shape) < 0.01] = 0.0
        depth[40:46, 60:70] = np.nan
        any_hole |= ~(depth > 0)
        result = chain.process(depth, rate_hz=25.0)
    assert result.frames == 2
    error = np.abs(result.depth - truth)
    # the median of a monotone map over a full, symmetric 5x5 window is its centre value
    full = ~ndimage.maximum_filter(any_hole, size=5, mode="constant", cval=True)
    assert full.sum() > 0.3 * full.size
    assert np.max(error[full]) < 1e-12
    # elsewhere (holes cut the window, or the border does) every value stays a weighted
    # mean of depths from the pixel's 5x5 window, and the points stay on the plane
    bound = _window_range(truth)
    assert np.max(error) <= bound
    assert _plane_residual(deproject(result.depth, SMALL)) <= bound
    inside_hole = np.zeros(SMALL.shape, dtype=bool)
    inside_hole[42:44, 62:68] = True  # beyond the median's reach: filled by diffusion only
    assert np.max(error[inside_hole]) < 0.25 * bound


def test_chain_removes_spikes_on_a_tilted_plane() -> None:
    rng = np.random.default_rng(10)
    truth = _plane_depth(SMALL, np.array([0.3, -0.2, 1.0]), 1.0)
    depth = truth.copy()
    salt = rng.random(SMALL.shape) < 0.01
    depth[salt] = rng.uniform(0.2, 4.0, salt.sum())
    depth[rng.random(SMALL.shape) < 0.05] = 0.0
    result = DepthPrefilter(SMALL).process(depth, rate_hz=25.0)
    # a spike moves the median by a rank or two at most: within the window's depth range
    assert np.max(np.abs(result.depth - truth)) <= _window_range(truth)
    assert not np.isnan(result.depth).any()
    np.testing.assert_array_equal(result.filled, depth == 0.0)


def test_chain_is_median_then_average_then_inpaint() -> None:
    rng = np.random.default_rng(11)
    chain = DepthPrefilter(SMALL, inpaint_iterations=20)
    average = TemporalAverage(3)
    for _ in range(5):
        depth = rng.uniform(0.5, 2.0, SMALL.shape)
        depth[rng.random(SMALL.shape) < 0.3] = 0.0
        depth[rng.random(SMALL.shape) < 0.02] = 7.0  # beyond the 5 m range: invalid
        result = chain.process(depth, rate_hz=17.0)  # N = round(50 / 17) = 3
        expected = inpaint(average.push(median5(np.where(depth <= 5.0, depth, 0.0))), iterations=20)
        np.testing.assert_array_equal(result.depth, expected)
    assert result.frames == 3


def test_chain_rejects_bad_frames_and_keeps_its_state() -> None:
    rng = np.random.default_rng(12)
    frames = [rng.uniform(0.5, 2.0, SMALL.shape) for _ in range(3)]
    reference = DepthPrefilter(SMALL)
    for f in frames:
        expected = reference.process(f, 10.0)
    chain = DepthPrefilter(SMALL)
    chain.process(frames[0], 10.0)
    chain.process(frames[1], 10.0)
    bad_frames = (
        (np.full(SMALL.shape, np.nan), "no valid pixel"),
        (np.zeros(SMALL.shape), "no valid pixel"),
        (np.full(SMALL.shape, 9.0), "no valid pixel"),
        (np.ones((120, 161)), "shape"),
        (np.ones((0, 160)), "empty"),
        (np.ones(SMALL.shape, dtype=np.uint16), "float"),
    )
    for bad, match in bad_frames:
        with pytest.raises(ConfigError, match=match) as info:
            chain.process(bad, 10.0)
        assert "\n" not in str(info.value)
    for rate in (0.0, math.nan):
        with pytest.raises(ConfigError, match="update rate"):
            chain.process(frames[2], rate)
    result = chain.process(frames[2], 10.0)
    np.testing.assert_array_equal(result.depth, expected.depth)
    chain.reset()
    np.testing.assert_array_equal(chain.process(frames[2], 10.0).depth, median5(frames[2]))
    with pytest.raises(ConfigError, match="ToFIntrinsics"):
        DepthPrefilter((160, 120))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="at least one"):
        prefilter([], SMALL, 10.0)


def test_chain_never_makes_nan_where_the_input_was_valid() -> None:
    rng = np.random.default_rng(13)
    chain = DepthPrefilter(SMALL, inpaint_iterations=0)
    for _ in range(6):
        depth = rng.uniform(0.5, 2.0, SMALL.shape)
        depth[rng.random(SMALL.shape) < 0.9] = np.nan
        result = chain.process(depth, rate_hz=float(rng.uniform(2.0, 25.0)))
        assert not np.isnan(result.depth[np.isfinite(depth)]).any()


# --- the PNG reader ---------------------------------------------------------------------------


def _paeth(a: int, b: int, c: int) -> int:
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    return a if pa <= pb and pa <= pc else (b if pb <= pc else c)


def _encode_png(image: np.ndarray, colour_type: int = 0, interlace: int = 0) -> bytes:
    """A PNG of a grayscale image, rows filtered with None, Sub, Up, Average, Paeth in turn."""
    bit_depth = 16 if image.dtype == np.uint16 else 8
    bpp = bit_depth // 8
    data = image.astype(">u2").tobytes() if bit_depth == 16 else image.tobytes()
    stride = image.shape[1] * bpp
    prior = [0] * stride
    out = bytearray()
    for r in range(image.shape[0]):
        line = list(data[r * stride : (r + 1) * stride])
        kind = r % 5
        filtered = []
        for i, x in enumerate(line):
            a = line[i - bpp] if i >= bpp else 0
            b = prior[i]
            c = prior[i - bpp] if i >= bpp else 0
            pred = (0, a, b, (a + b) // 2, _paeth(a, b, c))[kind]
            filtered.append((x - pred) & 0xFF)
        out += bytes([kind, *filtered])
        prior = line

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    ihdr = struct.pack(">IIBBBBB", image.shape[1], image.shape[0], bit_depth, colour_type, 0, 0, interlace)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"tEXt", b"Comment\x00test")
        + chunk(b"IDAT", zlib.compress(bytes(out)))
        + chunk(b"IEND", b"")
    )


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_png_decodes_all_five_filters(dtype: type[np.unsignedinteger]) -> None:
    rng = np.random.default_rng(14)
    image = rng.integers(0, np.iinfo(dtype).max, (11, 7), endpoint=True).astype(dtype)
    decoded = decode_png(_encode_png(image))
    assert decoded.dtype == dtype
    np.testing.assert_array_equal(decoded, image)


def test_png_refuses_what_it_does_not_support() -> None:
    image = np.arange(12, dtype=np.uint8).reshape(3, 4)
    good = _encode_png(image)
    with pytest.raises(DecodeError, match="signature"):
        decode_png(b"GIF89a" + good[6:])
    corrupt = bytearray(good)
    corrupt[20] ^= 0xFF  # inside the IHDR chunk
    with pytest.raises(DecodeError, match="CRC mismatch"):
        decode_png(bytes(corrupt))
    with pytest.raises(DecodeError, match="grayscale"):
        decode_png(_encode_png(image, colour_type=2))
    with pytest.raises(DecodeError, match="interlaced"):
        decode_png(_encode_png(image, interlace=1))
    with pytest.raises(DecodeError, match="no IEND"):
        decode_png(good[:-12])
    with pytest.raises(DecodeError, match="cannot read"):
        read_png("no-such-file.png")


# --- real PrimeSense depth frames -------------------------------------------------------------


@pytest.fixture(scope="module")
def real_frames() -> list[np.ndarray]:
    """The five consecutive Redwood depth frames [m] (0 = invalid)."""
    try:
        paths = [data_file("open3d_testdata", "RGBD", "depth", f"0000{i}.png") for i in range(5)]
    except MissingData as exc:
        pytest.skip(str(exc))
    frames = []
    for path in paths:
        raw = read_png(path)
        assert raw.shape == (480, 640) and raw.dtype == np.uint16
        frames.append(raw.astype(float) * 1e-3)  # mm → m
    return frames


def test_real_png_matches_pillow(real_frames: list[np.ndarray]) -> None:
    image = pytest.importorskip("PIL.Image")
    path = data_file("open3d_testdata", "RGBD", "depth", "00000.png")
    np.testing.assert_array_equal(read_png(path), np.asarray(image.open(path)).astype(np.uint16))


def test_real_frames_look_like_depth(real_frames: list[np.ndarray]) -> None:
    for depth in real_frames:
        valid = depth > 0
        assert 0.5 < valid.mean() < 1.0  # structured light: some holes, mostly valid
        assert 0.3 < np.median(depth[valid]) < 5.0


def test_real_median_fills_isolated_holes_and_keeps_valid_pixels(real_frames: list[np.ndarray]) -> None:
    rng = np.random.default_rng(15)
    depth = real_frames[0].copy()
    # the recorded holes are large (shadows, the frame's border); add isolated dropouts
    full = ndimage.minimum_filter(depth > 0, size=3, mode="constant", cval=False)
    rows, cols = np.nonzero(full)
    pick = rng.choice(rows.size, 2000, replace=False)
    dropped = np.zeros(depth.shape, dtype=bool)
    dropped[rows[pick], cols[pick]] = True
    dropped &= ndimage.convolve(dropped.astype(int), np.ones((3, 3), dtype=int), mode="constant") == 1
    assert dropped.sum() > 1500
    depth[dropped] = 0.0
    holes = depth == 0
    out = median5(depth)
    assert not np.isnan(out[dropped]).any()
    window_has_valid = ndimage.maximum_filter(~holes, size=5, mode="constant", cval=False)
    np.testing.assert_array_equal(np.isnan(out), ~window_has_valid)
    assert np.percentile(np.abs(out - real_frames[0])[dropped], 95) < 0.02  # the recorded depth
    change = np.abs(out - depth)[~holes]
    assert np.percentile(change, 95) < 0.02  # the median moves valid depths little (edges move)
    chained = DepthPrefilter(PRIMESENSE).process(depth, rate_hz=25.0)
    assert np.all(np.isfinite(chained.depth))
    np.testing.assert_array_equal(chained.depth[~holes], out[~holes])  # one frame: the median's values


def test_real_inpaint_keeps_valid_pixels(real_frames: list[np.ndarray]) -> None:
    depth = real_frames[1]
    out = inpaint(depth)
    valid = depth > 0
    np.testing.assert_array_equal(out[valid], depth[valid])
    assert not np.isnan(out).any()


def test_real_chain(real_frames: list[np.ndarray]) -> None:
    chain = DepthPrefilter(PRIMESENSE)
    first = chain.process(real_frames[0], rate_hz=10.0)  # N = 5; one frame so far
    valid = valid_mask(real_frames[0], PRIMESENSE)
    np.testing.assert_array_equal(first.depth[valid], median5(real_frames[0])[valid])
    for depth in real_frames[1:]:
        result = chain.process(depth, rate_hz=10.0)
        assert np.all(np.isfinite(result.depth))  # every hole filled, no NaN anywhere
        np.testing.assert_array_equal(result.filled, ~valid_mask(depth, PRIMESENSE))
        lo, hi = PRIMESENSE.min_range, PRIMESENSE.max_range
        assert np.all((result.depth >= lo) & (result.depth <= hi))
    assert result.frames == 5
    points = deproject(result.depth, PRIMESENSE)
    assert points.shape == (480 * 640, 3)
    world = camera_to_world(points, RigidTransform.identity(), (np.eye(3), np.array([0.0, 0.0, 1.0])))
    np.testing.assert_allclose(world[:, 2], points[:, 2] + 1.0)
