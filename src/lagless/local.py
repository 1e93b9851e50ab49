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

A live local side also watches the link (:class:`LinkWatch`): when nothing has come from
the robot side for a timeout, a feedback that holds a measured force fades it out, and one
that renders a local model (``renders_model``) may keep rendering it; either way the watch
says the link is down. In a simulated run there is no watch (the simulated robot sides send
no heartbeats, so a quiet model-mediated remote side is not a lost link).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from lagless.clock import TICK, Rate
from lagless.config import check, param
from lagless.link import Endpoint
from lagless.messages import Message, NewestOnly, OperatorCommand, Packet, RobotState
from lagless.operators.device import HapticDevice

__all__ = ["DirectFeedback", "Feedback", "LinkLossParams", "LinkWatch", "LocalSide", "released"]


def released(device: HapticDevice) -> OperatorCommand:
    """What a station whose operator let go of the deadman sends, whatever its scenario's
    command kind (a task command or a wave carries no enable bit): the handle where it is,
    at rest, ``enable`` false, so that the robot side's safety layer holds the robot."""
    return OperatorCommand(
        tuple(device.position.tolist()),  # type: ignore[arg-type]
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        False,
    )


class Feedback(Protocol):
    """Where the displayed force comes from, and what the remote side is told.

    renders_model: the force comes from a local model that stays valid while the link is
    down (model-mediated), not from a held measurement that a lost link makes stale
    """

    renders_model: bool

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
    """Direct force feedback: display the newest measured robot force, scaled (a held
    measurement, which a :class:`LinkWatch` fades out when the link is lost).

    force_scale: displayed force per measured force [-]
    Packets that arrive out of order (older send time than the newest) are ignored; when
    none arrive the last force is held.
    """

    renders_model = False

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
            device.enabled,
        )


@dataclass(frozen=True)
class LinkLossParams:
    """What the operator's side does when the robot side falls silent."""

    timeout: float = param(
        0.25, "s", "silence from the robot side after which the link counts as down", low=0.01, high=10.0
    )
    fade: float = param(
        0.2, "s", "time the displayed force takes to fade out, or back in", low=0.001, high=5.0
    )
    budget: float = param(
        0.002, "J", "energy the fade and the return may put into the operator's hand", low=0.0, high=1.0
    )
    settle: float = param(
        1.0,
        "s",
        "how long after the link is back the port stays guarded (the robot side's resync)",
        low=0.0,
        high=60.0,
    )

    def __post_init__(self) -> None:
        check(self)


