"""The remote side of the space paper's test-bed: the robot next to the free-floating pod.

Like :mod:`lagless.systems.direct.remote`, it runs in two steps around each physics step:

* :meth:`PodRemoteSide.control`, before it: take the newest operator command and set the
  robot's servo target (the robot is position-controlled in world coordinates, Sec.
  III-C.4: the servo is the world's, :class:`lagless.systems.space.world.PodWorld`);
* :meth:`PodRemoteSide.sense`, after it: read the overhead fiducial tracker (about 30 Hz,
  Sec. III-C) and send each pose it reports as a :class:`PodPose`, and the robot's own
  state (:class:`~lagless.messages.RobotState`) at the state rate.

The local side estimates the pod's state from the delayed poses and propagates it over the
round trip; everything it learns of the remote site is these two messages.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from lagless.clock import Rate
from lagless.link import Endpoint
from lagless.messages import NewestOnly, OperatorCommand, PodPose, RobotState
from lagless.systems.space.fiducial import FiducialTracker
from lagless.systems.space.world import PodWorld

__all__ = ["PodRemoteSide"]


class PodRemoteSide:
    """The robot site of the pod test-bed (see the module docstring).

    world: the pod world (only its servo target, its robot's encoders and the tracker's
        camera are used); endpoint: this side's end of the link; tracker: the fiducial
        tracker watching the pod; state_rate: how often the robot state is sent;
    home: the robot position the device origin maps to [m], world frame; position_scale:
        robot displacement per device displacement [-]
    """

    def __init__(
        self,
        world: PodWorld,
        endpoint: Endpoint,
        tracker: FiducialTracker,
        state_rate: Rate,
        home: npt.ArrayLike,
        position_scale: float = 1.0,
    ) -> None:
        self.world = world
        self.endpoint = endpoint
        self.tracker = tracker
        self.state_rate = state_rate
        self.home = np.asarray(home, dtype=float)
        x, y, z = self.home.tolist()
        self._home = (x, y, z)  # the same as plain floats, for the per-tick arithmetic
        self.scale = float(position_scale)
        self.poses_sent = 0
        self._commands = NewestOnly(OperatorCommand)

    def control(self, tick: int, t: float) -> None:
        """Before the physics step: the newest command becomes the servo target."""
        for packet in self.endpoint.receive(t):
            msg = self._commands.take(packet)
            if msg is not None:
                s = self.scale
                (x0, x1, x2), (h0, h1, h2) = msg.position, self._home
                v0, v1, v2 = msg.velocity
                self.world.set_target((h0 + s * x0, h1 + s * x1, h2 + s * x2), (s * v0, s * v1, s * v2))

    def sense(self, tick: int, t: float) -> None:
        """After the physics step: the tracker's pose (when it reports one) and the robot state."""
        now = t + self.world.timestep
        reading = self.tracker.sample(now) if tick % self.tracker.params.period == 0 else None
        if reading is not None:
            self.endpoint.send(PodPose(reading.t, reading.x, reading.y, reading.yaw), now)
            self.poses_sent += 1
        if tick % self.state_rate.period == 0:
            world, s = self.world, self.scale
            (p0, p1, p2), (h0, h1, h2) = world.tool_position().tolist(), self._home
            v0, v1, v2 = world.tool_velocity().tolist()
            f0, f1, f2 = world.tool_force_raw().tolist()
            state = RobotState(
                ((p0 - h0) / s, (p1 - h1) / s, (p2 - h2) / s), (v0 / s, v1 / s, v2 / s), (f0, f1, f2)
            )
            self.endpoint.send(state, now)
