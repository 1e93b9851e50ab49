"""The sides of the position-forward couplings beyond plain position-force, for any system
whose robot tracks the operator's position (:class:`~lagless.remote.RemoteSide`): ``direct``'s
wall and the point-cloud system's book and plank (``xu_wave --set coupling=NAME``).

* ``deadband``: position-force with the perceptual deadband of Hinterseer, Hirche,
  Chaudhuri, Steinbach and Buss (IEEE Trans. Signal Processing 56(2), 2008) in both
  directions and a zero-order hold at each receiver: the robot's force is sent back only
  when it leaves the Weber deadband around the last one sent (``|f − f_sent| > k |f_sent|``,
  :mod:`lagless.codecs.deadband`), and the operator's command only when its velocity leaves
  the same deadband around the last one sent (the forward signal of the 2008 paper), or its
  position has moved more than ``position_floor`` from the last sent (our addition: a
  position-forward robot holds a stale position between packets, and at a steady speed the
  velocity's deadband alone would send nothing). :class:`DeadbandLocalSide`,
  :class:`DeadbandRemoteSide`.
* ``tdpa2``: position-force with the two-port passivity controllers of
  :mod:`lagless.couplings.tdpa2`, each side reporting its input energy to the other.
  :class:`TwoPortFeedback` and :class:`TwoPortLocalSide` (the operator's port),
  :class:`TwoPortRemoteSide` (the robot's port).

Wave variables use the sides of :mod:`lagless.couplings.wave_sides`, the one-port controller
:class:`~lagless.couplings.tdpa.PassiveFeedback` on a plain :class:`~lagless.local.LocalSide`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from lagless.clock import Rate
from lagless.codecs.deadband import DeadbandCoder, deadband_exceeded
from lagless.config import check, param
from lagless.control import CartesianController
from lagless.couplings.tdpa import PassiveFeedback, TdpaParams
from lagless.couplings.tdpa2 import MasterPC, SlavePC, TwoPortParams
from lagless.link import Endpoint
from lagless.local import DirectFeedback, LocalSide
from lagless.messages import EnergyReport, Message, NewestOnly, Packet, WaveForward
from lagless.operators import HapticDevice
from lagless.remote import RemoteSide
from lagless.run import SideControl
from lagless.sensors import Encoders, ForceSensor
from lagless.world import World

__all__ = [
    "POSITION_COUPLINGS",
    "CommandDeadband",
    "DeadbandLocalSide",
    "DeadbandParams",
    "DeadbandRemoteSide",
    "PositionCouplingParams",
    "TwoPortFeedback",
    "TwoPortLocalSide",
    "TwoPortRemoteSide",
    "coupling_control",
    "position_local_side",
    "position_robot_side",
]


@dataclass(frozen=True)
class DeadbandParams:
    """The perceptual deadband's thresholds (see the module notes)."""

    weber: float = param(0.1, "-", "Weber fraction k of both directions' deadbands", low=0.0, high=0.99)
    force_floor: float = param(
        0.1, "N", "smallest force change sent back (Weber's law fails near zero)", low=0.0, high=10.0
    )
    velocity_floor: float = param(0.002, "m/s", "smallest velocity change sent forward", low=0.0, high=10.0)
    position_floor: float = param(
        0.0002,
        "m",
        "a command is sent once the handle has moved this far from the last sent",
        low=0.0,
        high=1.0,
    )

    def __post_init__(self) -> None:
        check(self)


class CommandDeadband:
    """The forward deadband: whether a command (position, velocity) must be sent."""

    def __init__(self, params: DeadbandParams) -> None:
        self.params = params
        self.position = np.zeros(3)  # the last sent position [m]
        self.velocity = np.zeros(3)  # the last sent velocity [m/s]
        self.sent = 0

    def update_inplace(self, position: np.ndarray, velocity: np.ndarray) -> bool:
        """True if the command must be sent (then it becomes the last sent)."""
        p = self.params
        moved = deadband_exceeded(position, self.position, 0.0, p.position_floor)
        if not (moved or deadband_exceeded(velocity, self.velocity, p.weber, p.velocity_floor)):
            return False
        if not (np.isfinite(position).all() and np.isfinite(velocity).all()):
            return False
        self.position, self.velocity = position.copy(), velocity.copy()
        self.sent += 1
        return True


class DeadbandLocalSide(LocalSide):
    """The operator station with the forward deadband: direct force feedback (the newest
    force received, held), a command only when :class:`CommandDeadband` says so."""

    def __init__(
        self, device: HapticDevice, endpoint: Endpoint, params: DeadbandParams, force_scale: float
    ) -> None:
        super().__init__(device, endpoint, DirectFeedback(force_scale), Rate(1))
        self.deadband = CommandDeadband(params)

    def command_due(self, tick: int) -> bool:
        """A released deadman's command every tick; otherwise only what leaves the deadband."""
        device = self.device
        return not device.enabled or self.deadband.update_inplace(device.position, device.velocity)


