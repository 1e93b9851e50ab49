"""Tests of lagless.world, lagless.sensors and lagless.control on the wall scene."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.control import CartesianController, CartesianGains
from lagless.errors import ConfigError
from lagless.sensors import Encoders, ForceSensor
from lagless.systems.direct.world import WallParams, build_wall_world
from lagless.world import CONTACT_IMPEDANCE, Contact, World, contact_solref

G = 9.81
PUSH_X = np.array((5.0, 0.0, 0.0))


def _face_x(world: World, params: WallParams) -> float:
    return float(world.home[0]) + params.wall_distance


def _penetration(world: World, params: WallParams) -> float:
    """How far the tool's surface is beyond the wall face, from geometry [m]."""
    return float(world.tool_position()[0]) + params.tool_radius - _face_x(world, params)


def _place(world: World, q: tuple[float, float, float]) -> None:
    world.data.qpos[:3] = q
    mujoco.mj_forward(world.model, world.data)


def _hold_and_push(
    world: World,
    ctrl: CartesianController,
    push: tuple[float, float, float],
    steps: int,
    target_y: float | None = None,
    vel_y: float = 0.0,
) -> None:
    """Hold y, z at home (or track target_y + vel_y t along y), damp x, add ``push`` [N]."""
    home = world.home
    y0 = home[1] if target_y is None else target_y
    t0 = world.time
    for _ in range(steps):
        pos = world.tool_position()
        vel = world.tool_velocity()
        ty = y0 + vel_y * (world.time - t0)
        u = ctrl.force((pos[0], ty, home[2]), (0.0, vel_y, 0.0), pos, vel)
        world.apply_actuator_forces(u + np.asarray(push))
        world.step()


# --- world accessors ----------------------------------------------------------------------


def test_accessors_have_the_right_shapes() -> None:
    w = build_wall_world()
    np.testing.assert_allclose(w.home, (0.0, 0.0, 0.3))
    assert w.timestep == 0.001 and w.time == 0.0
    for a in (w.tool_position(), w.tool_velocity(), w.joint_positions, w.joint_velocities):
        assert a.shape == (3,) and a.dtype == np.float64
    f, t = w.tool_wrench_raw()
    assert f.shape == t.shape == (3,)
    assert w.contact_force().shape == (3,)
    assert w.contacts() == []
    p, q = w.body_pose("tool")
    assert p.shape == (3,) and q.shape == (4,)
    np.testing.assert_allclose(q, (1, 0, 0, 0))
    w.step()
    assert w.time == pytest.approx(0.001)
    # accessors return copies: writing them does not touch the world
    w.tool_position()[:] = 5.0
    w.joint_positions[:] = 5.0
    assert np.all(w.tool_position() < 1.0)


def test_body_pose_of_an_unknown_name_lists_the_bodies() -> None:
    w = build_wall_world()
    with pytest.raises(ConfigError, match=r"'carriage'.*'tool'"):
        w.body_pose("nope")
    assert w.body_names == ["world", "carriage", "tool"]


def test_reset_holds_the_tool_at_rest() -> None:
    w = build_wall_world()
    for _ in range(50):
        w.apply_actuator_forces((3.0, -2.0, 0.0))
        w.step()
    w.reset()
    assert w.time == 0.0
    np.testing.assert_array_equal(w.tool_position(), w.home)
    for _ in range(100):
        w.step()  # the reset command holds the weight: nothing moves
    np.testing.assert_allclose(w.tool_position(), w.home, atol=1e-12)


# --- parameters ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad",
    [
        {"stiffness": 0.0},
        {"stiffness": math.nan},
        {"damping": -1.0},
        {"friction": -0.1},
        {"tool_radius": 0.0},
        {"tool_mass": 0.0},
        {"force_limit": 0.0},
        {"wall_distance": 0.005},  # inside the tool at home
        {"wall_distance": 0.5},  # out of reach
        {"timestep": 0.002},
    ],
)
def test_wall_params_refuse_bad_values(bad: dict[str, float]) -> None:
    with pytest.raises(ConfigError, match="must"):
        WallParams(**bad)


def test_too_stiff_a_wall_for_the_step_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"stiffness \[N/m\] must be in"):
        build_wall_world(WallParams(stiffness=9e5, tool_mass=0.1))


