"""The pod test-bed's remote side (lagless.systems.space.remote): commands drive the robot
through its servo, the tracker's poses and the robot state (from the robot's sensors) go
back as messages, and a pose survives the codec."""

from __future__ import annotations

import numpy as np
import pytest

from lagless.clock import Rate
from lagless.errors import DecodeError
from lagless.link import ChannelConfig, SimulatedLink
from lagless.messages import OperatorCommand, PodPose, RobotState, decode, encode
from lagless.sensors import ForceSensor, IdealEncoders
from lagless.systems.space.fiducial import FiducialParams, FiducialTracker
from lagless.systems.space.remote import PodRemoteSide
from lagless.systems.space.servo import PodServo, nominal_impedance
from lagless.systems.space.world import build_pod_world


def test_a_pose_survives_the_codec_and_garbage_is_refused() -> None:
    pose = PodPose(1.25, 0.1, -0.2, 3.0)
    assert decode(encode(pose, 7, 1.3)).message == pose
    with pytest.raises(DecodeError):
        PodPose.from_payload(b"\x00" * 5)


def test_commands_move_the_robot_and_poses_come_back_at_the_tracker_rate() -> None:
    world = build_pod_world(rng=np.random.default_rng(0))
    world.reset()
    link = SimulatedLink(ChannelConfig(), ChannelConfig(), np.random.default_rng(1))
    tracker = FiducialTracker(
        lambda: tuple(world.fiducial_pose()), FiducialParams(), np.random.default_rng(2)
    )
    home = world.tool_position().copy()
    remote = PodRemoteSide(
        world,
        link.remote,
        PodServo(world.params, world.home, world.drive_forces()),
        nominal_impedance(world.params),
        IdealEncoders(world),
        ForceSensor(world.tool_force_raw, 0.0, np.random.default_rng(3)),
        tracker,
        Rate(10),
        home,
    )
    for k in range(2000):
        t = k * 1e-3
        if k % 10 == 0:
            link.local.send(OperatorCommand((0.02, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), t)
        remote.control(k, t)
        world.step()
        remote.sense(k, t)
    assert world.tool_position()[0] == pytest.approx(home[0] + 0.02, abs=2e-3)
    messages = [p.message for p in link.local.receive(3.0)]
    poses = [m for m in messages if isinstance(m, PodPose)]
    assert 50 <= len(poses) <= 61  # about 30 Hz over 2 s, a few lost
    assert any(isinstance(m, RobotState) for m in messages)
    truth = world.fiducial_pose()
    assert abs(poses[-1].x - truth[0]) < 0.02 and abs(poses[-1].y - truth[1]) < 0.02
