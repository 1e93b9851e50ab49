"""Tests of the air-bearing pod test-bed (lagless.systems.space.world): the pod's inertia, its free
flight under the floor tilt and the disturbances, the robot's servo, the gripper's catch and
hits, the foam pad's push, and determinism by seed."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lagless.errors import ConfigError
from lagless.sensors import IdealEncoders
from lagless.systems.space.cad import CadMismatch, declared_shape, declared_world, robot_home
from lagless.systems.space.servo import PodServo
from lagless.systems.space.world import PAPER_TILT_ACCEL, PodWorld, PodWorldParams, build_pod_world

QUIET = {"tether_force_std": 0.0, "drag": 0.0, "angular_drag": 0.0}  # no unmodelled disturbances
FREE = {**QUIET, "tilt_accel_x": 0.0, "tilt_accel_y": 0.0}  # and a level floor


class _Robot:
    """The world with the robot's position servo, as the robot site runs them each tick: the
    servo (on its period) from the encoders, its force to the drives, then the physics.
    Made after the world's last reset."""

    def __init__(self, world: PodWorld) -> None:
        self.world = world
        self.encoders = IdealEncoders(world)
        self.servo = PodServo(world.params, world.home, world.drive_forces())
        self.tick = 0

    def step(self) -> None:
        position, velocity = self.encoders.read()
        self.servo.step(self.tick, position, velocity)
        self.world.apply_actuator_forces(self.servo.force)
        self.world.step()
        self.tick += 1


def _normal(world: PodWorld) -> np.ndarray:
    psi = world.params.effector_yaw
    return np.array((math.cos(psi), math.sin(psi)))


def _launch_at_effector(world: PodWorld, speed: float, gap: float = 0.03, yaw_error: float = 0.0) -> None:
    n = _normal(world)
    world.reset(world.facing_pose(gap, yaw_error=yaw_error), (-speed * n[0], -speed * n[1], 0.0))


def _relative_normal_velocity(world: PodWorld) -> float:
    """The pod's centre velocity relative to the effector along the effector's normal [m/s]
    (negative: approaching)."""
    v = world.pod_velocity()
    tv = world.tool_velocity()
    return float((v.vx - tv[0]) * _normal(world)[0] + (v.vy - tv[1]) * _normal(world)[1])


def _run_through_first_contact(world: PodWorld, limit: int = 2000) -> int:
    """Step until the first contact with the effector has begun and the surfaces have just
    parted (or ``limit`` steps); return the steps taken."""
    began = False
    robot = _Robot(world)
    for k in range(limit):
        robot.step()
        touching = bool(world.contacts())
        if began and not touching:
            return k
        began = began or touching
    return limit


# --- the pod ------------------------------------------------------------------------------


@pytest.mark.parametrize(("mass", "inertia"), [(1.3, 0.0026), (2.0, 0.004)])
def test_the_pods_mass_and_inertia_are_as_configured(mass: float, inertia: float) -> None:
    world = build_pod_world(PodWorldParams(pod_mass=mass, pod_inertia=inertia))
    m, d = world.model, world.data
    pod = m.body("pod").id
    assert m.body_subtreemass[pod] == pytest.approx(mass, rel=1e-12)
    assert m.body_inertia[pod, 2] == pytest.approx(inertia, rel=1e-12)
    np.testing.assert_allclose(m.body_ipos[pod], 0.0, atol=1e-15)  # centre of mass on the hinge
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    dofs = slice(int(m.jnt_dofadr[m.joint("pod_x").id]), int(m.jnt_dofadr[m.joint("pod_x").id]) + 3)
    np.testing.assert_allclose(full[dofs, dofs], np.diag((mass, mass, inertia)), atol=1e-15)


