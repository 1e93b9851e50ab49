"""The remote side: the robot site.

Read this file second. A remote side runs in steps around each physics step:

* ``control``, before the physics step: take what the link delivered, keep the newest
  operator command (or task), and drive the robot;
* ``sense``, after the physics step: read the robot's own sensors (joint encoders,
  force/torque sensor) and send them back at the state rate.

:class:`RemoteSide` is the robot site of direct teleoperation: a Cartesian stage tracks the
operator's position. It touches the world only through its sensors and actuators. ``direct``
uses it, and so do the position-forward couplings of any system
(:mod:`lagless.couplings.position_sides`).
"""

from __future__ import annotations

import numpy as np

from lagless.clock import Rate
from lagless.control import CartesianController
from lagless.link import Endpoint
from lagless.messages import NewestOnly, OperatorCommand, Packet, RobotState
from lagless.safety.side import Actuated
from lagless.sensors import Encoders, ForceSensor
from lagless.world import World

__all__ = ["RemoteSide"]


class RemoteSide:
    """The robot site: command handling, the robot's controller and its sensors.

    world: the simulated world; only its actuators are driven from here
    endpoint: this side's end of the link
    controller: the robot's Cartesian position controller
    force_sensor, encoders: the robot's sensors
    state_rate: how often the robot state is sent back
    home: the tool position that the device origin maps to [m], world frame
    position_scale: robot displacement per device displacement [-]
    """

    def __init__(
        self,
        world: World,
        endpoint: Endpoint,
        controller: CartesianController,
        force_sensor: ForceSensor,
        encoders: Encoders,
        state_rate: Rate,
        home: np.ndarray,
        position_scale: float = 1.0,
    ) -> None:
        self.world = world
        self.drives: Actuated = world  # the Cartesian drives (a safety layer may stand between)
        self.endpoint = endpoint
        self.controller = controller
        self.force_sensor = force_sensor
        self.encoders = encoders
        self.state_rate = state_rate
        self.home = np.asarray(home, dtype=float)
        self.position_scale = position_scale
        self._home_xyz: list[float] = self.home.tolist()
        self._commands = NewestOnly(OperatorCommand)
        # Targets are kept as plain floats: they change every tick.
        self.target_position: tuple[float, ...] = tuple(self.home.tolist())
        self.target_velocity: tuple[float, ...] = (0.0, 0.0, 0.0)
        self.position, self.velocity = encoders.read()
        self.measured_force = np.zeros(3)

    def commanded(self) -> np.ndarray:
        """The position the robot is driven to now [m], world frame."""
        return np.array(self.target_position)

    def calibrate(self) -> None:
        """Tare the force sensor; call it with the robot at rest in free space."""
        self.force_sensor.tare()

    def control(self, tick: int, t: float) -> None:
        """Before the physics step at ``t`` [s]: take commands, set actuator forces."""
        for packet in self.endpoint.receive(t):
            self.on_packet(packet)
        self.drive(self.target_position, self.target_velocity)

    def on_packet(self, packet: Packet) -> None:
        """Take one packet: the newest operator command sets the targets."""
        msg = self._commands.take(packet)
        if msg is not None:
            s = self.position_scale
            (hx, hy, hz), (px, py, pz), (vx, vy, vz) = self._home_xyz, msg.position, msg.velocity
            self.target_position = (hx + s * px, hy + s * py, hz + s * pz)
            self.target_velocity = (s * vx, s * vy, s * vz)

    def drive(self, position: tuple[float, ...], velocity: tuple[float, ...]) -> None:
        """Drive the robot towards ``position`` [m] (world frame) at ``velocity`` [m/s]."""
        force = self.controller.force(position, velocity, self.position, self.velocity)
        self.drives.apply_actuator_forces(force)

    def state(self) -> RobotState:
        """The robot's state as last sensed, relative to home."""
        return RobotState(
            tuple((self.position - self.home).tolist()),  # type: ignore[arg-type]
            tuple(self.velocity.tolist()),  # type: ignore[arg-type]
            tuple(self.measured_force.tolist()),  # type: ignore[arg-type]
        )

    def read_sensors(self) -> None:
        """Read the encoders and the force sensor."""
        self.position, self.velocity = self.encoders.read()
        self.measured_force = self.force_sensor.read()

    def sense(self, tick: int, t: float) -> None:
        """After the physics step: read the sensors and, at the state rate, send them."""
        self.read_sensors()
        if tick % self.state_rate.period == 0:
            self.endpoint.send(self.state(), t + self.world.timestep)
