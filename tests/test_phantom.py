"""The PHANToM Premium 1.5 virtual robot: kinematics, dynamics, joint PID, Cartesian tracking."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.errors import ConfigError
from lagless.systems.space.phantom.robot import (
    PhantomDynamics,
    PhantomJointPID,
    PhantomKinematics,
    PhantomParams,
    PhantomPIDGains,
    VirtualRobot,
)

P = PhantomParams()
KIN = PhantomKinematics.from_params(P)
FREE = dict(gravity=0.0, coulomb1=0.0, coulomb2=0.0, coulomb3=0.0, viscous=0.0)
WIDE = dict(q1_limit=3.1, q2_min=-3.1, q2_max=3.1, q3_min=-3.1, q3_max=4.0, q23_min=-1.5, q23_max=1.5)
LOW, HIGH = P.joint_ranges()

raw_q = st.tuples(*(st.floats(float(lo), float(hi)) for lo, hi in zip(LOW, HIGH, strict=True)))
workspace_q = raw_q.map(P.clamp).filter(lambda q: P.l1 * math.cos(q[1]) + P.l2 * math.sin(q[2]) > 0.02)
rates = st.tuples(*(st.floats(-3.0, 3.0) for _ in range(3))).map(np.array)


@given(workspace_q)
def test_inverse_kinematics_undoes_forward_kinematics_over_the_workspace(q):
    np.testing.assert_allclose(KIN.inverse(KIN.position(q)), q, atol=1e-9)


@given(st.floats(0.0, 1.0), st.floats(-math.pi, math.pi), st.floats(-1.4, 1.4))
def test_forward_kinematics_undoes_inverse_kinematics_within_reach(s, yaw, pitch):
    near, far = KIN.reach
    dist = near + s * (far - near)
    point = dist * np.array(
        (math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch))
    )
    np.testing.assert_allclose(KIN.position(KIN.inverse(point)), point, atol=1e-9)


def test_home_pose_and_reach():
    np.testing.assert_allclose(
        KIN.position((0, 0, 0)), (P.l1, 0.0, -P.l2), atol=1e-15
    )  # upper arm out, forearm down
    base = PhantomKinematics(base=(1.0, 2.0, 3.0))
    np.testing.assert_allclose(base.position((0, 0, 0)), (1.0 + P.l1, 2.0, 3.0 - P.l2), atol=1e-15)
    with pytest.raises(ConfigError, match="out of the arm's reach"):
        KIN.inverse((1.0, 0.0, 0.0))
    clamped = KIN.inverse((1.0, 0.0, 0.0), clamp=True)  # moved radially onto the far bound
    np.testing.assert_allclose(KIN.position(clamped), (KIN.reach[1], 0.0, 0.0), atol=1e-9)


@given(workspace_q)
def test_jacobian_matches_finite_differences(q):
    h = 1e-6
    numeric = np.column_stack(
        [(KIN.position(q + h * e) - KIN.position(q - h * e)) / (2 * h) for e in np.eye(3)]
    )
    np.testing.assert_allclose(KIN.jacobian(q), numeric, atol=1e-8)


@given(workspace_q, rates)
def test_velocity_is_the_jacobian_times_the_rates(q, qdot):
    np.testing.assert_allclose(KIN.velocity(q, qdot), KIN.jacobian(q) @ qdot, rtol=1e-12, atol=1e-15)


wide_q = st.tuples(*(st.floats(-4.0, 4.0) for _ in range(3))).map(np.array)


@given(wide_q, rates)
def test_hard_stops_are_the_clamp_and_stop_only_what_they_clamp(q, qdot):
    d = PhantomDynamics(P)
    d.q, d.qdot = q.copy(), qdot.copy()
    d._hard_stops()
    np.testing.assert_array_equal(d.q, P.clamp(q))
    moved = P.clamp(q) - q
    np.testing.assert_array_equal(d.qdot[moved == 0], qdot[moved == 0])


@given(workspace_q, st.floats(0.0, 0.3))
def test_mass_matrix_is_symmetric_positive_definite_over_the_workspace(q, tip_mass):
    m = PhantomDynamics(dataclasses.replace(P, tip_mass=tip_mass)).mass_matrix(q)
    np.testing.assert_array_equal(m, m.T)
    assert np.linalg.eigvalsh(m).min() > 1e-5  # the smallest is ~9e-4 kg·m² (M33)


def _bodies_energy(p, q, qdot):
    """Kinetic and potential energy of the five bodies from their geometry: an oracle for the
    closed-form M and G (centres of mass: a at the elbow + l2/2 along the forearm, c at l3 along
    the forearm direction + l1/2 along the upper arm, be at l5 along the upper arm, df at -l6
    along the forearm direction; be and df turn about the shoulder, on the yaw axis)."""

    def points(q):
        q1, q2, q3 = q
        u2, u3 = np.array((math.cos(q2), math.sin(q2))), np.array((math.sin(q3), -math.cos(q3)))
        planar = {
            "a": p.l1 * u2 + p.l2 / 2 * u3,
            "c": p.l3 * u3 + p.l1 / 2 * u2,
            "tip": p.l1 * u2 + p.l2 * u3,
        }
        planar |= {"be": p.l5 * u2, "df": -p.l6 * u3}
        return {k: np.array((v[0] * math.cos(q1), v[0] * math.sin(q1), v[1])) for k, v in planar.items()}

    h = 1e-6
    moved = points(np.asarray(q) + h * np.asarray(qdot))
    back = points(np.asarray(q) - h * np.asarray(qdot))
    speed2 = {k: float(np.sum(((moved[k] - back[k]) / (2 * h)) ** 2)) for k in moved}
    masses = {"a": p.m_a, "c": p.m_c, "tip": p.tip_mass}
    kinetic = sum(0.5 * m * speed2[k] for k, m in masses.items())
    _, q2, q3 = q
    w1, w2, w3 = qdot
    for ixx, iyy, izz, angle, rate in (
        (p.i_a_xx, p.i_a_yy, p.i_a_zz, q3, w3),
        (p.i_df_xx, p.i_df_yy, p.i_df_zz, q3, w3),
        (p.i_c_xx, p.i_c_yy, p.i_c_zz, q2, w2),
        (p.i_be_xx, p.i_be_yy, p.i_be_zz, q2, w2),
    ):
        kinetic += 0.5 * (ixx * rate**2 + w1**2 * (iyy * math.cos(angle) ** 2 + izz * math.sin(angle) ** 2))
    kinetic += 0.5 * p.i_base_yy * w1**2
    kinetic += 0.5 * sum(p.rotor(j + 1) * qdot[j] ** 2 for j in range(3))
    heights = {k: v[2] for k, v in points(q).items()}
    weights = masses | {"be": p.m_be, "df": p.m_df}
    return kinetic, p.gravity * sum(m * heights[k] for k, m in weights.items())


@given(workspace_q, rates)
def test_mass_matrix_and_gravity_match_the_bodies_geometry(q, qdot):
    p = dataclasses.replace(P, tip_mass=0.1)
    d = PhantomDynamics(p)
    kinetic, _ = _bodies_energy(p, q, qdot)
    assert 0.5 * qdot @ d.mass_matrix(q) @ qdot == pytest.approx(kinetic, rel=1e-6, abs=1e-12)
    h = 1e-6
    numeric = [
        (_bodies_energy(p, q + h * e, qdot)[1] - _bodies_energy(p, q - h * e, qdot)[1]) / (2 * h)
        for e in np.eye(3)
    ]
    np.testing.assert_allclose(d.gravity(q), numeric, atol=1e-8)


@given(workspace_q, rates)
def test_coriolis_torques_do_no_work_beyond_the_change_of_inertia(q, qdot):
    # q̇ᵀ C q̇ = ½ q̇ᵀ Ṁ q̇ (Ṁ - 2C skew): the property that makes the free arm keep its energy
    d = PhantomDynamics()
    h = 1e-6
    mdot = (d.mass_matrix(q + h * qdot) - d.mass_matrix(q - h * qdot)) / (2 * h)
    assert qdot @ d.bias(q, qdot) == pytest.approx(0.5 * qdot @ mdot @ qdot, rel=1e-6, abs=1e-10)


def _run_free(params, q0, qdot0, ticks):
    d = PhantomDynamics(params, q0)
    d.qdot = np.array(qdot0, dtype=float)
    energies = []
    for _ in range(ticks):
        d.step_inplace(0.001, np.zeros(3))
        low, high = params.joint_ranges()
        assert (d.q > low).all() and (d.q < high).all() and params.q23_min < d.q[1] - d.q[2] < params.q23_max
        energies.append(sum(d.energy(d.q, d.qdot)))
    return np.array(energies)


def test_kinetic_energy_is_conserved_without_gravity_damping_or_control():
    params = dataclasses.replace(P, **FREE, **WIDE)
    energies = _run_free(params, (0.1, 0.3, 0.6), (2.0, -0.5, 0.5), 200)
    # measured: relative spread 3e-14 over 0.2 s (RK4, 1 ms)
    assert np.ptp(energies) / energies[0] < 1e-9


def test_total_energy_is_conserved_with_gravity_and_dissipated_by_friction():
    params = dataclasses.replace(P, **WIDE)
    conservative = dataclasses.replace(params, coulomb1=0.0, coulomb2=0.0, coulomb3=0.0)
    energies = _run_free(conservative, (0.1, 0.3, 0.6), (1.0, -0.3, 0.2), 100)
    assert np.ptp(energies) < 1e-9
    lossy = dataclasses.replace(params, viscous=0.002)
    energies = _run_free(lossy, (0.1, 0.3, 0.6), (1.0, -0.3, 0.2), 100)
    assert (np.diff(energies) < 1e-12).all() and energies[-1] < energies[0]


def test_hard_stops_hold_the_arm_in_its_limits():
    d = PhantomDynamics(P, (0.0, 0.3, 0.6))
    for tau in ((5.0, 5.0, -5.0), (-5.0, -5.0, 5.0), (5.0, -5.0, -5.0)):
        for _ in range(2000):
            d.step_inplace(0.001, tau)
            assert np.isfinite(d.q).all() and np.isfinite(d.qdot).all()
            np.testing.assert_allclose(P.clamp(d.q), d.q, atol=1e-12)
        assert abs(d.qdot[0]) < 1e-9  # pressed into the yaw stop, at rest there


def test_bad_torques_and_time_steps():
    d = PhantomDynamics(P, (0.0, 0.3, 0.6))
    d.step_inplace(0.001, (np.nan, 0.0, np.inf))  # taken as zero torque
    assert np.isfinite(d.q).all() and np.isfinite(d.qdot).all()
    with pytest.raises(ConfigError, match="dt"):
        d.step_inplace(0.0, np.zeros(3))
    with pytest.raises(ConfigError, match="3 numbers"):
        d.step_inplace(0.001, (1.0, 2.0))


def _step(gains, step, seconds):
    """The end-effector path after a step of the command from rest; and the position the PID
    drives the arm to (the forward kinematics of its reference)."""
    robot = VirtualRobot(gains=gains, q0=(0.0, 0.3, 0.6))
    start = robot.position
    robot.set_target(robot.target + np.asarray(step))
    final = robot.kinematics.position(robot.pid.reference(robot.q_target))
    path = []
    for _ in range(int(seconds * 1000)):
        robot.step_inplace()
        path.append(robot.position)
    path = np.array(path)
    along = (path - start) @ (final - start) / np.sum((final - start) ** 2)  # 1 at the final value
    return path, along, np.linalg.norm(path - final, axis=1), final


def test_the_virtual_robot_tracks_a_step_within_the_expected_overshoot():
    # Paper gains, offset and joint-3 gain; 2 cm command steps from rest at q = (0, 0.3, 0.6),
    # measured against the final value the PID drives to. Measured: forward (x, joints 2 and 3):
    # overshoot 16.8 %, peak at 0.18 s, 90 % at 0.10 s, error <= 3.6 mm after 0.6 s (friction
    # and the weak joint-3 integral still leave 2.5 mm at 3 s); lateral (y, joint 1): no
    # overshoot (98 % at most), error <= 0.77 mm after 0.8 s; vertical (z): overshoot 1.6 %,
    # error <= 0.58 mm after 0.5 s. Bounds: these with a margin.
    gains = PhantomPIDGains()
    _, along, error, _ = _step(gains, (0.02, 0.0, 0.0), 3.0)
    assert 0.08 < along.max() - 1 < 0.30
    assert 0.10 < np.argmax(along) / 1000 < 0.35
    assert np.argmax(along >= 0.9) / 1000 < 0.2
    assert error[600:].max() < 0.005
    _, along, error, _ = _step(gains, (0.0, 0.02, 0.0), 2.0)
    assert along.max() - 1 < 0.05
    assert error[800:].max() < 0.001
    _, along, error, _ = _step(gains, (0.0, 0.0, 0.02), 2.0)
    assert along.max() - 1 < 0.10
    assert error[500:].max() < 0.002


def test_the_joint3_gain_sets_where_the_robot_settles():
    # With the paper's 0.83 on q3's desired angle, the arm rests at the forward kinematics of
    # the scaled reference, 2.1 cm from the command at this pose (measured); with gain 1 and no
    # offset, at the command (measured 0.27 mm off 2 s after this lateral step).
    robot = VirtualRobot(q0=(0.0, 0.3, 0.6))
    assert np.linalg.norm(robot.target - robot.position) > 0.015
    _, _, error, final = _step(PhantomPIDGains(joint2_offset=0.0, joint3_gain=1.0), (0.0, 0.02, 0.0), 2.0)
    assert error[-1] < 0.001
    np.testing.assert_allclose(final, KIN.position((0.0, 0.3, 0.6)) + np.array((0.0, 0.02, 0.0)), atol=1e-3)


@given(workspace_q, st.tuples(*(st.floats(-20.0, 20.0) for _ in range(3))).map(np.array))
def test_contact_forces_act_as_the_transposed_jacobian(q, force):
    robot = VirtualRobot(q0=q)
    robot.apply_contact_force(force)
    tau = robot.contact_torques
    np.testing.assert_allclose(tau, KIN.jacobian(robot.dynamics.q).T @ force, atol=1e-12)
    # virtual work: τ · δq = F · δp for a small joint motion
    dq = np.array((1e-7, -2e-7, 1.5e-7))
    dp = KIN.position(robot.dynamics.q + dq) - KIN.position(robot.dynamics.q)
    assert tau @ dq == pytest.approx(force @ dp, rel=1e-4, abs=1e-12)


def test_a_contact_force_pushes_the_robot_its_way():
    robot = VirtualRobot(q0=(0.0, 0.3, 0.6))
    start = robot.position
    force = np.array((-1.0, 0.5, 0.0))  # [N] on the end effector
    robot.apply_contact_force(force)
    for _ in range(300):
        robot.step_inplace()
    assert (robot.position - start) @ force > 0.002  # yields some mm against the weak PID
    robot.apply_contact_force((np.nan, 0.0, 0.0))  # a bad force is no force
    np.testing.assert_array_equal(robot.contact_torques, np.zeros(3))


def test_a_nan_target_holds_the_last_one():
    robot = VirtualRobot(q0=(0.0, 0.3, 0.6))
    held = robot.q_target.copy()
    assert robot.set_target((np.nan, 0.1, 0.0)) is False
    assert robot.set_target((np.inf, 0.1, 0.0)) is False
    np.testing.assert_array_equal(robot.q_target, held)
    assert robot.rejected_targets == 2
    start = robot.position
    for _ in range(1000):
        robot.step_inplace()
    assert np.isfinite(robot.position).all() and np.isfinite(robot.velocity).all()
    assert np.linalg.norm(robot.position - start) < 1e-4  # it stays where it was
    with pytest.raises(ConfigError, match="3 numbers"):
        robot.set_target((0.1, 0.2))


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(*(st.floats(allow_nan=True, allow_infinity=True) for _ in range(3))), min_size=1))
def test_any_command_sequence_keeps_the_robot_finite_and_in_its_limits(targets):
    robot = VirtualRobot(q0=(0.0, 0.3, 0.6))
    for target in targets[:10]:
        robot.set_target(target)
        robot.apply_contact_force(target)
        for _ in range(20):
            robot.step_inplace()
    q = robot.dynamics.q
    assert np.isfinite(q).all() and np.isfinite(robot.dynamics.qdot).all()
    np.testing.assert_allclose(P.clamp(q), q, atol=1e-12)


def test_the_pid_has_the_papers_gains_offset_and_joint3_gain():
    pid = PhantomJointPID()
    tau = pid.step_inplace(0.001, np.zeros(3), np.zeros(3), (0.1, 0.1, 0.1))
    # τ = Kp e + Ki e dt + offset, e = (0.1, 0.1, 0.83 · 0.1)
    expected = np.array((0.55 * 0.1, 0.4 * 0.1 + 0.05 * 1e-4 - 0.1, 0.5 * 0.083 + 0.01 * 0.083e-3))
    np.testing.assert_allclose(tau, expected, rtol=1e-12)
    tau = pid.step_inplace(0.001, np.zeros(3), (1.0, 1.0, 1.0), np.zeros(3))  # D on the measurement
    np.testing.assert_allclose(tau[0], -0.04, rtol=1e-12)


def test_the_pid_integral_and_torques_are_bounded():
    pid = PhantomJointPID()
    for _ in range(5000):  # 5 s of a 10 rad error: the integral stops at its limit
        tau = pid.step_inplace(0.001, np.zeros(3), np.zeros(3), (10.0, 10.0, 10.0))
    g = pid.gains
    np.testing.assert_allclose(pid.integral[1:] * (g.ki2, g.ki3), (g.integral_limit, g.integral_limit))
    np.testing.assert_array_equal(tau, (g.torque_limit1, g.torque_limit2, g.torque_limit3))
    before = pid.integral.copy()
    tau = pid.step_inplace(0.001, (np.nan, 0, 0), np.zeros(3), np.zeros(3))  # bad input: offset only
    np.testing.assert_array_equal(tau, (0.0, g.joint2_offset, 0.0))
    np.testing.assert_array_equal(pid.integral, before)


def test_parameters_are_validated():
    with pytest.raises(ConfigError, match="l1"):
        PhantomParams(l1=-0.2)
    with pytest.raises(ConfigError, match="positive definite"):
        PhantomParams(
            m_c=0.0, i_be_xx=0.0, i_c_xx=0.0, i_a_xx=0.0, i_df_xx=0.0, rotor_inertia=0.0, l3=0.0, m_be=0.0
        )
    with pytest.raises(ConfigError, match="kp2"):
        PhantomPIDGains(kp2=float("nan"))
