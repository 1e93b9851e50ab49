"""Tests of the curved-surface scene: the compliant arm (lagless.systems.planar.world), its nominal
kinematics and force controller (lagless.systems.planar.arm_control) and the stereo camera
(lagless.systems.planar.stereo)."""

from __future__ import annotations

import functools
import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.errors import ConfigError
from lagless.systems.planar.arm_control import ArmForceController, ArmKinematics
from lagless.systems.planar.arm_world import ArmWorld
from lagless.systems.planar.stereo import StereoCamera, StereoParams, default_camera_model
from lagless.systems.planar.world import (
    BASE,
    LINK1,
    LINK2,
    TIP_RADIUS,
    CurvedSurfaceParams,
    build_curved_world,
)

ARM_GEOMS = ("upper_arm", "forearm", "stick", "tip")
FB = 740.0 * 0.09  # the default camera's fx * baseline [px m]


def _geom(world: ArmWorld, name: str) -> int:
    return int(mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_GEOM, name))


@functools.cache
def _shared_world() -> ArmWorld:
    """One default world for the property tests (each example sets the state it needs)."""
    return build_curved_world()


def _outward(world: ArmWorld, angle: float) -> np.ndarray:
    """The outward unit normal (2,) at the arc angle ``angle`` [rad]."""
    n: np.ndarray = world.arc_point(angle, 1.0) - world.arc_point(angle, 0.0)
    return n


def _press(world: ArmWorld, angle_deg: float, force: float, steps: int = 3000) -> None:
    """From 1 cm off the surface, push the tip into it at the arc angle with ``force`` [N]
    along the inward normal (Jᵀ F on the encoders, plus Cartesian damping), until at rest."""
    angle = math.radians(angle_deg)
    out = _outward(world, angle)
    world.reset(world.kinematics.inverse(world.arc_point(angle, TIP_RADIUS + 0.01)))
    kin = world.kinematics
    ctrl = ArmForceController(kin, world.torque_limits)
    for _ in range(steps):
        q = world.joint_positions()
        v = kin.jacobian(q) @ world.joint_velocities()
        world.apply_joint_torques(ctrl.torques(q, -force * out - 15.0 * v))
        world.step()


# --- the scene and its accessors -------------------------------------------------------------
def test_scene_geometry_and_reset() -> None:
    w = build_curved_world()
    assert w.timestep == 0.001
    assert (w.kinematics.link1, w.kinematics.link2, w.kinematics.base) == (LINK1, LINK2, BASE[:2])
    assert np.allclose(w.surface_center, (0.64, 0.0)) and w.surface_radius == pytest.approx(0.12)
    tip = w.tip_position()
    assert tip[2] == pytest.approx(BASE[2])
    assert w.surface_distance(tip) == pytest.approx(0.05 + TIP_RADIUS)  # start_clearance
    assert np.allclose(w.joint_positions(), w.start_q) and w.start_q[1] < 0  # elbow on the left
    w.step()
    w.reset((0.1, -1.0))
    assert w.time == 0.0 and np.allclose(w.joint_positions(), (0.1, -1.0))


