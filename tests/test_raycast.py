"""Tests of the incremental pixel ray cast (lagless.sensors.raycast): it gives what casting
every ray against the whole scene gives, for any pose of the arm and any scene."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.sensors.camera import StereoCameraModel, look_at
from lagless.sensors.raycast import PixelRays, RayHits
from lagless.systems.planar.arm_world import ArmWorld
from lagless.systems.planar.stereo import StereoCamera, StereoParams, default_camera_model
from lagless.systems.planar.world import build_curved_world


@functools.cache
def _world() -> ArmWorld:
    return build_curved_world()


def _assert_same(a: RayHits, b: RayHits) -> None:
    assert np.array_equal(a.geom, b.geom)
    assert np.array_equal(a.dist, b.dist)
    hit = a.geom >= 0
    assert np.array_equal(a.normal[hit], b.normal[hit])


@settings(max_examples=60, deadline=None)
@given(st.floats(-3.1, 3.1), st.floats(-2.6, 2.6))
def test_the_incremental_cast_equals_the_full_cast_for_any_arm_pose(q1: float, q2: float) -> None:
    w = _world()
    w.set_joint_positions((q1, q2))
    camera = default_camera_model()
    _assert_same(
        PixelRays(w.model, w.data, camera, 1.5).cast(),
        PixelRays(w.model, w.data, camera, 1.5, all_rays=True).cast(),
    )


def test_the_arm_in_front_is_recast_and_covers_few_pixels() -> None:
    w = _world()
    w.set_joint_positions(w.kinematics.inverse(w.arc_point(0.0, 0.003)))  # touching, in view
    rays = PixelRays(w.model, w.data, default_camera_model(), 1.5)
    hits = rays.cast()
    moving = np.isin(hits.geom, [w.model.geom(n).id for n in ("upper_arm", "forearm", "stick", "tip")])
    assert moving.sum() > 50
    recast = np.zeros(hits.geom.size, dtype=bool)
    recast[rays.moving_pixels()] = True
    assert recast[moving].all()
    assert recast.mean() < 0.25  # the point of it: most rays are not cast again
    assert not rays.background.geom.flags.writeable


def _ball_scene(free_plane: bool) -> mujoco.MjModel:
    plane = '<geom type="plane" size="1 1 0.1"/>' if free_plane else ""
    return mujoco.MjModel.from_xml_string(f"""
    <mujoco>
      <worldbody>
        <geom name="floor" type="box" size="1 1 0.01" pos="0 0 -0.01"/>
        <body name="ball" pos="0 0 0.1"><freejoint/><geom type="sphere" size="0.05"/>
          <geom type="box" size="0.02 0.02 0.08" pos="0.06 0 0"/></body>
        <body name="flat" mocap="true" pos="0 0 0.3">{plane}
          <geom type="cylinder" size="0.03 0.01"/></body>
      </worldbody>
    </mujoco>""")


@pytest.mark.parametrize("free_plane", [False, True])
def test_other_geom_kinds_and_unbounded_geoms(free_plane: bool) -> None:
    model = _ball_scene(free_plane)
    data = mujoco.MjData(model)
    position = np.array((0.6, -0.5, 0.7))
    camera = StereoCameraModel(
        64, 48, 80.0, 80.0, 31.5, 23.5, 0.1, (0.6, -0.5, 0.7), look_at(position, np.zeros(3))
    )
    fast = PixelRays(model, data, camera, 3.0)
    full = PixelRays(model, data, camera, 3.0, all_rays=True)
    rng = np.random.default_rng(0)
    for _ in range(20):
        data.qpos[:3] = rng.uniform(-0.2, 0.2, 3) + np.array((0.0, 0.0, 0.1))
        data.qpos[3:7] = rng.normal(size=4)
        data.qpos[3:7] /= np.linalg.norm(data.qpos[3:7])
        data.mocap_pos[0] = rng.uniform(-0.2, 0.2, 3) + np.array((0.0, 0.0, 0.3))
        mujoco.mj_kinematics(model, data)
        _assert_same(fast.cast(), full.cast())
    if free_plane:  # an unbounded moving geom (a mocap plane): every pixel is cast again
        assert fast.moving_pixels().size == camera.width * camera.height


def test_the_image_is_the_same_with_either_cast() -> None:
    w = _world()
    w.set_joint_positions(w.kinematics.inverse(w.arc_point(0.3, 0.003)))
    images = [
        StereoCamera(
            w, default_camera_model(), np.random.default_rng(5), StereoParams(ray_cast=kind)
        ).capture()
        for kind in ("moving", "all")
    ]
    assert np.array_equal(*images, equal_nan=True)
