"""The safety layer for a remote side that keeps its own control step.

A model-mediated remote side does more with a command than track it: the point-cloud side
(:class:`~lagless.systems.pointcloud.remote.CloudRemoteSide`) protects against over-pressing (eq. (13)
of the point-cloud paper), estimates k from the commanded position and compares the
master's force with the slave's. :class:`SafeCommandedSide` leaves that step in place and
stands between the side and its link, and between the side and its drives:

1. the link's packets go to the layer first: commands and heartbeats feed the deadman and
   the watchdog exactly as in :class:`~lagless.safety.side.SafeRemoteSide`; a side driven
   by messages without a position (wave variables: ``drive_messages``) has each newer one
   taken as an enabled command to stay where the robot is, and passed on;
2. the side then sees one command a tick, made by the layer and of the newest command's
   kind (an :class:`~lagless.messages.OperatorCommand` or a
   :class:`~lagless.messages.TaskCommand`): the watchdog's target through the limits
   (holding, re-synchronising or following), with the newest command's force (and contact
   flag); every other packet passes unchanged;
3. the side's control step runs and asks for a force; the layer blends it with the hold
   controller's by the watchdog's weight, clamps it, and applies it to the drives.

The side's ``endpoint`` and ``drives`` attributes are replaced by the layer's stand-ins at
construction. Simplifications: while the side is held, its own control still runs on the
hold target (so its model-updating logic sees a command that stays put); a wave-driven side
ignores the layer's command, so only the weight and the force clamp act on it (its hold is
the hold controller's force, blended in as the weight falls).
"""

from __future__ import annotations

import math
from typing import Protocol, cast

import numpy as np
import numpy.typing as npt

from lagless.clock import TICK
from lagless.link import ChannelStats, Endpoint
from lagless.messages import Message, OperatorCommand, Packet, TaskCommand
from lagless.safety.side import Actuated, CartesianSide, SafeRemoteSide, SafetyParams

__all__ = ["CommandedSide", "SafeCommandedSide"]


class CommandedSide(CartesianSide, Protocol):
    """A :class:`~lagless.safety.side.CartesianSide` with a control step of its own, whose
    ``endpoint`` and ``drives`` can be replaced."""

    endpoint: Endpoint  # type: ignore[misc]
    drives: Actuated  # type: ignore[misc]

    def control(self, tick: int, t: float) -> None: ...


class _CommandFeed:
    """The side's endpoint: sends go to the link; receives give what the layer prepared."""

    def __init__(self, link: Endpoint) -> None:
        self.link = link
        self.packets: list[Packet] = []

    def send(self, message: Message, t: float) -> int:
        return self.link.send(message, t)

    def receive(self, t: float) -> list[Packet]:
        packets, self.packets = self.packets, []
        return packets

    @property
    def stats_out(self) -> ChannelStats:
        return self.link.stats_out

    @property
    def stats_in(self) -> ChannelStats:
        return self.link.stats_in


class _Drives:
    """The side's drives: they keep the force the side asks for, for the layer to apply."""

    def __init__(self) -> None:
        self.wanted: npt.ArrayLike = (0.0, 0.0, 0.0)

    def apply_actuator_forces(self, force: npt.ArrayLike) -> None:
        self.wanted = force


class SafeCommandedSide(SafeRemoteSide):
    """A remote side with its own control step, wrapped in the watchdog, the deadman switch
    and the hard limits (see the module notes).

    side: the remote side (its ``endpoint`` and ``drives`` are replaced by stand-ins)
    params, period: as for :class:`~lagless.safety.side.SafeRemoteSide`
    drive_messages: message types that drive the side without a position (a wave
        variable): each newer one is a command to stay where the robot is (it proves the
        operator station alive, enabled, and re-synchronises a hold), and passes on to
        the side
    """

    def __init__(
        self,
        side: CommandedSide,
        params: SafetyParams | None = None,
        period: float = TICK,
        drive_messages: tuple[type[Message], ...] = (),
    ) -> None:
        super().__init__(side, params, period)  # keeps side's own endpoint and drives
        self.drive_messages = drive_messages
        self._newest_drive = -math.inf
        self._feed = _CommandFeed(side.endpoint)
        self._wanted = _Drives()
        side.endpoint = self._feed  # the side now hears the link through the layer
        side.drives = self._wanted  # and drives through it

    def _take_drives(self, t: float, packets: list[Packet]) -> None:
        """Count each drive message newer than the last as a command to hold the measured
        position."""
        for packet in packets:
            if isinstance(packet.message, self.drive_messages) and packet.send_time > self._newest_drive:
                self._newest_drive = packet.send_time
                here = np.asarray(self.side.position, dtype=float).tolist()
                self.deadman.on_command(t, True)
                self.watchdog.on_command(t, (here[0], here[1], here[2]), (0.0, 0.0, 0.0))

    def control(self, tick: int, t: float) -> None:
        """Before the physics step at ``t`` [s]: take commands, run the side's control on
        the safe target, and send its force, made safe, to the drives."""
        others = self._receive(t)
        if self.drive_messages:
            self._take_drives(t, others)
        position, velocity = self._measured()
        target, target_velocity = self._safe_target(t, position)
        s = self.side.position_scale
        hx, hy, hz = self._home
        newest = self.command
        goal = ((target[0] - hx) / s, (target[1] - hy) / s, (target[2] - hz) / s)
        force = newest.force if newest is not None else (0.0, 0.0, 0.0)
        command: OperatorCommand | TaskCommand
        if isinstance(newest, TaskCommand):
            command = TaskCommand(goal, force, newest.in_contact)
        else:
            pace = (target_velocity[0] / s, target_velocity[1] / s, target_velocity[2] / s)
            command = OperatorCommand(goal, pace, force, self.deadman.enabled)
        # the layer's command is the newest the side has seen: stamped with this tick's time
        self._feed.packets = [*others, Packet(-1, t, command, 0)]
        cast(CommandedSide, self.side).control(tick, t)  # the side given to __init__
        self._drive(np.asarray(self._wanted.wanted, dtype=float), position, velocity)