def test_contact_solref_inverts_mujocos_soft_contact() -> None:
    solref, solimp = contact_solref(3000.0, 5.0, 0.5, 0.2)
    assert solref == pytest.approx((-3000.0 * 0.8 / 0.5, -5.0 * 0.8 / 0.5))
    assert solimp[:2] == (0.2, 0.2)
    with pytest.raises(ConfigError, match="impedance"):
        contact_solref(3000.0, 5.0, 0.5, 1.0)
    with pytest.raises(ConfigError, match="effective_mass"):
        contact_solref(3000.0, 5.0, 0.0, 0.5)


def test_effective_mass_is_the_normal_rows_mass() -> None:
    """The mass used for the conversion is what MuJoCo's normal contact row sees."""
    params = WallParams(tool_mass=0.7)
    w = build_wall_world(params)
    m, d = w.model, w.data
    armature = float(m.dof_armature[0])
    tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "tool")
    assert 1.0 / m.body_invweight0[tool, 0] == pytest.approx(params.tool_mass + armature)
    minv_x = np.zeros(3)
    mujoco.mj_solveM(m, d, minv_x.reshape(1, 3), np.array([[1.0, 0.0, 0.0]]))
    assert 1.0 / minv_x[0] == pytest.approx(params.tool_mass + armature)  # J M^-1 J^T, normal x
    wall = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wall")
    solref, _ = contact_solref(
        params.stiffness, params.damping, params.tool_mass + armature, CONTACT_IMPEDANCE
    )
    np.testing.assert_allclose(m.geom_solref[wall], solref)
    assert m.geom_priority[wall] > m.geom_priority[mujoco.mj_name2id(m, 5, "tool")]


# --- wall stiffness -----------------------------------------------------------------------


@pytest.mark.parametrize("stiffness", [1000.0, 5000.0])
def test_wall_stiffness_matches_the_parameter(stiffness: float) -> None:
    params = WallParams(stiffness=stiffness)
    w = build_wall_world(params)
    sensor = ForceSensor(w.tool_force_raw, 0.0, np.random.default_rng(0))
    sensor.tare()
    ctrl = CartesianController(CartesianGains(mass=params.tool_mass))
    _place(w, (params.wall_distance - params.tool_radius - 0.001, 0.0, 0.0))
    for push in (2.0, 5.0, 10.0):
        _hold_and_push(w, ctrl, (push, 0.0, 0.0), 1500)
        f = sensor.read()
        pen = _penetration(w, params)
        assert pen > 0.0
        assert f[0] == pytest.approx(-push, rel=1e-3)  # the wall holds the push
        k_eff = -f[0] / pen
        assert abs(k_eff / stiffness - 1.0) < 0.10, (push, k_eff)
        (c,) = w.contacts()
        assert c.distance == pytest.approx(-pen, rel=1e-3)


def test_force_sign_contact_force_and_contacts_agree() -> None:
    params = WallParams()
    w = build_wall_world(params)
    sensor = ForceSensor(w.tool_force_raw, 0.0, np.random.default_rng(0))
    sensor.tare()
    ctrl = CartesianController(CartesianGains())
    _place(w, (params.wall_distance - params.tool_radius, 0.0, 0.0))
    _hold_and_push(w, ctrl, (5.0, 0.0, 0.0), 1000)
    f = sensor.read()
    assert f[0] < -4.9 and abs(f[1]) < 1e-6 and abs(f[2]) < 1e-6  # force on the tool, -x
    np.testing.assert_allclose(w.contact_force(), f, atol=1e-6)
    (c,) = w.contacts()
    assert isinstance(c, Contact) and {c.geom1, c.geom2} == {"tool", "wall"}
    np.testing.assert_allclose(np.abs(c.normal), (1, 0, 0), atol=1e-9)
    on_tool = -c.force if c.geom1 == "tool" else c.force
    np.testing.assert_allclose(on_tool, f, atol=1e-6)
    assert c.force @ c.normal > 0  # contacts push geom2 along the normal
    assert c.position[0] == pytest.approx(_face_x(w, params), abs=1e-3)


# --- force sensor -------------------------------------------------------------------------


def test_tare_removes_the_weight() -> None:
    params = WallParams(tool_mass=0.8)
    w = build_wall_world(params)
    sensor = ForceSensor(w.tool_force_raw, 0.0, np.random.default_rng(0), bias=(0.1, -0.2, 0.3))
    np.testing.assert_allclose(sensor.read(), (0.1, -0.2, 0.3 - 0.8 * G), atol=1e-9)
    sensor.tare()
    np.testing.assert_allclose(sensor.read(), 0.0, atol=1e-12)
    ctrl = CartesianController(CartesianGains(mass=0.8))
    _hold_and_push(w, ctrl, (0.0, 0.0, 0.0), 200)
    np.testing.assert_allclose(sensor.read(), 0.0, atol=1e-9)
    np.testing.assert_allclose(sensor.tare_offset, (0.1, -0.2, 0.3 - 0.8 * G), atol=1e-9)
    with pytest.raises(ConfigError, match="samples"):
        sensor.tare(0)


