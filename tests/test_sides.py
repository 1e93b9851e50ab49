"""The two sides survive whatever the link brings them, and share nothing but bytes."""

import struct

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.clock import Rate
from lagless.control import CartesianController, CartesianGains
from lagless.link import ChannelConfig, SimulatedLink
from lagless.local import DirectFeedback, LocalSide
from lagless.messages import OperatorCommand, RobotState, encode
from lagless.operators import HapticDevice, device_preset
from lagless.remote import RemoteSide
from lagless.sensors import Encoders, ForceSensor
from lagless.systems.direct.world import build_wall_world

ZERO = (0.0, 0.0, 0.0)


def make_sides():
    link = SimulatedLink(ChannelConfig(), ChannelConfig(), np.random.default_rng(0))
    world = build_wall_world()
    remote = RemoteSide(
        world,
        link.remote,
        CartesianController(CartesianGains(force_limit=20.0)),
        ForceSensor(world.tool_force_raw, 0.0, np.random.default_rng(1)),
        Encoders(world),
        Rate(1),
        world.home,
    )
    local = LocalSide(HapticDevice(device_preset("omni")), link.local, DirectFeedback(), Rate(1))
    return link, world, remote, local


@settings(max_examples=50, deadline=None)
@given(st.lists(st.binary(max_size=200), max_size=5))
def test_garbage_on_the_link_is_counted_and_ignored(blobs):
    link, world, remote, local = make_sides()
    for blob in blobs:
        link.inject("forward", blob, 0.0)
        link.inject("backward", blob, 0.0)
    remote.control(0, 0.0)
    local.step(0, 0.0)
    assert np.all(local.motor_force == 0.0)
    np.testing.assert_allclose(remote.target_position, world.home)
    assert link.forward.stats.decode_errors + link.backward.stats.decode_errors == 2 * len(blobs)


def test_a_wild_command_gives_a_bounded_robot_force():
    link, world, remote, _local = make_sides()
    link.local.send(OperatorCommand((1e6, -1e6, 1e6), (1e9, 0.0, 0.0), ZERO), 0.0)
    for k in range(50):
        remote.control(k, k * 1e-3)
        assert np.all(np.abs(world.data.ctrl) <= 20.0 + 1e-9)
        world.step()
        remote.sense(k, k * 1e-3)


def test_nan_in_a_packet_never_reaches_the_device():
    link, _world, _remote, local = make_sides()
    good = encode(RobotState(ZERO, ZERO, (1.0, 0.0, 0.0)), 0, 0.0)
    local_force_before = local.motor_force.copy()
    link.inject("backward", good, 0.0)
    # the same packet with its force x replaced by NaN (and the CRC left stale)
    poisoned = bytearray(good)
    struct.pack_into("<d", poisoned, 20 + 48, float("nan"))
    link.inject("backward", bytes(poisoned), 0.0)
    local.step(0, 0.0)
    assert np.array_equal(local_force_before, np.zeros(3))
    np.testing.assert_allclose(local.motor_force, (1.0, 0.0, 0.0))
    assert link.backward.stats.decode_errors == 1


def test_stale_and_reordered_packets():
    link, _world, _remote, local = make_sides()
    link.remote.send(RobotState(ZERO, ZERO, (2.0, 0.0, 0.0)), 0.5)
    local.step(0, 0.5)
    # an older packet arriving late is ignored; with nothing new, the last force is held
    link.inject("backward", encode(RobotState(ZERO, ZERO, (9.0, 0.0, 0.0)), 7, 0.1), 0.6)
    local.step(1, 0.6)
    local.step(2, 0.7)
    np.testing.assert_allclose(local.motor_force, (2.0, 0.0, 0.0))


def test_the_sides_hold_no_reference_to_each_other():
    _link, world, remote, local = make_sides()

    def reachable(obj, depth=3):
        found = {id(obj)}
        if depth == 0:
            return found
        for value in getattr(obj, "__dict__", {}).values():
            found |= reachable(value, depth - 1)
        return found

    assert id(remote) not in reachable(local)
    assert id(world) not in reachable(local)
    assert id(local) not in reachable(remote)