def test_accessors_have_the_right_shapes_and_signs() -> None:
    w = build_curved_world()
    for value in (w.tip_position(), w.tip_velocity(), w.tip_force_raw(), w.contact_force()):
        assert value.shape == (3,) and value.dtype == np.float64
    for value in (w.joint_positions(), w.joint_velocities(), w.torque_limits):
        assert value.shape == (2,)
    assert w.passive_deflections().shape == (3,)
    # at rest in free space: no force, no contact
    assert np.array_equal(w.tip_velocity(), np.zeros(3)) and np.array_equal(w.tip_force_raw(), np.zeros(3))
    assert w.contacts() == [] and np.array_equal(w.contact_force(), np.zeros(3))
    # the inward normal where the surface faces the base points away from it (+x)
    assert np.allclose(w.surface_normal_at(w.arc_point(0.0, 0.02)), (1.0, 0.0))
    n = w.surface_normal_at((0.64, 0.3, 0.1))
    assert np.allclose(n, (0.0, -1.0)) and np.allclose(w.surface_normal_at(w.surface_center), (1.0, 0.0))
    assert w.surface_distance(w.surface_center) == pytest.approx(-0.12)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-1.5, 1.5),
    st.floats(-2.5, 0.0),
    st.lists(st.floats(-0.3, 0.3), min_size=5, max_size=5),
)
def test_nominal_kinematics_is_the_truth_without_deflection(q1: float, q2: float, qd: list[float]) -> None:
    w = _shared_world()
    w.set_joint_positions((q1, q2))
    site_id = int(mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_SITE, "tip"))
    site = w.data.site_xpos[site_id]
    assert np.allclose(w.kinematics.tip((q1, q2)), w.tip_position()[:2], atol=1e-12)
    assert np.allclose(w.tip_position(), site, atol=1e-12)
    # the analytic tip velocity is the site's, with every joint moving
    w.data.qvel[:5] = qd
    jac = np.zeros((3, w.model.nv))
    mujoco.mj_jacSite(w.model, w.data, jac, None, site_id)
    assert np.allclose(w.tip_velocity(), jac @ w.data.qvel, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.05, 1.0), st.floats(0.05, 1.0), st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi))
def test_jacobian_matches_finite_differences(l1: float, l2: float, q1: float, q2: float) -> None:
    kin = ArmKinematics(l1, l2, (0.3, -0.2))
    h = 1e-6
    fd = np.column_stack(
        [
            (kin.tip((q1 + h * e[0], q2 + h * e[1])) - kin.tip((q1 - h * e[0], q2 - h * e[1]))) / (2 * h)
            for e in np.eye(2)
        ]
    )
    assert np.allclose(kin.jacobian((q1, q2)), fd, atol=1e-7)
    qdot = np.array((0.7, -1.3))
    position, velocity = kin.tip_motion((q1, q2), qdot)
    assert np.allclose(position, kin.tip((q1, q2)), rtol=0, atol=1e-15)
    assert np.allclose(velocity, kin.jacobian((q1, q2)) @ qdot, rtol=0, atol=1e-14)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.06, 0.64), st.floats(-math.pi, math.pi), st.sampled_from((-1, 1)))
def test_inverse_kinematics_round_trips(r: float, bearing: float, elbow: int) -> None:
    kin = ArmKinematics(LINK1, LINK2, BASE)
    p = np.array((r * math.cos(bearing), r * math.sin(bearing)))
    q = kin.inverse(p, elbow=elbow)
    assert np.allclose(kin.tip(q), p, atol=1e-9) and q[1] * elbow >= 0


def test_inverse_kinematics_refuses_a_point_out_of_reach() -> None:
    kin = ArmKinematics(LINK1, LINK2)
    with pytest.raises(ConfigError, match=r"out of the arm's reach \[0.05, 0.65\]"):
        kin.inverse((0.7, 0.0))


def test_force_controller_is_a_bounded_jacobian_transpose() -> None:
    kin = ArmKinematics(LINK1, LINK2)
    ctrl = ArmForceController(kin, (20.0, 10.0))
    q = (0.6, -1.4)
    f = np.array((3.0, -1.0))
    assert np.allclose(ctrl.torques(q, f), kin.jacobian(q).T @ f)
    big = ctrl.torques(q, 1000.0 * f)  # scaled down, direction kept
    assert abs(big[0]) <= 20.0 + 1e-12 and abs(big[1]) <= 10.0 + 1e-12
    assert max(abs(big[0]) / 20.0, abs(big[1]) / 10.0) == pytest.approx(1.0)
    back = np.linalg.solve(kin.jacobian(q).T, big)
    assert np.allclose(back / np.linalg.norm(back), f / np.linalg.norm(f))
    for bad in ((math.nan, 0.0), (math.inf, 1.0)):
        assert np.array_equal(ctrl.torques(q, bad), np.zeros(2))
        assert np.array_equal(ctrl.torques(bad, f), np.zeros(2))
    with pytest.raises(ConfigError):
        ctrl.torques(q, (1.0, 2.0, 3.0))
    for bad_limit in (0.0, (1.0, 2.0, 3.0), (5.0, math.nan)):
        with pytest.raises(ConfigError, match="torque_limit"):
            ArmForceController(kin, bad_limit)


