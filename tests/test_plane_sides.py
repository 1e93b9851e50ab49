"""The planar MMT remote side survives what the link brings and keeps its commands bounded."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.clock import Rate
from lagless.link import ChannelConfig, SimulatedLink
from lagless.messages import ModelUpdate, TaskCommand
from lagless.sensors import ForceSensor
from lagless.systems.planar.arm_control import ArmForceController
from lagless.systems.planar.hybrid import HybridGains
from lagless.systems.planar.plane_model import parse_plane_update
from lagless.systems.planar.remote import PlaneRemoteSide
from lagless.systems.planar.selector import PlaneEstimator
from lagless.systems.planar.world import build_curved_world


def make_remote():
    link = SimulatedLink(ChannelConfig(), ChannelConfig(), np.random.default_rng(0))
    world = build_curved_world()
    remote = PlaneRemoteSide(
        world,
        link.remote,
        ForceSensor(world.tip_force_raw, 0.0, np.random.default_rng(1)),
        None,
        PlaneEstimator(),
        ArmForceController(world.kinematics, world.torque_limits),
        HybridGains(),
        Rate(10),
        Rate(10),
        world.tip_position()[:2],
    )
    remote.calibrate()
    return link, world, remote


def run(link, world, remote, ticks):
    for k in range(ticks):
        t = k * 1e-3
        remote.control(k, t)
        assert np.all(np.abs(world.data.ctrl) <= np.asarray(world.torque_limits) + 1e-9)
        world.step()
        remote.sense(k, t)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.binary(max_size=120), min_size=1, max_size=5))
def test_garbage_is_counted_and_the_arm_holds_still(blobs):
    link, world, remote = make_remote()
    start = world.tip_position().copy()
    for blob in blobs:
        link.inject("forward", blob, 0.0)
    run(link, world, remote, 50)
    assert link.forward.stats.decode_errors == len(blobs)
    assert np.linalg.norm(world.tip_position() - start) < 0.005


def test_a_wild_task_gives_bounded_torques():
    link, world, remote = make_remote()
    link.local.send(TaskCommand((1e6, -1e6, 0.0), (1e6, 1e6, 0.0), True), 0.0)
    run(link, world, remote, 200)
    assert np.isfinite(world.tip_position()).all()


def test_model_updates_are_well_formed_or_withdrawals():
    link, world, remote = make_remote()
    run(link, world, remote, 100)
    updates = [p.message for p in link.local.receive(1.0) if isinstance(p.message, ModelUpdate)]
    assert len(updates) == 10
    assert [u.revision for u in updates] == sorted(u.revision for u in updates)
    for update in updates:
        plane = parse_plane_update(update)
        assert plane is None or (np.isfinite(plane[0]).all() and np.isclose(np.linalg.norm(plane[1]), 1.0))