def test_the_paper_values_are_the_defaults() -> None:
    p = PodWorldParams()
    assert (p.pod_mass, p.pod_inertia) == (1.3, 0.0026)
    assert PAPER_TILT_ACCEL == pytest.approx((-0.035e-2, 0.06e-2))  # cm/s² of Sec. III-C.3, in m/s²
    assert (p.tilt_accel_x, p.tilt_accel_y) == PAPER_TILT_ACCEL
    assert (p.kp_x, p.ki_x, p.kd_x, p.kp_y, p.ki_y, p.kd_y) == (10.0, 0.0, 1.0, 40.0, 0.0, 2.0)
    assert (p.kp_z, p.ki_z, p.kd_z, p.force_limit) == (50.0, 10.0, 2.0, 8.5)


def test_a_released_pod_accelerates_with_the_floor_tilt() -> None:
    """From rest, x - x0 = a t² / 2 along both axes (0.35 and 0.6 mm/s² act for 3 s)."""
    world = build_pod_world(PodWorldParams(**QUIET))
    start = world.facing_pose(0.2)
    world.reset(start)
    t = 3.0
    for _ in range(round(t / world.timestep)):
        world.step()
    pose = world.pod_pose()
    for moved, a in ((pose.x - start.x, PAPER_TILT_ACCEL[0]), (pose.y - start.y, PAPER_TILT_ACCEL[1])):
        assert moved == pytest.approx(0.5 * a * t**2, rel=0.02)
    assert pose.yaw == pytest.approx(start.yaw, abs=1e-12)  # the tilt acts at the centre of mass
    fx, fy, wz = world.pod_wrench()
    assert (fx, fy, wz) == pytest.approx((1.3 * PAPER_TILT_ACCEL[0], 1.3 * PAPER_TILT_ACCEL[1], 0.0))


def test_a_launched_pod_flies_straight_and_turns_only_from_disturbances() -> None:
    """At 40 cm/s, away from the robot, for 1 s, on a level floor: without disturbances the
    pod keeps its speed, heading and yaw exactly; with the bearings' drag alone it slows as
    exp(-c t / m) and keeps its heading; with the tether noise too (the defaults) its path
    bends, by less than a degree, and it turns about its axis a little."""
    v0 = 0.4
    heading = math.radians(52.5)
    velocity = (v0 * math.cos(heading), v0 * math.sin(heading), 0.0)
    start = (0.0, 0.3, 0.2)
    level = {"tilt_accel_x": 0.0, "tilt_accel_y": 0.0}
    results = []
    for params in (
        PodWorldParams(**FREE),
        PodWorldParams(**level, tether_force_std=0.0, drag=0.05),
        PodWorldParams(**level),
    ):
        world = build_pod_world(params, np.random.default_rng(7))
        world.reset(start, velocity)
        for _ in range(1000):
            world.step()
        results.append((world.pod_pose(), world.pod_velocity()))
    (pose, vel), (pose_c, vel_c), (pose_d, vel_d) = results
    assert (vel.vx, vel.vy, vel.wz) == pytest.approx(velocity, abs=1e-12)
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((velocity[0], 0.3 + velocity[1], 0.2), abs=1e-9)
    assert math.hypot(vel_c.vx, vel_c.vy) == pytest.approx(v0 * math.exp(-0.05 / 1.3), rel=1e-4)
    assert math.atan2(vel_c.vy, vel_c.vx) == pytest.approx(heading, abs=1e-12)
    assert pose_c.yaw == pytest.approx(0.2, abs=1e-12)
    turn = math.atan2(vel_d.vy, vel_d.vx) - heading
    assert 1e-5 < abs(turn) < math.radians(1.0)
    # the tether, 1 cm behind the centre, turns the pod: at most ~4 std of its torque over 1 s
    assert 1e-6 < abs(pose_d.yaw - 0.2) < 4 * 0.005 * 0.01 * 1.0**2 / (2 * 0.0026)