def test_noise_has_the_configured_std_and_is_seeded() -> None:
    w = build_wall_world()
    sensors = [ForceSensor(w.tool_force_raw, 0.5, np.random.default_rng(42)) for _ in range(2)]
    a = np.array([sensors[0].read() for _ in range(20_000)])
    b = np.array([sensors[1].read() for _ in range(20_000)])
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a.std(axis=0), 0.5, rtol=0.03)
    np.testing.assert_allclose(a.mean(axis=0), (0.0, 0.0, -0.5 * G), atol=0.02)
    sensors[0].tare(samples=10_000)
    assert np.all(np.abs(sensors[0].tare_offset - (0.0, 0.0, -0.5 * G)) < 0.03)
    with pytest.raises(ConfigError, match="noise_std"):
        ForceSensor(w.tool_force_raw, -1.0, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="bias"):
        ForceSensor(w.tool_force_raw, 0.0, np.random.default_rng(0), bias=(1.0, 2.0))


# --- actuators and controller -------------------------------------------------------------


def test_actuator_forces_are_clipped_at_the_force_limit() -> None:
    w = build_wall_world(WallParams(force_limit=5.0))
    w.apply_actuator_forces((100.0, -100.0, 3.0))
    w.step()
    np.testing.assert_allclose(w.data.actuator_force, (5.0, -5.0, 3.0))
    w.apply_actuator_forces((math.nan, math.inf, 1.0))  # invalid axes are sent as 0
    w.step()
    np.testing.assert_allclose(w.data.actuator_force, (0.0, 0.0, 1.0))
    with pytest.raises(ConfigError, match="3 numbers"):
        w.apply_actuator_forces((1.0, 2.0))


