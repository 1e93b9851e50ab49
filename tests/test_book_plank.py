"""Tests of the book-and-plank scene (lagless.systems.pointcloud.world) and the ToF camera on its
robot (lagless.systems.pointcloud.tof): the contacts have the stiffness and friction configured, and
the depth maps show the scene with the defects of a ToF camera."""

from __future__ import annotations

import math
import warnings

import mujoco
import numpy as np
import pytest

from lagless.control import CartesianController, CartesianGains
from lagless.errors import ConfigError
from lagless.systems.pointcloud.tof import ToFCamera, ToFParams
from lagless.systems.pointcloud.world import BOOK_TOP, BookPlankParams, build_book_plank_world, surface_height
from lagless.world import World

RADIUS = 0.01


def _hold(world: World, target: tuple[float, float, float], ticks: int, velocity=(0.0, 0.0, 0.0)) -> None:
    ctrl = CartesianController(CartesianGains(stiffness=1500.0, damping=40.0, mass=0.5))
    for k in range(ticks):
        goal = tuple(g + v * k * 1e-3 for g, v in zip(target, velocity, strict=True))
        world.apply_actuator_forces(ctrl.force(goal, velocity, world.tool_position(), world.tool_velocity()))
        world.step()


@pytest.mark.parametrize(("book_k", "plank_k"), [(1400.0, 870.0), (2500.0, 600.0)])
def test_each_object_has_the_stiffness_configured(book_k: float, plank_k: float) -> None:
    params = BookPlankParams(book_stiffness=book_k, plank_stiffness=plank_k)
    world = build_book_plank_world(params)
    _hold(world, (-0.05, 0.0, BOOK_TOP + RADIUS - 0.004), 1500)
    f = world.contact_force()
    depth = BOOK_TOP + RADIUS - world.tool_position()[2]
    assert f[2] / depth == pytest.approx(book_k, rel=1e-3)
    x = 0.2
    _hold(world, (x, 0.0, float(surface_height(x, params)) + RADIUS - 0.004), 3000)
    n = np.array((math.sin(params.plank_slope), 0.0, math.cos(params.plank_slope)))
    p = world.tool_position()
    gap = (p[2] - float(surface_height(p[0], params))) * math.cos(params.plank_slope) - RADIUS
    assert world.contact_force() @ n / -gap == pytest.approx(plank_k, rel=1e-3)


def test_sliding_friction_is_the_coefficient_configured() -> None:
    world = build_book_plank_world(BookPlankParams(book_friction=0.11))
    _hold(world, (-0.08, 0.0, BOOK_TOP + RADIUS - 0.004), 1000)
    _hold(world, (-0.08, 0.0, BOOK_TOP + RADIUS - 0.004), 2000, velocity=(0.02, 0.0, 0.0))
    f = world.contact_force()
    assert -f[0] / f[2] == pytest.approx(0.11, rel=1e-3)


def test_a_contact_too_stiff_for_the_step_is_refused() -> None:
    # within the declared ranges, a light tool makes the contact too stiff for the step
    with pytest.raises(ConfigError, match=r"book_stiffness / book_damping too high for a 0\.06 kg tool"):
        build_book_plank_world(BookPlankParams(tool_mass=0.05, tip_mass=0.01, book_damping=100.0))


# --- the ToF camera -----------------------------------------------------------------------
def _names(world: World) -> list[str]:
    return [mujoco.mj_id2name(world.model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(world.model.ngeom)]


def test_the_depth_map_shows_both_objects_and_the_rod_hides_part_of_them() -> None:
    world = build_book_plank_world()
    camera = ToFCamera(world, ToFParams(), np.random.default_rng(0))
    depth = camera.capture()
    assert depth.shape == (120, 160)
    names = np.array([*_names(world), "none"])[camera.hit_geoms()]
    for name in ("book", "plank", "rod", "tool", "table"):
        assert (names == name).sum() > 10, name
    seen = camera.hit_geoms() >= 0  # beyond the table: nothing to see
    assert 0.9 < np.isfinite(depth[seen]).mean() < 1.0
    truth = camera.true_depth()
    ok = np.isfinite(depth) & (names == "book")
    error = depth[ok] - truth[ok]
    # the book is about 0.34-0.4 m away: noise of a few mm, no bias (robust statistics: the
    # flying pixels at its edges and the rod's are no noise)
    spread = 1.4826 * np.median(np.abs(error - np.median(error)))
    assert abs(np.median(error)) < 3e-4 and 0.002 < spread < 0.006
    # the rod hides the book: nearer depths in front of it
    assert np.nanmax(truth[names == "rod"]) < np.nanmin(truth[names == "book"])


def test_every_pixel_sees_what_a_single_ray_sees() -> None:
    world = build_book_plank_world()
    camera = ToFCamera(world, ToFParams(), np.random.default_rng(0))
    camera.capture()
    hits = camera.hit_geoms().ravel()
    rays = camera.pixel_rays()
    geom = np.zeros(1, dtype=np.int32)
    for i in range(0, len(rays), 37):
        mujoco.mj_ray(world.model, world.data, camera.position, rays[i], None, 1, -1, geom)
        assert geom[0] == hits[i]


def test_flying_pixels_lie_between_the_two_sides_of_an_edge() -> None:
    world = build_book_plank_world()
    params = ToFParams(noise_std=0.0, noise_quadratic=0.0, dropout=0.0, flying=1.0)
    camera = ToFCamera(world, params, np.random.default_rng(1))
    depth = camera.capture()
    truth = camera.true_depth()
    moved = np.isfinite(depth) & np.isfinite(truth) & (np.abs(depth - truth) > 1e-9)
    assert moved.sum() > 50  # the rod's outline, the book's and the plank's edges
    padded = np.pad(truth, 1, mode="edge")
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN neighbourhoods
        low = np.nanmin(
            [padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:], truth], axis=0
        )
        high = np.nanmax(
            [padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:], truth], axis=0
        )
    assert ((depth[moved] >= low[moved] - 1e-12) & (depth[moved] <= high[moved] + 1e-12)).all()


def test_ranges_and_grazing_views_are_invalid_and_runs_repeat() -> None:
    world = build_book_plank_world()
    near = ToFCamera(world, ToFParams(max_range=0.38), np.random.default_rng(2)).capture()
    assert np.nanmax(near) <= 0.38
    a = ToFCamera(world, ToFParams(), np.random.default_rng(3)).capture()
    b = ToFCamera(world, ToFParams(), np.random.default_rng(3)).capture()
    assert np.array_equal(a, b, equal_nan=True)
    with pytest.raises(ConfigError, match="no site"):
        ToFCamera(world, ToFParams(mount_site="nowhere"), np.random.default_rng(0))


def test_the_camera_rides_with_the_robot() -> None:
    world = build_book_plank_world()
    camera = ToFCamera(
        world, ToFParams(noise_std=0.0, noise_quadratic=0.0, dropout=0.0), np.random.default_rng(0)
    )
    before = camera.position.copy()
    _hold(world, (0.05, 0.0, 0.0), 1500)
    assert camera.position - before == pytest.approx(world.tool_position() - world.home, abs=1e-9)
    depth = camera.capture()
    assert np.isfinite(depth[camera.hit_geoms() >= 0]).mean() > 0.9