def test_the_tether_force_is_band_limited_noise_of_the_std_set() -> None:
    """A first-order process: stationary std as set, correlation exp(-lag / time constant)."""
    std, tau = 0.02, 0.1
    world = build_pod_world(
        PodWorldParams(tether_force_std=std, tether_time_constant=tau, tilt_accel_x=0.0, tilt_accel_y=0.0),
        np.random.default_rng(3),
    )
    world.reset((0.0, 0.5, 0.0))
    forces = []
    for _ in range(30_000):  # 300 correlation times
        world.step()
        forces.append(world.pod_wrench()[:2])
    f = np.array(forces)
    assert f.std(axis=0) == pytest.approx((std, std), rel=0.12)
    lag = round(tau / world.timestep)
    x = f[:, 0] - f[:, 0].mean()
    assert float(x[:-lag] @ x[lag:]) / float(x @ x) == pytest.approx(math.exp(-1.0), abs=0.12)
    # band-limited: a step changes the force by sqrt(2 (1 - exp(-h / tau))) = 0.14 of its std
    step = math.sqrt(2.0 * (1.0 - math.exp(-world.timestep / tau)))
    assert np.diff(f, axis=0).std(axis=0) == pytest.approx((std * step, std * step), rel=0.03)


def test_the_fiducial_shows_the_pods_pose() -> None:
    world = build_pod_world()
    world.reset((0.1, 0.4, 3.5))
    fid = world.fiducial_pose()
    assert (fid.x, fid.y) == pytest.approx((0.1, 0.4), abs=1e-12)
    assert fid.yaw == pytest.approx(3.5 - 2.0 * math.pi, abs=1e-12)  # wrapped, as a tracker gives it
    assert world.pod_pose().yaw == pytest.approx(3.5)


# --- the robot ----------------------------------------------------------------------------


@pytest.mark.parametrize(("effector", "axis"), [("gripper", 0), ("gripper", 1), ("pad", 0)])
def test_the_servo_tracks_a_step_with_the_overshoot_of_its_gains(effector: str, axis: int) -> None:
    """A 5 cm step: a PD on mass m overshoots by exp(-π ζ / √(1 - ζ²)), ζ = kd / (2 √(kp m)).
    The paper's gains give the same ζ on x and y: 0.378 with the gripper (m = 0.175 kg, 28 %
    overshoot), 0.542 with the pad (m = 0.085 kg, 13 %); the 500 Hz servo adds a little."""
    world = build_pod_world(PodWorldParams(effector=effector))
    world.reset((0.0, 0.5, 0.0))  # the pod far away
    mass = float(world.model.body_subtreemass[world.model.body("carriage").id])
    kp, _, kd = world.params.gains
    zeta = kd[axis] / (2.0 * math.sqrt(kp[axis] * mass))
    expected = math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    step = np.zeros(3)
    step[axis] = 0.05
    robot = _Robot(world)
    robot.servo.set_target(world.home + step)
    trace = []
    for _ in range(4000):
        robot.step()
        trace.append(world.tool_position() - world.home)
        assert np.all(np.abs(world.drive_forces()) <= 8.5)
    x = np.array(trace)
    overshoot = x[:, axis].max() / 0.05 - 1.0
    assert expected - 0.01 < overshoot < expected + 0.04
    assert abs(x[-1, axis] - 0.05) < 2e-4  # settled
    others = [i for i in range(3) if i != axis]
    assert np.abs(x[:, others]).max() < 1e-6  # the other axes, z holding the weight, stay put


def test_the_servo_respects_the_force_limit_and_refuses_bad_targets() -> None:
    world = build_pod_world(PodWorldParams(kp_y=2000.0, kd_y=20.0))
    robot = _Robot(world)
    servo = robot.servo
    servo.set_target(world.home + np.array((0.0, 0.1, 0.0)))
    peak = 0.0
    for _ in range(200):
        robot.step()
        peak = max(peak, abs(float(world.drive_forces()[1])))
    assert peak == pytest.approx(8.5)
    target = servo.target
    servo.set_target((math.nan, 0.0, math.inf))  # a non-finite axis keeps its target
    assert servo.target == pytest.approx((target[0], 0.0, target[2]))
    with pytest.raises(ConfigError, match="3 numbers"):
        servo.set_target((0.0, 0.0))