def test_controller_is_a_clipped_pd_with_gravity_compensation() -> None:
    ctrl = CartesianController(CartesianGains(stiffness=100.0, damping=10.0, mass=1.0))
    f = ctrl.force((0.01, 0.0, 0.0), (0.0, 0.1, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.2))
    np.testing.assert_allclose(f, (1.0, 1.0, -2.0 + G))
    f = ctrl.force((1.0, -1.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    np.testing.assert_allclose(f, (20.0, -20.0, G))
    f = ctrl.force((math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    np.testing.assert_array_equal(f, (0.0, 0.0, G))
    with pytest.raises(ConfigError, match="must be in"):
        CartesianGains(force_limit=0.0)


_any_float = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(_any_float, min_size=12, max_size=12),
    st.floats(0.0, 1e6),
    st.floats(0.0, 1e4),
    st.floats(0.1, 100.0),
)
def test_controller_output_is_bounded_and_never_nan(
    xs: list[float], k: float, b: float, limit: float
) -> None:
    ctrl = CartesianController(CartesianGains(stiffness=k, damping=b, force_limit=limit))
    f = ctrl.force(xs[0:3], xs[3:6], np.array(xs[6:9]), np.array(xs[9:12]))
    assert f.shape == (3,) and np.all(np.isfinite(f)) and np.all(np.abs(f) <= limit)
    if not all(math.isfinite(x) for x in xs):
        np.testing.assert_array_equal(f, (0.0, 0.0, min(0.5 * G, limit)))


# --- friction -----------------------------------------------------------------------------


def test_sliding_friction_is_mu_times_normal_and_sticking_holds() -> None:
    params = WallParams(friction=0.3)
    w = build_wall_world(params)
    sensor = ForceSensor(w.tool_force_raw, 0.0, np.random.default_rng(0))
    sensor.tare()
    ctrl = CartesianController(CartesianGains())
    _place(w, (params.wall_distance - params.tool_radius, -0.05, 0.0))
    # press with 5 N and slide along +y at 5 cm/s
    _hold_and_push(w, ctrl, (5.0, 0.0, 0.0), 300, target_y=-0.05)
    ratios = []
    for i in range(600):
        pos, vel = w.tool_position(), w.tool_velocity()
        target = (pos[0], -0.05 + 0.05 * i * w.timestep, w.home[2])
        w.apply_actuator_forces(ctrl.force(target, (0.0, 0.05, 0.0), pos, vel) + PUSH_X)
        w.step()
        if i >= 200 and i % 20 == 0:
            f = sensor.read()
            assert w.tool_velocity()[1] > 0.04  # sliding
            ratios.append(math.hypot(f[1], f[2]) / -f[0])
    assert abs(np.mean(ratios) / params.friction - 1.0) < 0.2
    # the torque about the tool centre is that of the friction force at the contact point
    _, torque = w.tool_wrench_raw()
    (c,) = w.contacts()
    lever = c.position - w.tool_position()
    np.testing.assert_allclose(torque, np.cross(lever, w.contact_force()), rtol=0.05, atol=1e-4)
    # sideways force below the friction limit: the tool sticks
    _hold_and_push(w, ctrl, (5.0, 0.0, 0.0), 200)
    y0 = w.tool_position()[1]
    w_ctrl = CartesianController(CartesianGains(stiffness=0.0, damping=0.0))
    _hold_and_push(w, w_ctrl, (5.0, 1.0, 0.0), 1000)  # 1 N < 0.3 * 5 N
    assert abs(w.tool_position()[1] - y0) < 1e-4


# --- encoders -----------------------------------------------------------------------------


def test_encoders_quantise_position_and_difference_it() -> None:
    w = build_wall_world()
    enc = Encoders(w, resolution=1e-4)
    _place(w, (0.012345, -0.00004, 0.0))
    p, v = enc.read()
    np.testing.assert_allclose(p, w.home + np.array((0.0123, 0.0, 0.0)), atol=1e-12)
    np.testing.assert_array_equal(v, 0.0)
    np.testing.assert_array_equal(enc.counts(), (123.0, -0.0, 0.0))
    for _ in range(100):
        w.apply_actuator_forces((2.0, 0.0, 0.5 * G))
        w.step()
    q_before = w.joint_positions - w.timestep * w.joint_velocities
    p, v = enc.read()
    expected = (np.rint(w.joint_positions / 1e-4) - np.rint(q_before / 1e-4)) * 1e-4 / 1e-3
    np.testing.assert_allclose(v, expected, atol=1e-12)
    assert abs(v[0] - w.tool_velocity()[0]) <= 0.1 + 1e-9  # within a count per step
    assert np.all(np.abs(np.rint((p - w.home) / 1e-4) * 1e-4 - (p - w.home)) < 1e-12)
    with pytest.raises(ConfigError, match="resolution"):
        Encoders(w, resolution=0.0)


# --- determinism --------------------------------------------------------------------------


def _trajectory(seed: int) -> np.ndarray:
    w = build_wall_world()
    sensor = ForceSensor(w.tool_force_raw, 0.05, np.random.default_rng(seed))
    enc = Encoders(w)
    ctrl = CartesianController(CartesianGains())
    rng = np.random.default_rng(seed)
    sensor.tare()
    rows = []
    for i in range(1500):
        target = w.home + np.array((0.06 * min(1.0, i / 500), 0.02 * math.sin(i / 100), 0.0))
        p, v = enc.read()
        w.apply_actuator_forces(ctrl.force(target, (0, 0, 0), p, v) + rng.normal(0, 0.1, 3))
        w.step()
        rows.append(np.concatenate([w.data.qpos, w.data.qvel, sensor.read()]))
    return np.array(rows)


def test_two_identical_runs_are_bit_identical() -> None:
    a, b = _trajectory(7), _trajectory(7)
    assert np.array_equal(a, b)
    assert np.max(a[:, 0]) > 0.04  # it did reach the wall


def test_contact_force_fast_path_equals_the_per_contact_sum() -> None:
    world = build_wall_world(WallParams(stiffness=2000.0, friction=0.4))
    ctrl = CartesianController(CartesianGains())
    target = world.home + np.array([0.08, 0.0, 0.0])
    checked = 0
    for k in range(1500):
        if k > 700:
            target = target + np.array([0.0, 2e-5, 0.0])  # slide while pressing
        world.apply_actuator_forces(
            ctrl.force(target, np.zeros(3), world.tool_position(), world.tool_velocity())
        )
        world.step()
        if world.data.ncon:
            np.testing.assert_allclose(
                world.contact_force(), world.contact_force_by_contact(), rtol=1e-9, atol=1e-9
            )
            checked += 1
    assert checked > 500
