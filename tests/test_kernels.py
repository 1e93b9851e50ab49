"""Every compiled kernel (lagless.jit) against its interpreted self, on random inputs.

The equations themselves are tested where they are used (test_phantom, test_fixtures, ...);
here only that compiling them changed nothing beyond the last bits of libm's rounding.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lagless import jit
from lagless.operators.device import HapticDevice, device_preset, device_step, saturated
from lagless.systems.space.fixtures import catching_fixtures, fixture_force
from lagless.systems.space.phantom import kernels as pk
from lagless.systems.space.phantom.robot import VirtualRobot
from lagless.systems.space.servo import cartesian_servo
from lagless.systems.space.world import pod_forces

pytestmark = pytest.mark.skipif(not jit.ENABLED, reason="kernels run interpreted (LAGLESS_JIT=0)")

ROBOT = VirtualRobot()
C, LIM, G = ROBOT.dynamics.constants, ROBOT.dynamics.limits, ROBOT.pid.packed
L1, L2 = ROBOT.kinematics.l1, ROBOT.kinematics.l2
BASE = np.array((0.1, -0.2, 0.05))

angle = st.floats(-4.0, 4.0)
rate = st.floats(-40.0, 40.0)
torque = st.floats(-2.0, 2.0)
coordinate = st.floats(-0.6, 0.6)
three = st.tuples


def same(compiled, plain):
    np.testing.assert_allclose(
        np.asarray(compiled, dtype=float), np.asarray(plain, dtype=float), rtol=1e-12, atol=1e-13
    )


@given(three(angle, angle, angle), three(rate, rate, rate), three(torque, torque, torque))
def test_dynamics_kernels(q, w, t):
    same(pk.acceleration(C, q[1], q[2], *w, *t), pk.acceleration.py_func(C, q[1], q[2], *w, *t))
    same(pk.bias(C, q[1], q[2], *w), pk.bias.py_func(C, q[1], q[2], *w))
    same(pk.clamp_joints(LIM, *q), pk.clamp_joints.py_func(LIM, *q))
    same(pk.tip_position(L1, L2, BASE, *q), pk.tip_position.py_func(L1, L2, BASE, *q))
    same(pk.tip_velocity(L1, L2, *q, *w), pk.tip_velocity.py_func(L1, L2, *q, *w))
    same(pk.joint_torques(L1, L2, *q, *t), pk.joint_torques.py_func(L1, L2, *q, *t))


@given(three(coordinate, coordinate, coordinate), st.floats(-3.0, 3.0), st.booleans())
def test_inverse_kinematics_kernel(p, q1_ref, clamp):
    near, far = ROBOT.kinematics.reach
    args = (L1, L2, BASE, near, far, *p, q1_ref, clamp)
    same(pk.inverse(*args), pk.inverse.py_func(*args))


@given(
    three(angle, angle, angle),
    three(rate, rate, rate),
    three(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
    three(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0)),
    st.sampled_from([0.001, 0.002]),
)
def test_robot_step_kernel(q, w, target, force, dt):
    states = []
    for fn in (pk.robot_step, pk.robot_step.py_func):
        qa, wa, integral = np.array(q), np.array(w), np.array((0.01, -0.2, 0.3))
        fn(C, LIM, G, L1, L2, qa, wa, integral, np.array(target), np.array(force), dt, 1000.0)
        states.append(np.concatenate((qa, wa, integral)))
    same(*states)
    assert math.isfinite(states[0].sum())


FIXTURES = catching_fixtures()
DEVICE = HapticDevice(device_preset("omni"))
finite3 = three(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2))
force3 = three(st.floats(-20.0, 20.0), st.floats(-20.0, 20.0), st.floats(-20.0, 20.0))


@given(finite3, three(rate, rate, rate))
def test_fixture_force_kernel(x, v):
    args = (FIXTURES._packed, FIXTURES.max_force, np.array(x), np.array(v))
    same(fixture_force(*args), fixture_force.py_func(*args))


@given(finite3, three(rate, rate, rate), force3, force3, st.floats(0.0, 0.5))
def test_device_step_kernel(x, v, hand, motor, hand_mass):
    args = (
        DEVICE._constants,
        np.array(x),
        np.array(v),
        np.array(hand),
        np.array(motor),
        0.045 + hand_mass,
        0.001,
    )
    same(device_step(*args), device_step.py_func(*args))


@given(finite3, finite3, three(rate, rate, rate), st.floats(-1.0, 1.0))
def test_world_kernels(target, q, v, yaw):
    outs = []
    for servo, forces in ((cartesian_servo, pod_forces), (cartesian_servo.py_func, pod_forces.py_func)):
        qpos, qvel, ctrl, integral = (
            np.array((*q, yaw)),
            np.array((*v, 0.0)),
            np.zeros(3),
            np.array((0.01, 0.0, -0.01)),
        )
        gains = np.array((10.0, 40.0, 50.0, 0.0, 0.0, 10.0, 1.0, 2.0, 2.0))
        servo(gains, np.array(target), np.zeros(3), qpos[:3], qvel[:3], integral, 0.002, 8.5, ctrl)
        xfrc, tether = np.zeros((3, 6)), np.array((0.004, -0.002))
        forces(xfrc, 1, qpos, 3, -0.0005, 0.0008, 0.998, 0.0003, tether, 0.3, -1.2, 0.01)
        outs.append(np.concatenate((ctrl, integral, xfrc.ravel(), tether)))
    same(*outs)


@given(three(st.floats(-1e300, 1e300), st.floats(-1e300, 1e300), st.floats(-1e300, 1e300)))
def test_saturation_kernel(force):
    same(saturated(3.3, *force), saturated.py_func(3.3, *force))


@given(
    three(st.floats(-1.0, 1.0), st.floats(-0.5, 1.5), st.floats(-0.4, 2.0)),
    three(coordinate, coordinate, coordinate),
    st.sampled_from([0.001, 0.002]),
)
def test_robot_track_kernel(q, point, dt):
    outs = []
    near, far = ROBOT.kinematics.reach
    for fn in (pk.robot_track, pk.robot_track.py_func):
        qa, wa, integral, target = np.array(q), np.zeros(3), np.zeros(3), np.array(q)
        got = fn(
            C, LIM, G, L1, L2, BASE, near, far, qa, wa, integral, target, np.zeros(3), *point, dt, 1000.0
        )
        outs.append(np.concatenate((np.asarray(got, dtype=float), qa, wa, integral, target)))
    same(*outs)