def test_the_force_sensor_reads_the_effectors_weight_at_rest() -> None:
    world = build_pod_world(PodWorldParams(effector="gripper", gripper_mass=0.1))
    robot = _Robot(world)
    for _ in range(100):
        robot.step()
    force, _ = world.tool_wrench_raw()
    assert force == pytest.approx((0.0, 0.0, -0.1 * 9.81), abs=1e-9)
    assert world.contact_force() == pytest.approx((0.0, 0.0, 0.0))


# --- the gripper --------------------------------------------------------------------------


def test_the_gripper_catches_a_pod_arriving_face_on_slowly() -> None:
    """At 15 cm/s, face-on, from 3 cm: caught on the first contact (at t = 0.2 s), then the
    pod and the gripper move together."""
    world = build_pod_world(PodWorldParams(effector="gripper", **FREE))
    _launch_at_effector(world, 0.15)
    robot = _Robot(world)
    for _ in range(300):
        robot.step()
    assert world.caught and world.hit_count == 0
    assert world.catch_time == pytest.approx(0.2, abs=0.003)
    (impact,) = world.impacts
    assert impact.caught and impact.normal_speed == pytest.approx(0.15, rel=0.01)
    assert abs(impact.angle_error) < 1e-9

    def offset() -> np.ndarray:
        pose = world.pod_pose()
        return np.array((pose.x, pose.y, pose.yaw)) - (*world.tool_position()[:2], 0.0)

    before = offset()
    moved = world.tool_position()
    travel = 0.0
    for _ in range(1500):
        robot.step()
        travel = max(travel, float(np.linalg.norm(world.tool_position() - moved)))
        assert np.abs(offset() - before).max() < 1e-3
    assert travel > 0.01  # the pair swings on the servo's spring, together
    world.release()
    assert not world.caught


@pytest.mark.parametrize(
    ("offset", "caught"), [(0.0, True), (0.025, True), (-0.025, True), (0.04, False), (-0.06, False)]
)
def test_only_a_gripper_near_the_middle_of_the_face_catches(offset: float, caught: bool) -> None:
    """Face-on at 15 cm/s, the pod's centre ``offset`` along the face from the gripper's:
    within catch_offset (3 cm) a catch, beyond it a hit, the offset reported as set."""
    world = build_pod_world(PodWorldParams(effector="gripper", **FREE))
    n = _normal(world)
    world.reset(world.facing_pose(0.03, offset=offset), (-0.15 * n[0], -0.15 * n[1], 0.0))
    assert _run_through_first_contact(world, 400) < 400 or world.caught
    (impact,) = world.impacts[:1]
    assert impact.caught is caught and world.caught is caught
    assert impact.offset == pytest.approx(offset, abs=2e-4)


@pytest.mark.parametrize(
    ("speed", "yaw_error", "why"),
    [(1.0, 0.0, "too fast"), (0.15, math.radians(25.0), "turned"), (0.03, 0.0, "too slow")],
)
def test_the_gripper_does_not_catch_outside_its_envelope_the_pod_bounces(
    speed: float, yaw_error: float, why: str
) -> None:
    world = build_pod_world(PodWorldParams(effector="gripper", **FREE))
    _launch_at_effector(world, speed, yaw_error=yaw_error)
    assert _run_through_first_contact(world) < 2000, why
    assert not world.caught and world.hit_count == 1 and world.catch_time is None
    (impact,) = world.impacts
    assert not impact.caught
    assert impact.normal_speed == pytest.approx(speed, rel=0.02)
    assert impact.angle_error == pytest.approx(yaw_error, abs=1e-6)
    # the contact ended with the pod moving away from the gripper face: it bounced (a turned
    # pod that hits with its edge also spins off)
    assert _relative_normal_velocity(world) > 0.1 * speed