def test_joint_torques_are_clipped_at_the_limits_and_nan_is_refused() -> None:
    w = build_curved_world(CurvedSurfaceParams(shoulder_torque_limit=15.0, elbow_torque_limit=5.0))
    assert np.array_equal(w.torque_limits, (15.0, 5.0))
    w.apply_joint_torques((100.0, -100.0))
    assert np.array_equal(w.data.ctrl, (15.0, -5.0))
    w.step()
    assert np.allclose(w.data.actuator_force, (15.0, -5.0))
    w.apply_joint_torques(np.array((math.nan, 2.0)))
    assert np.array_equal(w.data.ctrl, (0.0, 2.0))
    with pytest.raises(ConfigError):
        w.apply_joint_torques((1.0,))


# --- contact and compliance ------------------------------------------------------------------
@pytest.mark.parametrize("angle_deg", [30.0, 45.0, -45.0])
def test_under_3n_the_true_tip_is_over_10mm_from_the_nominal_one(angle_deg: float) -> None:
    w = build_curved_world()
    _press(w, angle_deg, 3.0)
    error = np.linalg.norm(w.tip_position()[:2] - w.kinematics.tip(w.joint_positions()))
    assert error > 0.010
    # the sensor reads the surface's push: out of the surface, about 3 N, equal to the contact's
    out = _outward(w, math.radians(angle_deg))
    f = w.tip_force_raw()
    assert f[2] == 0.0 and f[:2] @ out == pytest.approx(3.0, rel=0.2)
    assert np.allclose(f, w.contact_force(), atol=1e-3)
    assert np.linalg.norm(w.tip_velocity()) < 1e-3
    assert all({c.geom1, c.geom2} == {"tip", "surface"} for c in w.contacts())


def test_pressing_with_a_known_force_penetrates_less_than_2mm() -> None:
    params = CurvedSurfaceParams()
    w = build_curved_world(params)
    _press(w, 0.0, 10.0, steps=2000)
    force = float(np.linalg.norm(w.contact_force()))
    depth = TIP_RADIUS - w.surface_distance(w.tip_position())
    assert force == pytest.approx(10.0, rel=0.15)
    assert 0.0 < depth < 0.002
    assert force / depth == pytest.approx(params.contact_stiffness, rel=0.03)
    [contact] = w.contacts()
    assert contact.distance == pytest.approx(-depth, abs=1e-6)


def test_only_the_tip_touches_the_surface_over_the_arc() -> None:
    w = build_curved_world()
    surface = _geom(w, "surface")
    fromto = np.zeros(6)
    for angle in np.radians(np.arange(-60.0, 61.0, 10.0)):
        w.set_joint_positions(w.kinematics.inverse(w.arc_point(angle, TIP_RADIUS)))
        for name in ("upper_arm", "forearm", "stick"):
            assert mujoco.mj_geomDistance(w.model, w.data, _geom(w, name), surface, 0.5, fromto) > 1e-4
        mujoco.mj_collision(w.model, w.data)
        pairs = {(int(w.data.contact.geom1[i]), int(w.data.contact.geom2[i])) for i in range(w.data.ncon)}
        assert pairs <= {(surface, _geom(w, "tip")), (_geom(w, "tip"), surface)}


