"""The local side: the operator station.

Read this file first. Every haptic tick the local side

1. takes what the link has delivered and hands each packet to its *feedback* (for direct
   teleoperation, the latest measured force; for model-mediated teleoperation, a local
   environment model, held by its system: see ``lagless.systems``);
2. asks the feedback for the force to display at the device's current position;
3. at the command rate, sends the feedback's command to the remote side: the device
   state (:class:`OperatorCommand`) for direct teleoperation, the estimated task
   (:class:`~lagless.messages.TaskCommand`) for model-mediated teleoperation.

The device itself is integrated by the scenario, because the operator's hand acts on it
too. The local side never sees the remote side's objects: only decoded packets.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from lagless.clock import Rate
from lagless.link import Endpoint
from lagless.messages import Message, NewestOnly, OperatorCommand, Packet, RobotState
from lagless.operators.device import HapticDevice

__all__ = ["DirectFeedback", "Feedback", "LocalSide"]


class Feedback(Protocol):
    """Where the displayed force comes from, and what the remote side is told."""

    def on_packet(self, packet: Packet) -> None:
        """Take one packet from the remote side."""
        ...

    def force(self, t: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """The force to display [N] at device position [m] and velocity [m/s], time t [s]."""
        ...

    def command(self, device: HapticDevice) -> Message:
        """The message for the remote side, given the device after this tick's force."""
        ...


class DirectFeedback:
    """Direct force feedback: display the newest measured robot force, scaled.

    force_scale: displayed force per measured force [-]
    Packets that arrive out of order (older send time than the newest) are ignored; when
    none arrive the last force is held.
    """

    def __init__(self, force_scale: float = 1.0) -> None:
        self.force_scale = force_scale
        self._states = NewestOnly(RobotState)
        self._force = np.zeros(3)

    def on_packet(self, packet: Packet) -> None:
        msg = self._states.take(packet)
        if msg is not None:
            self._force = np.multiply(msg.force, self.force_scale)

    def force(self, t: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        return self._force

    def command(self, device: HapticDevice) -> Message:
        # The operator's force on the handle is estimated as the force the device resists
        # it with (quasi-static: the handle's inertia is neglected).
        return OperatorCommand(
            tuple(device.position.tolist()),  # type: ignore[arg-type]
            tuple(device.velocity.tolist()),  # type: ignore[arg-type]
            tuple(-f for f in device.force.tolist()),  # type: ignore[arg-type]
        )


class LocalSide:
    """The operator station: device, feedback, and the link endpoint.

    device: the haptic device (its state is read here, integrated by the scenario)
    endpoint: this side's end of the link
    feedback: turns remote packets into the force to display
    command_rate: how often the device state is sent
    """

    def __init__(
        self, device: HapticDevice, endpoint: Endpoint, feedback: Feedback, command_rate: Rate
    ) -> None:
        self.device = device
        self.endpoint = endpoint
        self.feedback = feedback
        self.command_rate = command_rate
        self.motor_force = np.zeros(3)  # the force asked of the device this tick [N]

    def step(self, tick: int, t: float) -> None:
        """One haptic tick at time ``t`` [s]."""
        for packet in self.endpoint.receive(t):
            self.feedback.on_packet(packet)
        device = self.device
        self.motor_force = self.feedback.force(t, device.position, device.velocity)
        if tick % self.command_rate.period == 0:
            self.endpoint.send(self.feedback.command(device), t)