def test_a_catch_is_deterministic_by_seed() -> None:
    def run(seed: int) -> np.ndarray:
        world = build_pod_world(PodWorldParams(effector="gripper"), np.random.default_rng(seed))
        _launch_at_effector(world, 0.4, gap=0.05)
        robot = _Robot(world)
        rows = []
        for _ in range(600):
            robot.step()
            rows.append(
                (*world.pod_pose(), *world.pod_velocity(), *world.tool_position(), *world.drive_forces())
            )
        rows.append(
            (float(world.caught), world.catch_time or -1.0, world.hit_count, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        )
        return np.array(rows)

    a, b, c = run(11), run(11), run(12)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a[-1, 0] == 1.0  # caught, at 40 cm/s


# --- the pad ------------------------------------------------------------------------------


def test_the_pad_pushes_the_pod_momentum_comes_from_the_contact() -> None:
    """The robot sweeps its target 10 cm forward at 10 cm/s into a pod at rest 1 cm away: the
    pod leaves with the momentum of the contact's impulse; the foam is pressed by ~2 mm at
    most."""
    world = build_pod_world(PodWorldParams(effector="pad", **FREE))
    world.reset(world.facing_pose(0.01))
    robot = _Robot(world)
    n = np.array((*_normal(world), 0.0))
    impulse = np.zeros(3)
    deepest = 0.0
    for k in range(1500):
        s = min(k * world.timestep, 1.0) * 0.1
        robot.servo.set_target(world.home + s * n, (0.1 * n) if s < 0.1 else (0.0, 0.0, 0.0))
        robot.step()
        impulse -= world.contact_force() * world.timestep  # the force on the pod
        for c in world.contacts():
            deepest = min(deepest, c.distance)
    v = world.pod_velocity()
    momentum = 1.3 * np.array((v.vx, v.vy, 0.0))
    assert momentum @ n > 1.3 * 0.05  # pushed off at more than 5 cm/s
    np.testing.assert_allclose(momentum, impulse, atol=1e-9)
    assert world.hit_count >= 1 and not world.caught  # the pad never latches
    assert -0.004 < deepest < 0.0


@pytest.mark.parametrize(("effector", "stiffness"), [("pad", 2000.0), ("gripper", 5000.0), ("pad", 800.0)])
def test_a_face_on_contact_has_the_stiffness_configured(effector: str, stiffness: float) -> None:
    """The pod leant face-on on the effector by a 0.65 N tilt: force / penetration = k."""
    params = PodWorldParams(
        effector=effector,
        **QUIET,
        tilt_accel_x=0.0,
        tilt_accel_y=-0.5,
        **{f"{effector}_stiffness": stiffness},
    )
    world = build_pod_world(params)
    world.reset(world.facing_pose(0.0))
    robot = _Robot(world)
    for _ in range(10_000):
        robot.step()
    contacts = world.contacts()
    assert len(contacts) == 4  # the corners of the effector's face
    penetration = -float(np.mean([c.distance for c in contacts]))
    force = world.contact_force()
    assert force[1] == pytest.approx(-0.65, rel=1e-3)
    assert -force[1] / penetration == pytest.approx(stiffness, rel=0.01)
    # the sensor feels the contact and the effector's weight
    m_eff = params.pad_mass if effector == "pad" else params.gripper_mass
    assert world.tool_force_raw() == pytest.approx(force + np.array((0.0, 0.0, -m_eff * 9.81)), abs=1e-4)


# --- the scene and its parameters ---------------------------------------------------------


@pytest.mark.parametrize("effector", ["gripper", "pad"])
def test_each_colliding_geom_has_a_body_of_its_own(effector: str) -> None:
    m = build_pod_world(PodWorldParams(effector=effector)).model
    colliding = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    names = sorted(m.geom(g).name for g in colliding)
    assert names == sorted(["pod_hull", "gripper_plate" if effector == "gripper" else "pad"])
    for g in colliding:
        assert int(np.sum(m.geom_bodyid == m.geom_bodyid[g])) == 1
    assert (m.neq == 1) == (effector == "gripper")  # only the gripper has the latch


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ({"effector": "hook"}, "gripper, pad"),
        ({"catch_speed_min": 0.7}, "catch_speed_min"),
        ({"pod_mass": 0.0}, "pod_mass"),
        ({"control_period": 1.5}, "whole number"),
        ({"catch_face": "top"}, "any"),
    ],
)
def test_bad_parameters_are_refused(bad: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        PodWorldParams(**bad)  # type: ignore[arg-type]


def test_a_contact_too_stiff_for_the_step_and_a_bad_reset_are_refused() -> None:
    with pytest.raises(ConfigError, match="pad_stiffness"):
        build_pod_world(PodWorldParams(effector="pad", pad_stiffness=9e5))
    world = build_pod_world()
    with pytest.raises(ConfigError, match="pod_pose"):
        world.reset((0.0, 0.0))
    with pytest.raises(ConfigError, match="finite"):
        world.reset((0.0, 0.3, 0.0), (math.nan, 0.0, 0.0))


@pytest.mark.parametrize(("effector", "low", "high"), [("pad", 0.25, 0.45), ("gripper", 0.5, 0.68)])
def test_a_face_on_hit_bounces_with_the_documented_restitution(
    effector: str, low: float, high: float
) -> None:
    """The relative normal speed after / before a face-on hit: about 0.35 on the foam pad and
    0.6 on the gripper plate (which is kept from latching here by a narrow speed envelope)."""
    for speed in (0.3, 1.0):
        params = PodWorldParams(effector=effector, **FREE, catch_speed_min=5.0, catch_speed_max=6.0)
        world = build_pod_world(params)
        _launch_at_effector(world, speed, gap=0.002)
        _run_through_first_contact(world)
        assert low < _relative_normal_velocity(world) / speed < high


def test_a_designated_catching_face_is_the_only_one_that_catches() -> None:
    params = PodWorldParams(effector="gripper", **FREE, catch_face="+y")
    outcomes = []
    for turn in (0.0, math.pi / 2):  # the +y face, then the -x face, towards the gripper
        world = build_pod_world(params)
        _launch_at_effector(world, 0.15, yaw_error=turn)
        _run_through_first_contact(world, limit=400)
        outcomes.append((world.caught, world.impacts[0].angle_error))
    assert outcomes[0] == (True, pytest.approx(0.0, abs=1e-9))
    assert outcomes[1] == (False, pytest.approx(math.pi / 2, abs=1e-9))


@pytest.mark.parametrize("effector", ["gripper", "pad"])
@pytest.mark.parametrize("width", [0.11, 0.2])
def test_the_declared_cad_is_the_built_world_by_default(effector: str, width: float) -> None:
    """The operator's a priori description (systems.space.cad) and the simulated world agree
    when no mismatch is asked for: the local model's shapes and compliance are the world's."""
    from lagless.systems.space.cad import FACE_POINTS, declared_contact, declared_shape

    params = PodWorldParams(effector=effector, pod_width=width)
    world = build_pod_world(params)
    m = world.model
    shape = declared_shape(params)
    assert shape.pod_half == tuple(float(s) for s in m.geom("pod_hull").size)
    plate = "gripper_plate" if effector == "gripper" else "pad"
    assert shape.effector_half == tuple(float(s) for s in m.geom(plate).size)
    assert shape.height == float(m.body("pod").pos[2])
    law = declared_contact(params)
    stiffness = params.gripper_stiffness if effector == "gripper" else params.pad_stiffness
    assert law.stiffness * FACE_POINTS == pytest.approx(stiffness, rel=1e-12)
    assert np.array_equal(world.home, robot_home())  # the declared home is the built one


def test_a_cad_mismatch_changes_the_operator_sides_description_only() -> None:
    """The declared test-bed differs from the world by the mismatch's factors, and only where
    asked; with no mismatch it is the world's parameters exactly."""
    world = PodWorldParams()
    assert declared_world(world, CadMismatch()) == world
    declared = declared_world(world, CadMismatch(pod_mass=2.0, stiffness=0.5, pod_size=1.1))
    assert declared.pod_mass == 2.0 * world.pod_mass and declared.pod_inertia == world.pod_inertia
    assert declared.gripper_stiffness == 0.5 * world.gripper_stiffness
    assert declared.pod_width == pytest.approx(1.1 * world.pod_width)
    assert declared_shape(declared).pod_half[0] == pytest.approx(1.1 * world.pod_length / 2)
    assert (declared.force_limit, declared.kp_x) == (world.force_limit, world.kp_x)  # the robot's own