@pytest.mark.parametrize(
    ("kind", "values", "message"),
    [
        (CurvedSurfaceParams, {"surface_radius": 0.5}, "maximum 0.16"),
        (CurvedSurfaceParams, {"surface_radius": 0.16, "surface_x": 0.61}, r"0\.637 \.\. 0\.687 m"),
        (CurvedSurfaceParams, {"friction": -0.1}, "minimum 0"),
        (CurvedSurfaceParams, {"backlash": 0.1}, "maximum 0.05"),
        (CurvedSurfaceParams, {"elbow_stiffness": 0.0}, "minimum 1"),
        (CurvedSurfaceParams, {"timestep": 0.002}, "maximum 0.001"),
        (CurvedSurfaceParams, {"surface_x": 0.3}, "minimum 0.61"),
        (
            CurvedSurfaceParams,
            {"surface_radius": 0.03, "surface_x": 0.68, "surface_y": 0.23},
            r"0\.527 \.\. 0\.655 m",
        ),
        (CurvedSurfaceParams, {"surface_x": math.nan}, "finite"),
        (StereoParams, {"noise_std": -0.1}, "minimum 0"),
        (StereoParams, {"width": 4}, "minimum 8"),
        (StereoParams, {"dropout_start": 1.5, "dropout_full": 1.4}, "below dropout_full"),
    ],
)
def test_bad_params_raise_with_the_valid_range(kind: type, values: dict[str, float], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        kind(**values)


def test_a_contact_too_stiff_for_the_step_is_refused() -> None:
    # the declared range stops at what the tip's mass allows at a 1 ms step
    with pytest.raises(ConfigError, match=r"contact_stiffness=1e\+06 N/m is above its maximum 450000"):
        build_curved_world(CurvedSurfaceParams(contact_stiffness=1e6))
    build_curved_world(CurvedSurfaceParams(contact_stiffness=4.5e5, contact_damping=450.0))  # its edge runs


def test_two_identical_runs_are_identical() -> None:
    def run() -> tuple[np.ndarray, list[np.ndarray]]:
        w = build_curved_world()
        cam = StereoCamera(w, default_camera_model(), np.random.default_rng(7))
        ctrl = ArmForceController(w.kinematics, w.torque_limits)
        tips, images = [], []
        for k in range(400):
            w.apply_joint_torques(ctrl.torques(w.joint_positions(), (4.0, 1.0)))
            w.step()
            tips.append(w.tip_position())
            if k % 67 == 0:
                images.append(cam.capture())
        return np.array(tips), images

    (a, ia), (b, ib) = run(), run()
    assert np.array_equal(a, b)
    assert all(np.array_equal(x, y, equal_nan=True) for x, y in zip(ia, ib, strict=True))


# --- the stereo camera -----------------------------------------------------------------------
def test_default_camera_frames_the_near_side_at_about_08m() -> None:
    model = default_camera_model()
    assert (model.width, model.height) == (160, 120) and model.baseline == 0.09
    w = build_curved_world()
    near = np.append(w.arc_point(0.0), BASE[2])
    (u, v), depth = (x[0] for x in model.project(near))
    assert 0.75 < depth < 0.85 and 0 <= u < 160 and 0 <= v < 120
    assert 0.030 <= 40 * depth / model.fx <= 0.045 and 0.015 <= 20 * depth / model.fy <= 0.022
    # the tip at the start, and the arc from -40° to +50°, are in view
    points = [w.tip_position()] + [
        np.append(w.arc_point(math.radians(a)), BASE[2]) for a in range(-40, 51, 10)
    ]
    uv, z = model.project(np.array(points))
    assert (z > 0).all() and ((uv >= 0) & (uv < (160, 120))).all()


def test_disparity_is_fb_over_depth_within_noise() -> None:
    w = build_curved_world()
    exact = StereoCamera(
        w, default_camera_model(), np.random.default_rng(0), StereoParams(noise_std=0.0, subpixel=0.0)
    )
    d = exact.capture()
    ok = np.isfinite(d)
    assert ok.sum() > 10_000
    assert np.allclose(d[ok], FB / exact.true_depth()[ok], rtol=1e-12)
    noisy = StereoCamera(w, default_camera_model(), np.random.default_rng(1))
    d = noisy.capture()
    ok = np.isfinite(d)
    err = d[ok] - FB / noisy.true_depth()[ok]
    assert abs(err.mean()) < 0.01 and err.std() == pytest.approx(
        math.hypot(0.1, 0.0625 / math.sqrt(12)), rel=0.1
    )
    assert np.abs(err).max() < 6 * 0.1 + 0.0625
    assert np.allclose(d[ok] * 16, np.round(d[ok] * 16))  # 1/16 px steps


def test_image_shows_the_surface_and_the_arm_occludes_it() -> None:
    w = build_curved_world()
    cam = StereoCamera(w, default_camera_model(), np.random.default_rng(2), StereoParams(noise_std=0.0))
    w.set_joint_positions(w.kinematics.inverse(w.arc_point(0.0, TIP_RADIUS)))  # touching, in front
    d = cam.capture()
    geoms = cam.hit_geoms()
    surface = geoms == _geom(w, "surface")
    assert surface.sum() > 10_000 and np.isfinite(d[surface]).mean() > 0.9
    arm = np.isin(geoms, [_geom(w, n) for n in ARM_GEOMS])
    assert arm.sum() > 50
    front = cam.true_depth()
    w.set_joint_positions((-1.5, -0.3))  # the arm swung out of view
    d_behind = cam.capture()
    assert not np.isin(cam.hit_geoms(), [_geom(w, n) for n in ARM_GEOMS]).any()
    behind = cam.hit_geoms()[arm]
    assert (behind >= 0).all() and (behind == _geom(w, "surface")).sum() > 50
    assert (cam.true_depth()[arm] > front[arm]).all()  # the arm hid the surface (or table) behind it
    seen = arm & np.isfinite(d)
    assert seen.sum() > 0.8 * arm.sum()
    assert np.allclose(d[seen], FB / front[seen], atol=1 / 32)  # the arm's depth, to the 1/16 px step
    assert (d[seen] > np.nan_to_num(d_behind[seen], nan=0.0)).all()


def test_grazing_incidence_thins_the_data() -> None:
    w = build_curved_world()
    cam = StereoCamera(w, default_camera_model(), np.random.default_rng(3))
    valid = np.zeros((120, 160))
    for _ in range(5):
        valid += np.isfinite(cam.capture())
    surface = cam.hit_geoms() == _geom(w, "surface")
    inc = np.degrees(cam.incidence())
    fraction = [
        valid[surface & (inc >= lo) & (inc < hi)].mean() / 5 for lo, hi in ((0, 60), (65, 75), (78, 90))
    ]
    assert fraction[0] == 1.0
    assert 0.3 < fraction[1] < 0.7  # linear from 60° to 85°: 0.6 at 70°
    assert fraction[2] < 0.2
    assert (surface & (inc >= 78)).sum() > 100  # the grazing side is in view


def test_capture_is_never_infinite_and_nan_only_where_invalid() -> None:
    w = build_curved_world()
    cam = StereoCamera(w, default_camera_model(), np.random.default_rng(4))
    d = cam.capture()
    assert d.shape == (120, 160) and d.dtype == np.float64
    assert not np.isinf(d).any() and (d[np.isfinite(d)] > 0).all()
    assert np.isnan(d[cam.hit_geoms() < 0]).all()
    short = StereoCamera(w, default_camera_model(), np.random.default_rng(4), StereoParams(max_range=0.5))
    assert np.isnan(short.capture()).all() and (short.hit_geoms() < 0).all()


def test_capture_is_deterministic_for_a_seed() -> None:
    w = build_curved_world()
    a = StereoCamera(w, default_camera_model(), np.random.default_rng(5)).capture()
    b = StereoCamera(w, default_camera_model(), np.random.default_rng(5)).capture()
    c = StereoCamera(w, default_camera_model(), np.random.default_rng(6)).capture()
    assert np.array_equal(a, b, equal_nan=True) and not np.array_equal(a, c, equal_nan=True)