class DeadbandRemoteSide(RemoteSide):
    """The robot site with the backward deadband: the robot's state is sent when its measured
    force leaves the deadband around the last force sent (``coder``), and never otherwise;
    the commands it receives are held until the next (the robot tracks the last one)."""

    def __init__(self, *site: Any, coder: DeadbandCoder) -> None:
        super().__init__(*site)  # the arguments of a plain RemoteSide
        self.coder = coder
        self.sent_force = np.zeros(3)  # the force the operator's side holds now [N]

    def sense(self, tick: int, t: float) -> None:
        """After the physics step: read the sensors, send the state if the force left the
        deadband."""
        self.read_sensors()
        if self.coder.update_inplace(self.measured_force):
            self.sent_force = self.measured_force.copy()
            self.endpoint.send(self.state(), t + self.world.timestep)


class TwoPortFeedback:
    """Direct force feedback through the master's passivity controller of
    :mod:`lagless.couplings.tdpa2`; takes the robot's energy reports as its budget.

    force_scale: displayed force per measured force [-]; period: the haptic tick [s];
    mass: the moving mass at the handle [kg]; max_force: the device's peak force [N].
    """

    renders_model = False

    def __init__(
        self, force_scale: float, period: float, mass: float, max_force: float, params: TwoPortParams
    ) -> None:
        self.inner = DirectFeedback(force_scale)
        self.master = MasterPC(period, mass, params)
        self.max_force = max_force

    def on_packet(self, packet: Packet) -> None:
        msg = packet.message
        if isinstance(msg, EnergyReport):  # cumulative: a late one never lowers the budget
            self.master.supply = max(self.master.supply, msg.energy)
        else:
            self.inner.on_packet(packet)

    def force(self, t: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        return self.master.step(self.inner.force(t, position, velocity), velocity, self.max_force)

    def command(self, device: HapticDevice) -> Message:
        return self.inner.command(device)


class TwoPortLocalSide(LocalSide):
    """The operator station of ``tdpa2``: a :class:`LocalSide` with :class:`TwoPortFeedback`
    that also reports its port's input energy at ``report_rate``."""

    def __init__(
        self,
        device: HapticDevice,
        endpoint: Endpoint,
        feedback: TwoPortFeedback,
        command_rate: Rate,
        report_rate: Rate,
    ) -> None:
        super().__init__(device, endpoint, feedback, command_rate)
        self.master = feedback.master
        self.report_rate = report_rate

    def step(self, tick: int, t: float) -> None:
        """One haptic tick at ``t`` [s], and the energy report when it is due."""
        super().step(tick, t)
        if tick % self.report_rate.period == 0:
            self.endpoint.send(EnergyReport(self.master.flow.into), t)


class TwoPortRemoteSide(RemoteSide):
    """The robot site of ``tdpa2``: the commanded velocity goes through the slave's passivity
    controller (:class:`~lagless.couplings.tdpa2.SlavePC`), the position command carries the
    correction's integral (the drift), and the port's input energy is reported at
    ``report_rate``.

    site: the arguments of a plain :class:`RemoteSide`; period: the tick [s];
    energy_scale: the operator's port's energy per joule at the robot's port [-],
    ``force_scale / position_scale``: a robot that moves ``s`` times the handle under the
    same force does ``s`` times the work, so each side's reports are converted into the
    other's frame before eq. (W) compares them (1 without scaling).
    """

    def __init__(self, *site: Any, period: float, params: TwoPortParams, energy_scale: float = 1.0) -> None:
        super().__init__(*site)
        if not (math.isfinite(energy_scale) and energy_scale > 0.0):
            raise ValueError(f"energy_scale must be a positive number, got {energy_scale!r}")
        self.energy_scale = energy_scale
        self.slave = SlavePC(period, params)
        self.report_rate = Rate.from_hz(params.report_rate)
        self.period = period
        self.drift = np.zeros(3)  # the correction's integral [m], world frame
        self._reports = NewestOnly(EnergyReport)
        # The port's force: the sensor's, low-passed (first order) so that the tool's own
        # inertia, which the sensor reads too, does not close a loop through the correction.
        self.port_force = np.zeros(3)
        self._smoothing = 1.0 - math.exp(-2.0 * math.pi * params.force_cutoff * period)
        # The position the port follows [m], world frame, and the most it moves per tick [m]:
        # the port's velocity is this position's rate of change, so that the robot is driven
        # only as far as the port's energy account sees it move. A received position that
        # jumps (after an outage or a lost run of packets) is followed at a bounded speed,
        # not in one tick: a jump would stretch the robot's servo spring, energy the port
        # never observed, that the operator's side could then be given.
        self.desired = np.array(self.target_position)
        self._max_step = params.max_command_speed * period

    def on_packet(self, packet: Packet) -> None:
        msg = self._reports.take(packet)
        if msg is not None:
            self.slave.supply = max(self.slave.supply, msg.energy / self.energy_scale)
        else:
            super().on_packet(packet)

    def control(self, tick: int, t: float) -> None:
        """Before the physics step at ``t`` [s]: take packets; the velocity command through the
        controller, its correction integrated into the position command."""
        for packet in self.endpoint.receive(t):
            self.on_packet(packet)
        step = np.array(self.target_position) - self.desired
        length = float(np.linalg.norm(step))
        if length > self._max_step:
            step *= self._max_step / length
        self.desired += step
        channel = step / self.period  # v_d, consistent with x_d
        self.port_force += self._smoothing * (self.measured_force - self.port_force)
        command = self.slave.step(channel, self.port_force)
        self.drift += self.period * (command - channel)  # x_c = x_d + ∫ (v_c − v_d) dt
        self.drive(tuple(self.commanded().tolist()), tuple(command.tolist()))

    def commanded(self) -> np.ndarray:
        """The position the robot is driven to [m], world frame."""
        position: np.ndarray = self.desired + self.drift
        return position

    def sense(self, tick: int, t: float) -> None:
        """After the physics step: the sensors and the state as a plain site; the energy
        report when it is due."""
        super().sense(tick, t)
        if tick % self.report_rate.period == 0:
            self.endpoint.send(
                EnergyReport(self.energy_scale * self.slave.flow.into), t + self.world.timestep
            )


POSITION_COUPLINGS = ("direct", "tdpa1", "tdpa2", "deadband")
"""The couplings whose robot tracks the handle's position, built by :func:`position_robot_side`
and :func:`position_local_side`."""


class PositionCouplingParams(NamedTuple):
    """What the position-forward couplings need from a scenario's config.

    coupling: one of :data:`POSITION_COUPLINGS`; force_scale: displayed force per measured
    force [-]; command_rate, state_rate: the commands' and the states' rates [Hz];
    tdpa, tdpa2, deadband: each coupling's parameters; energy_scale: the operator's port's
    energy per joule at the robot's port [-] (see :class:`TwoPortRemoteSide`).
    """

    coupling: str
    force_scale: float
    command_rate: float
    state_rate: float
    tdpa: TdpaParams
    tdpa2: TwoPortParams
    deadband: DeadbandParams
    energy_scale: float = 1.0

    @classmethod
    def of(cls, config: Any, energy_scale: float = 1.0) -> PositionCouplingParams:
        """The fields of the same names from a scenario's ``config``."""
        return cls(
            config.coupling,
            config.force_scale,
            config.command_rate,
            config.state_rate,
            config.tdpa,
            config.tdpa2,
            config.deadband,
            energy_scale,
        )


def position_robot_side(
    params: PositionCouplingParams,
    world: World,
    endpoint: Endpoint,
    controller: CartesianController,
    force_sensor: ForceSensor,
    encoders: Encoders,
    *,
    period: float,
    home: np.ndarray,
    position_scale: float = 1.0,
) -> RemoteSide:
    """The robot site of ``params.coupling``, with a plain :class:`RemoteSide`'s parts (its
    state rate from ``params``); ``period`` is the tick [s]. ``direct`` and ``tdpa1`` share the
    plain site (the one-port controller is all at the operator's side)."""
    site = (world, endpoint, controller, force_sensor, encoders, Rate.from_hz(params.state_rate), home)
    if params.coupling == "tdpa2":
        return TwoPortRemoteSide(
            *site, position_scale, period=period, params=params.tdpa2, energy_scale=params.energy_scale
        )
    if params.coupling == "deadband":
        band = params.deadband
        return DeadbandRemoteSide(*site, position_scale, coder=DeadbandCoder(band.weber, band.force_floor))
    return RemoteSide(*site, position_scale)


def position_local_side(
    params: PositionCouplingParams, device: HapticDevice, endpoint: Endpoint, hand_mass: float, period: float
) -> LocalSide:
    """The operator's side of ``params.coupling`` on ``device``: ``hand_mass`` [kg] is the
    hand's share of the moving mass at the handle (for the passivity controllers' bound),
    ``period`` the haptic tick [s]."""
    moving = device.params.mass + hand_mass
    peak = device.params.max_force
    commands = Rate.from_hz(params.command_rate)
    if params.coupling == "tdpa1":
        feedback = PassiveFeedback(DirectFeedback(params.force_scale), period, params.tdpa, peak, moving)
        return LocalSide(device, endpoint, feedback, commands)
    if params.coupling == "tdpa2":
        two_port = TwoPortFeedback(params.force_scale, period, moving, peak, params.tdpa2)
        return TwoPortLocalSide(device, endpoint, two_port, commands, Rate.from_hz(params.tdpa2.report_rate))
    if params.coupling == "deadband":
        return DeadbandLocalSide(device, endpoint, params.deadband, params.force_scale)
    return LocalSide(device, endpoint, DirectFeedback(params.force_scale), commands)


def coupling_control(coupling: str) -> SideControl:
    """How the live safety layer guards a robot site of ``coupling`` (any system's): the wave
    site keeps its own control step, each forward wave a command to hold the robot (a wave
    carries no position); the two-port site keeps its own (its command carries the drift);
    the others track the commanded position behind the layer."""
    if coupling == "wave":
        return SideControl(True, (WaveForward,))
    return SideControl(coupling == "tdpa2")
