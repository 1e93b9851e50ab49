"""Tests of the depth-map cleaning (lagless.systems.pointcloud.self_filter) and of the local surface
fit (lagless.systems.pointcloud.local_surface) that the point-cloud remote side uses."""

from __future__ import annotations

import mujoco
import numpy as np

from lagless.systems.pointcloud.cloud_model import CloudModel
from lagless.systems.pointcloud.local_surface import surface_at
from lagless.systems.pointcloud.self_filter import Pinhole, RobotShape, without_edges, without_robot
from lagless.systems.pointcloud.tof import ToFCamera, ToFParams
from lagless.systems.pointcloud.world import build_book_plank_world


def test_edges_go_and_flat_surfaces_stay() -> None:
    depth = np.full((20, 30), 0.4)
    depth[:, 15:] = 0.45  # a 5 cm step
    out = without_edges(depth, 0.015)
    assert np.isnan(out[:, 14:16]).all()  # both sides of the step
    assert np.isfinite(out[:, :14]).all() and np.isfinite(out[:, 16:]).all()
    tilted = 0.4 + 0.001 * np.arange(30)[None, :] * np.ones((20, 1))
    assert np.isfinite(without_edges(tilted, 0.015)).all()


def test_the_robot_leaves_the_frame_and_the_book_stays() -> None:
    world = build_book_plank_world()
    tof = ToFCamera(world, ToFParams(), np.random.default_rng(0))
    depth = tof.capture()
    names = [mujoco.mj_id2name(world.model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(world.model.ngeom)]
    geoms = tof.hit_geoms()
    robot = np.isin(geoms, [names.index("tool"), names.index("rod")])
    book = geoms == names.index("book")
    fx, fy, cx, cy = tof.intrinsics
    camera = Pinhole(tof.position, tof.rotation, fx, fy, cx, cy, 160, 120)
    out = without_robot(depth, camera, world.tool_position(), RobotShape(0.01, 0.006, 0.27, 0.003, 1))
    seen = robot & np.isfinite(depth)
    assert seen.sum() > 100 and np.isnan(out[seen]).mean() > 0.95
    assert np.isfinite(out[book]).mean() > 0.9 * np.isfinite(depth[book]).mean()


def _plane_cloud(rng: np.random.Generator, dense_side: bool) -> np.ndarray:
    xy = rng.uniform(-0.03, 0.03, (600, 2))
    if dense_side:  # three times the points on one side, as a camera looking from there
        xy = np.vstack((xy, rng.uniform((-0.03, -0.03), (0.0, 0.03), (1200, 2))))
    z = rng.normal(0.0, 0.001, len(xy))
    return np.column_stack((xy, z))


def test_the_plane_fit_finds_the_surface_and_eq_11_leans_with_the_sampling() -> None:
    rng = np.random.default_rng(1)
    model = CloudModel(deterministic=True)
    model.submit(_plane_cloud(rng, dense_side=True))
    tool = np.array((0.0, 0.0, 0.008))
    pca = surface_at(model.current(), tool, 0.02, 0.004, "pca")
    average = surface_at(model.current(), tool, 0.02, 0.004, "average")
    assert pca is not None and average is not None
    tilt = np.degrees(np.arccos(pca[0][2]))
    assert tilt < 2.0 and abs(pca[1][2]) < 5e-4
    assert np.degrees(np.arccos(average[0][2])) > 3 * tilt  # eq. (11) leans toward the sparse side
    assert surface_at(model.current(), np.array((1.0, 1.0, 1.0)), 0.02, 0.004) is None
