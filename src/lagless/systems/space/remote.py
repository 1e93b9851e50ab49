"""The remote side of the space paper's test-bed: the robot next to the free-floating pod.

Like :mod:`lagless.remote`, it runs in two steps around each physics step:

* :meth:`PodRemoteSide.control`, before it: take the newest operator command, make it the
  position servo's target (the robot is position-controlled in world coordinates, Sec.
  III-C.4: :class:`lagless.systems.space.servo.PodServo`), run the servo on its period from
  the encoders, and send its force to the drives;
* :meth:`PodRemoteSide.sense`, after it: read the encoders and the force sensor, read the
  overhead fiducial tracker (about 30 Hz, Sec. III-C) and send each pose it reports as a
  :class:`PodPose`, and the robot's own state (:class:`~lagless.messages.RobotState`) at the
  state rate.

It touches the robot only through its sensors (encoders, force sensor, tracker) and its
drives. The local side estimates the pod's state from the delayed poses and propagates it
over the round trip; everything it learns of the remote site is these two messages.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from lagless.clock import Rate
from lagless.control import CartesianController
from lagless.link import Endpoint
from lagless.messages import NewestOnly, OperatorCommand, PodPose, RobotState
from lagless.safety.side import Actuated
from lagless.sensors import Encoders, ForceSensor, IdealEncoders
from lagless.systems.space.fiducial import FiducialTracker
from lagless.systems.space.servo import PodServo

__all__ = ["PodRemoteSide"]


class PodRemoteSide:
    """The robot site of the pod test-bed (see the module docstring).

    drives: the robot's Cartesian drives; endpoint: this side's end of the link; servo: the
    robot's position servo; controller: the robot's nominal Cartesian impedance, for a
    safety layer's hold (:func:`~lagless.systems.space.servo.nominal_impedance`); encoders,
    force_sensor: the robot's sensors; tracker: the fiducial tracker watching the pod;
    state_rate: how often the robot state is sent; home: the robot position the device
    origin maps to [m], world frame; position_scale: robot displacement per device
    displacement [-]; timestep: the physics step [s]
    """

    def __init__(
        self,
        drives: Actuated,
        endpoint: Endpoint,
        servo: PodServo,
        controller: CartesianController,
        encoders: Encoders | IdealEncoders,
        force_sensor: ForceSensor,
        tracker: FiducialTracker,
        state_rate: Rate,
        home: npt.ArrayLike,
        position_scale: float = 1.0,
        timestep: float = 0.001,
    ) -> None:
        self.drives = drives
        self.endpoint = endpoint
        self.servo = servo
        self.encoders = encoders
        self.force_sensor = force_sensor
        self.tracker = tracker
        self.state_rate = state_rate
        self.home = np.asarray(home, dtype=float)
        x, y, z = self.home.tolist()
        self._home = (x, y, z)  # the same as plain floats, for the per-tick arithmetic
        self.position_scale = self.scale = float(position_scale)
        self.timestep = timestep
        self.controller = controller
        self.poses_sent = 0
        self._commands = NewestOnly(OperatorCommand)
        self.position, self.velocity = encoders.read()
        self.measured_force = force_sensor.read()

    def control(self, tick: int, t: float) -> None:
        """Before the physics step: the newest command becomes the servo's target; the servo
        runs on its period from the encoders, and its force (held in between) goes to the
        drives."""
        for packet in self.endpoint.receive(t):
            msg = self._commands.take(packet)
            if msg is not None:
                s = self.scale
                (x0, x1, x2), (h0, h1, h2) = msg.position, self._home
                v0, v1, v2 = msg.velocity
                self.servo.set_target((h0 + s * x0, h1 + s * x1, h2 + s * x2), (s * v0, s * v1, s * v2))
        servo = self.servo
        servo.step(tick, self.position, self.velocity)
        self.drives.apply_actuator_forces(servo.force)

    def sense(self, tick: int, t: float) -> None:
        """After the physics step: the encoders and the force sensor, the tracker's pose
        (when it reports one) and the robot state."""
        now = t + self.timestep
        self.position, self.velocity = self.encoders.read()
        self.measured_force = self.force_sensor.read()
        reading = self.tracker.sample(now) if tick % self.tracker.params.period == 0 else None
        if reading is not None:
            self.endpoint.send(PodPose(reading.t, reading.x, reading.y, reading.yaw), now)
            self.poses_sent += 1
        if tick % self.state_rate.period == 0:
            s = self.scale
            (p0, p1, p2), (h0, h1, h2) = self.position.tolist(), self._home
            v0, v1, v2 = self.velocity.tolist()
            f0, f1, f2 = self.measured_force.tolist()
            state = RobotState(
                ((p0 - h0) / s, (p1 - h1) / s, (p2 - h2) / s), (v0 / s, v1 / s, v2 / s), (f0, f1, f2)
            )
            self.endpoint.send(state, now)