class LinkWatch:
    """The operator side's watch on the link, and the fade of a held force.

    Every tick it is told whether anything arrived and given the feedback's force. While
    packets arrive the force passes (weight 1). After ``timeout`` [s] of silence the link is
    down: the weight falls linearly to 0 over ``fade`` [s]; when packets return it rises back
    over ``fade``, so the force comes back without a jump.

    The episode stays passive at the operator's port, from the moment the link is lost until
    it has been back for ``settle`` [s] (the robot side re-synchronises to the operator's
    device over 0.5-2 s after an outage, :mod:`lagless.safety.watchdog`): the
    energy the shown force puts into the operator's hand (``∫ F·v dt``, the port's
    time-domain passivity observer) is kept within ``budget`` [J]. While fading, a force
    that would exceed it is cut at once; while returning or settling, the weight climbs only
    while the whole force would stay within it, and otherwise steps back down the ramp, so
    the force never jumps up and a hand that pressed on into where the remote robot was not
    is pushed back by little more energy than it put in (the budget, and at most the power
    of the last ramp steps). After the episode a weight still below 1 climbs the ramp.

    params: the timeout and the fade time; fades: fade the force (False for a feedback that
    renders a still-valid local model: only :attr:`down` is reported)
    """

    def __init__(self, params: LinkLossParams | None = None, fades: bool = True) -> None:
        self.params = p = LinkLossParams() if params is None else params
        self.fades = fades
        self._step = TICK / p.fade  # the weight's change per tick
        self.last_heard = -math.inf
        self.weight = 1.0
        """The share of the feedback's force shown [0, 1]."""
        self.down = False
        """Whether the link is down (nothing heard for the timeout)."""
        self.losses = 0
        """How often the link went down."""
        self._guarding = False  # in a loss episode: the port's energy observer is on
        self._work = 0.0  # energy put into the hand since the link went down [J]
        self._cut = False
        self._returned_at = math.inf  # when the link came back [s]

    def shown(self, t: float, heard: bool, force: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """The force to display at ``t`` [s] for the feedback's ``force`` [N], the handle
        moving at ``velocity`` [m/s]; ``heard``: a packet arrived this tick."""
        if heard:
            self.last_heard = t
        silent = t - self.last_heard > self.params.timeout if math.isfinite(self.last_heard) else False
        if silent and not self.down:
            self.down = True
            self.losses += 1
            if not self._guarding:
                self._guarding, self._work = True, 0.0
            self._cut = False
        elif not silent and self.down:
            self.down, self._cut = False, False
            self._returned_at = t
        if not self.fades:
            return force
        if not self._guarding:  # no episode: the force as it is (the last of a return's ramp)
            if self.weight >= 1.0:
                return force
            self.weight = min(1.0, self.weight + self._step)
            faded: np.ndarray = np.multiply(force, self.weight)
            return faded
        if self.down:
            self.weight = max(0.0, self.weight - self._step)
        if self._cut:
            self.weight = 0.0
        fx, fy, fz = force.tolist()
        vx, vy, vz = velocity.tolist()
        full = fx * vx + fy * vy + fz * vz  # [W] the whole force would put into the hand
        if not self.down:  # returning, or settling: up the ramp while the port stays passive
            rising = min(1.0, self.weight + self._step)
            if self._work + rising * full * TICK <= self.params.budget:
                self.weight = rising
            else:  # back down the ramp: no jump, and less work on the hand
                self.weight = max(0.0, self.weight - self._step)
        power = self.weight * full  # [W] into the operator's hand
        if self.down and self._work + power * TICK > self.params.budget:
            self._cut, self.weight, power = True, 0.0, 0.0  # the fading force would do work: cut it
        self._work += power * TICK
        if not self.down and t - self._returned_at >= self.params.settle:
            self._guarding = False  # back for the settling time: the episode is over
        w = self.weight
        return np.array((w * fx, w * fy, w * fz))

    @property
    def guarding(self) -> bool:
        """Whether a loss episode's passivity observer is on (from the loss until the link
        has been back for the settling time)."""
        return self._guarding

    def status(self) -> str:
        """A few words for the status line."""
        if not self.down:
            return "" if self.weight >= 1.0 else f"force returning ({self.weight:.0%})"
        if not self.fades:
            return "link down: rendering the last model"
        if self.weight <= 0.0:
            return "link down: force faded out"
        return f"link down: force fading ({self.weight:.0%})"


class LocalSide:
    """The operator station: device, feedback, and the link endpoint.

    device: the haptic device (its state is read here, integrated by the scenario)
    endpoint: this side's end of the link
    feedback: turns remote packets into the force to display
    command_rate: how often the device state is sent

    ``watch``: a :class:`LinkWatch` (None, the default, watches nothing: a simulated run)
    """

    def __init__(
        self, device: HapticDevice, endpoint: Endpoint, feedback: Feedback, command_rate: Rate
    ) -> None:
        self.device = device
        self.endpoint = endpoint
        self.feedback = feedback
        self.command_rate = command_rate
        self.motor_force = np.zeros(3)  # the force asked of the device this tick [N]
        self.watch: LinkWatch | None = None

    def watch_link(self, params: LinkLossParams | None = None) -> LinkWatch:
        """Watch the link from now on (a live run): a held force fades when it is lost."""
        self.watch = LinkWatch(params, fades=not self.feedback.renders_model)
        return self.watch

    def shown(self, t: float, heard: bool, force: np.ndarray) -> np.ndarray:
        """The feedback's ``force`` [N] as the watch lets it through (as it is, unwatched)."""
        watch = self.watch
        return force if watch is None else watch.shown(t, heard, force, self.device.velocity)

    def step(self, tick: int, t: float) -> None:
        """One haptic tick at time ``t`` [s]."""
        packets = self.endpoint.receive(t)
        for packet in packets:
            self.feedback.on_packet(packet)
        device = self.device
        self.motor_force = self.shown(
            t, bool(packets), self.feedback.force(t, device.position, device.velocity)
        )
        if self.command_due(tick):
            command = self.feedback.command(device) if device.enabled else released(device)
            self.endpoint.send(command, t)

    def command_due(self, tick: int) -> bool:
        """Whether this tick sends a command: at the command rate (a coupling that codes its
        commands, such as a deadband, decides otherwise)."""
        return tick % self.command_rate.period == 0
