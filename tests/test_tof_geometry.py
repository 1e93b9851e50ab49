"""The ToF geometry pipeline (lagless.systems.pointcloud.geometry) gives the same maps in its
worker process as in this one, one frame later, and sends only what its rules allow; its
centred prefilter keeps the surface where the robot's own hole is."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.control import CartesianController, CartesianGains
from lagless.systems.pointcloud.cloud_feedback import CloudFrame, cloud_points
from lagless.systems.pointcloud.depth_filters import median5
from lagless.systems.pointcloud.geometry import (
    GeometryPipeline,
    GeometryWorker,
    centred_median,
    robot_silhouette,
)
from lagless.systems.pointcloud.remote import CloudRemoteParams, geometry_settings
from lagless.systems.pointcloud.self_filter import Pinhole, RobotShape
from lagless.systems.pointcloud.tof import ToFCamera, ToFParams
from lagless.systems.pointcloud.world import BOOK_TOP, build_book_plank_world


def _frames(worker: bool) -> list[np.ndarray | None]:
    world = build_book_plank_world()
    settings = geometry_settings(CloudRemoteParams(), world.timestep)
    rng = np.random.default_rng(4)
    geometry = (
        GeometryWorker(world.model, ToFParams(), rng, settings)
        if worker
        else GeometryPipeline(ToFCamera(world, ToFParams(), rng), settings)
    )
    ctrl = CartesianController(CartesianGains(stiffness=1500.0, damping=40.0, mass=0.5))
    out: list[np.ndarray | None] = []
    try:
        for tick in range(1200):
            target = (0.05 * min(tick, 600) / 600, 0.0, -0.03)  # a move, then still
            world.apply_actuator_forces(
                ctrl.force(target, (0.0, 0.0, 0.0), world.tool_position(), world.tool_velocity())
            )
            world.step()
            if tick % 20:
                continue
            if isinstance(geometry, GeometryWorker):
                frame = geometry.collect() if geometry.pending else None
                geometry.submit(world.data, tick, world.tool_position(), 0.0)
            else:
                frame = geometry.frame(tick, world.tool_position(), 0.0)
            out.append(None if frame is None else frame.counts)
    finally:
        if isinstance(geometry, GeometryWorker):
            geometry.close()
    return out


def test_the_worker_gives_the_maps_of_the_pipeline_here_one_frame_later() -> None:
    here, there = _frames(False), _frames(True)
    assert there[0] is None
    sent = [k for k, f in enumerate(here) if f is not None]
    assert len(sent) >= 3  # maps go out at the geometry rate, not every frame
    assert len(sent) < len(here)
    for k, frame in enumerate(here[:-1]):
        other = there[k + 1]
        assert (frame is None) == (other is None)
        if frame is not None and other is not None:
            assert np.array_equal(frame, other)


def _centred_median_oracle(depth: np.ndarray) -> np.ndarray:
    """The plain statement of centred_median: median5 on whole 5x5 windows, a 3x3 median on
    whole 3x3 windows, else the pixel itself; invalid stays NaN."""
    d = np.asarray(depth, dtype=float)
    h, w = d.shape
    valid = np.isfinite(d)
    out = d.copy()
    plain5 = median5(d)
    for r in range(h):
        for c in range(w):
            if not valid[r, c]:
                continue
            if 2 <= r < h - 2 and 2 <= c < w - 2 and valid[r - 2 : r + 3, c - 2 : c + 3].all():
                out[r, c] = plain5[r, c]
            elif 1 <= r < h - 1 and 1 <= c < w - 1 and valid[r - 1 : r + 2, c - 1 : c + 2].all():
                out[r, c] = np.median(d[r - 1 : r + 2, c - 1 : c + 2])
    return out


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 2**31 - 1),
    st.integers(1, 14),
    st.integers(1, 14),
    st.floats(0.0, 0.5),
)
def test_the_centred_median_equals_its_plain_statement(seed: int, h: int, w: int, holes: float) -> None:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.2, 1.5, (h, w))
    depth[rng.random((h, w)) < holes] = np.nan
    np.testing.assert_array_equal(centred_median(depth), _centred_median_oracle(depth))


def test_the_centred_median_keeps_a_tilted_surface_next_to_a_hole() -> None:
    rows, cols = np.mgrid[0:40, 0:50]
    ramp = 0.3 + 0.003 * rows + 0.001 * cols  # a tilted face: 3 mm per row, 1 mm per column [m]
    depth = ramp.copy()
    depth[15:22, 20:28] = np.nan  # the hole the robot leaves
    out = centred_median(depth)
    assert np.isnan(out[15:22, 20:28]).all()  # holes are left to the inpainting
    valid = np.isfinite(depth)
    np.testing.assert_allclose(out[valid], ramp[valid], atol=1e-12)  # a ramp's median is its centre
    spiked = depth.copy()
    spiked[5, 5] += 0.05  # an outlier
    assert centred_median(spiked)[5, 5] == pytest.approx(ramp[5, 5], abs=0.0015)  # gone
    # the median of the valid pixels of a cut window fills the hole and shifts its rim by
    # millimetres: what "centred" avoids
    cut = median5(depth)
    assert np.isfinite(cut[16, 21])
    assert abs(cut[14, 24] - ramp[14, 24]) > 0.002


def test_the_silhouette_covers_the_tool_seen_from_above() -> None:
    down = np.array(((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)))  # optical axis -z
    camera = Pinhole(np.array((0.0, 0.0, 0.5)), down, 100.0, 100.0, 49.5, 49.5, 100, 100)
    tool = np.array((0.0, 0.0, 0.2))  # 30 cm below the camera, on the optical axis
    shape = RobotShape(0.01, 0.0, 0.0, 0.002, 0)  # the sphere alone, 2 mm margin
    mask = robot_silhouette(camera, tool, shape)
    rows, cols = np.mgrid[0:100, 0:100]
    off_axis = np.hypot(rows - 49.5, cols - 49.5)  # [px]
    edge = 100.0 * math.tan(math.asin(0.012 / 0.3))  # where rays graze the grown sphere [px]
    assert mask[off_axis < edge - 0.5].all()
    assert not mask[off_axis > edge + 0.5].any()
    grown = robot_silhouette(camera, tool, RobotShape(0.01, 0.0, 0.0, 0.002, 1))
    assert grown.sum() > mask.sum() and (grown | mask).sum() == grown.sum()


def test_the_silhouette_of_the_rod_matches_a_sampled_one() -> None:
    # the closed form of the ray-to-segment distance against 400 points along the rod
    world = build_book_plank_world()
    camera = ToFCamera(world, ToFParams(), np.random.default_rng(0))
    fx, fy, cx, cy = camera.intrinsics
    pinhole = Pinhole(camera.position, camera.rotation, fx, fy, cx, cy, 160, 120)
    tool = world.tool_position()
    shape = RobotShape(0.01, 0.006, 0.27, 0.003, 0)
    rows, cols = np.mgrid[0:120, 0:160]
    rays = np.stack(((cols - cx) / fx, (rows - cy) / fy, np.ones(rows.shape)), axis=-1) @ camera.rotation.T
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    rod = tool + np.linspace(0.0, 1.0, 400)[:, None] * np.array((0.0, 0.0, 0.27))
    away = rod - camera.position  # (400, 3)
    along = np.einsum("hwk,nk->hwn", rays, away)
    gap = np.sum(away**2, axis=-1) - along**2  # squared distance of each rod point from each ray
    sampled = gap.min(axis=-1) < (0.006 + 0.003) ** 2
    sphere = np.sum((tool - camera.position) ** 2) - ((tool - camera.position) @ rays.reshape(-1, 3).T) ** 2
    sampled |= sphere.reshape(120, 160) < (0.01 + 0.003) ** 2
    np.testing.assert_array_equal(robot_silhouette(pinhole, tool, shape), sampled)


def _hover_map_error(prefilter: str) -> tuple[float, float]:
    """Mean and largest height [m] over the book of the map's points within 25 mm of the tool,
    held 35 mm above the book's point A for 26 ToF frames."""
    world = build_book_plank_world()
    world.data.qpos[:3] = np.array((-0.06, 0.0, 0.095)) - world.home
    mujoco.mj_forward(world.model, world.data)
    params = dataclasses.replace(CloudRemoteParams(), prefilter=prefilter)
    settings = geometry_settings(params, world.timestep)
    pipeline = GeometryPipeline(ToFCamera(world, ToFParams(), np.random.default_rng(0)), settings)
    frame = None
    for k in range(26):
        frame = pipeline.frame(20 * k, world.tool_position(), 0.0) or frame
    assert frame is not None
    fx, fy, cx, cy = pipeline.camera.intrinsics
    sent = CloudFrame(frame.camera_in_world, fx, fy, cx, cy, params.depth_scale, b"")
    points = cloud_points(sent, frame.counts)
    near = np.hypot(points[:, 0] + 0.06, points[:, 1]) < 0.025
    height = points[near, 2] - BOOK_TOP
    return float(height.mean()), float(np.abs(height).max())


def test_the_map_under_the_hovering_tool_lies_on_the_book() -> None:
    # the tool's and rod's hole is where the tool is about to touch: the centred prefilter
    # keeps it on the surface, the published chain raises it by a millimetre on average
    mean, worst = _hover_map_error("centred")
    assert abs(mean) < 3e-4 and worst < 2e-3
    mean, worst = _hover_map_error("paper")
    assert mean > 5e-4 and worst > 3e-3
