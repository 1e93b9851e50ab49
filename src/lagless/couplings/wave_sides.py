"""The two sides of wave-variable teleoperation with perceptual deadband coding (``xu_wave``).

The comparator of the point-cloud MMT paper's Table IV, "LCWV - Weber-inspired deadband"
(its ref. [42], Vittorias et al., World Haptics 2009): direct bilateral teleoperation whose
link carries wave variables (:mod:`lagless.couplings.wave`) instead of
positions and forces, each direction deadband coded (:mod:`lagless.codecs.deadband`) on the wave variable
computed locally, at the sender, every 1 ms tick; the receiver holds the last value it received.

* :class:`WaveLocalSide` (master): every tick, takes the newest backward wave, low-pass
  filters it (:class:`~lagless.couplings.wave.WaveFilter`) into v_m,
  computes from the device velocity the force to display and the forward wave u_m, and sends u_m when it
  leaves the deadband (:class:`WaveForward`).
* :class:`WaveRemoteSide` (slave): every tick, takes the newest forward wave, filters it into
  u_s, computes the slave's velocity command and force, drives the robot with its Cartesian
  PD controller towards the integrated velocity command, and sends the returning wave v_s
  when it leaves the deadband (:class:`WaveBackward`).

Scaling: the wave ports are on the robot's scale. The master port's velocity is the device
velocity times ``position_scale`` s, and the device displays ``force_scale`` κ times the
force of the master port. The device port's power is then κ/s times the master wave port's:
a positive factor, so the device port is passive whenever the wave port is. The wave
impedance b is therefore in robot units; the device feels the damping κ s b.

Passivity: the wave transformation, the delay, the filters, the PD-controlled slave and the
matching damper are each passive. The deadband's hold is not: between two samples the
receiver's value may exceed the sender's wave by up to the Weber fraction, which adds energy
to the channel. Each side sums that energy in ``hold_energy`` (the scenario reports it).

Simplifications: the wave is sampled at the 1 kHz tick and held between samples (no
interpolation); the slave's force limit is not fed back into the wave (the force the wave
assumes is the unclipped PD force: the limit, 20 N, is far above this task's forces); the
device's peak-force saturation is likewise outside the wave.
"""

from __future__ import annotations

import math

import numpy as np

from lagless.clock import TICK, Rate
from lagless.codecs.deadband import DeadbandCoder
from lagless.control import CartesianController
from lagless.couplings.wave import (
    Impedance,
    WaveFilter,
    check_impedance,
    master_port,
    slave_pd_port,
    slave_port,
)
from lagless.errors import ConfigError
from lagless.link import Endpoint
from lagless.local import LocalSide, released
from lagless.messages import NewestOnly, Packet, WaveBackward, WaveForward
from lagless.operators.device import HapticDevice
from lagless.safety.side import Actuated
from lagless.sensors import Encoders, ForceSensor
from lagless.world import World

__all__ = ["WAVE_FORCES", "WaveLocalSide", "WaveMaster", "WaveRemoteSide"]

WAVE_FORCES = ("controller", "sensor")
"""Which force the slave returns in its wave: its PD controller's, or its force sensor's."""


class WaveMaster:
    """The master's wave port, as the local side's :class:`~lagless.local.Feedback`.

    impedance: wave impedance b [N·s/m] (robot scale); position_scale: robot displacement per
    device displacement s [-]; force_scale: displayed force per master-port force κ [-];
    wave_filter: the low-pass filter of the received wave. The received wave is held until a
    newer one arrives (older packets are ignored); the filter runs every tick on what is held.
    """

    renders_model = False  # the wave force is the remote side's, held

    def __init__(
        self, impedance: Impedance, position_scale: float, force_scale: float, wave_filter: WaveFilter
    ) -> None:
        self.impedance = check_impedance(impedance)
        self.wave_filter = wave_filter
        if not (math.isfinite(position_scale) and position_scale > 0):
            raise ConfigError(f"position_scale must be > 0, got {position_scale!r}")
        if not (math.isfinite(force_scale) and force_scale > 0):
            raise ConfigError(f"force_scale must be > 0 (0 would cut the loop), got {force_scale!r}")
        self.position_scale = float(position_scale)
        self.force_scale = float(force_scale)
        self._waves = NewestOnly(WaveBackward)
        self.v_in = np.zeros(3)  # the held backward wave v_m [√W]
        self.u_out = np.zeros(3)  # the forward wave computed this tick, u_m [√W]
        self.port_force = np.zeros(3)  # F_m, the force of the master port [N], robot scale

    def on_packet(self, packet: Packet) -> None:
        msg = self._waves.take(packet)
        if msg is not None:
            self.v_in = np.array(msg.wave)

    def force(self, t: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        v = self.wave_filter.step_inplace(self.v_in)
        force, u = master_port(self.impedance, self.position_scale * velocity, v)
        self.port_force = np.asarray(force)
        self.u_out = np.asarray(u)
        # F_m is the master's force on the channel: the channel pushes the handle with -F_m.
        return -self.force_scale * self.port_force

    def command(self, device: HapticDevice) -> WaveForward:
        return WaveForward(tuple(self.u_out.tolist()))  # type: ignore[arg-type]


class WaveLocalSide(LocalSide):
    """The operator station of wave-variable teleoperation with a deadband on u_m.

    device: the haptic device; endpoint: this side's end of the link; master: the wave port
    (with the filter of the backward wave); coder: the deadband of the forward wave. Every
    tick: take packets, compute the force to display and u_m, and send u_m if the coder says
    so.

    hold_energy: ``∫ (|ũ_m|² - |u_m|²)/2 dt`` [J], the energy that the hold of the last sent
    value ũ_m put into the channel beyond the wave u_m that the port computed (negative:
    taken out). The deadband can make the channel active by at most this much.
    """

    def __init__(
        self, device: HapticDevice, endpoint: Endpoint, master: WaveMaster, coder: DeadbandCoder
    ) -> None:
        super().__init__(device, endpoint, master, Rate(1))
        self.master = master
        self.coder = coder
        self.hold_energy = 0.0

    def step(self, tick: int, t: float) -> None:
        """One haptic tick at time ``t`` [s]."""
        master = self.master
        packets = self.endpoint.receive(t)
        for packet in packets:
            master.on_packet(packet)
        self.motor_force = self.shown(
            t, bool(packets), master.force(t, self.device.position, self.device.velocity)
        )
        u = master.u_out
        if not self.device.enabled:  # the deadman released (a console): the robot side holds
            self.endpoint.send(released(self.device), t)
        elif self.coder.update_inplace(u):
            self.endpoint.send(master.command(self.device), t)
        held = self.coder.last
        self.hold_energy += 0.5 * (float(held @ held) - float(u @ u)) * TICK


class WaveRemoteSide:
    """The robot site of wave-variable teleoperation with a deadband on v_s.

    world: the simulated world (only its actuators are driven from here); endpoint: this
    side's end of the link; controller: the robot's Cartesian PD controller; force_sensor,
    encoders: the robot's sensors; impedance: wave impedance b [N·s/m]; matching: the damper
    b_m in parallel at the slave port [N·s/m] (0 or b; see :mod:`lagless.couplings.wave`);
    coder: the deadband of the backward wave; wave_filter: the filter of the forward wave;
    wave_force: the force F_s of the slave port, ``"controller"`` (the PD force, Niemeyer &
    Slotine's choice: the slave side is then passive by construction) or ``"sensor"`` (minus
    the force sensor's last reading, the force the tool pushes the environment with; its
    noise enters the wave, and the slave side is passive only as far as the robot tracks its
    velocity command).

    The position command x_sd is the integral of the velocity command ẋ_sd, started at the
    tool's position at construction (the device origin maps there).
    hold_energy: as :attr:`WaveLocalSide.hold_energy`, for v_s [J].
    home, position_scale: where the device origin maps [m], world frame (default: the tool's
    position at construction), and the robot displacement per device displacement; what
    a safety layer needs to read the operator's positions.
    """

    def __init__(
        self,
        world: World,
        endpoint: Endpoint,
        controller: CartesianController,
        force_sensor: ForceSensor,
        encoders: Encoders,
        impedance: Impedance,
        matching: Impedance,
        coder: DeadbandCoder,
        wave_filter: WaveFilter,
        wave_force: str = "controller",
        home: np.ndarray | None = None,
        position_scale: float = 1.0,
    ) -> None:
        if wave_force not in WAVE_FORCES:
            raise ConfigError(f"wave_force must be one of {', '.join(WAVE_FORCES)}, got {wave_force!r}")
        if not (np.isfinite(matching).all() and (np.asarray(matching) >= 0).all()):
            raise ConfigError(f"matching must be a damping >= 0 N·s/m, got {matching!r}")
        self.world = world
        self.drives: Actuated = world  # the Cartesian drives (a safety layer may stand between)
        self.endpoint = endpoint
        self.controller = controller
        self.force_sensor = force_sensor
        self.encoders = encoders
        self.impedance = check_impedance(impedance)
        self.matching = matching if isinstance(matching, int | float) else np.array(matching, dtype=float)
        self.coder = coder
        self.wave_filter = wave_filter
        self.wave_force = wave_force
        self._stiffness = controller.gains.stiffness
        self._damping = controller.gains.damping
        self._waves = NewestOnly(WaveForward)
        self.position, self.velocity = encoders.read()
        self.measured_force = np.zeros(3)
        self.u_in = np.zeros(3)  # the held forward wave u_s [√W]
        self.v_out = np.zeros(3)  # the backward wave computed this tick, v_s [√W]
        self.command_position = self.position.copy()  # x_sd [m], world frame
        self.home = self.position.copy() if home is None else np.asarray(home, dtype=float)
        self.position_scale = position_scale
        self.command_velocity = np.zeros(3)  # ẋ_sd [m/s]
        self.port_force = np.zeros(3)  # F_s [N]
        self.hold_energy = 0.0

    def commanded(self) -> np.ndarray:
        """The position the robot is driven to now [m], world frame (x_sd)."""
        return self.command_position.copy()

    def calibrate(self) -> None:
        """Tare the force sensor; call it with the robot at rest in free space."""
        self.force_sensor.tare()

    def control(self, tick: int, t: float) -> None:
        """Before the physics step at ``t`` [s]: take waves, drive the robot, send v_s."""
        for packet in self.endpoint.receive(t):
            msg = self._waves.take(packet)
            if msg is not None:
                self.u_in = np.array(msg.wave)
        b, u = self.impedance, self.wave_filter.step_inplace(self.u_in)
        if self.wave_force == "controller":
            error = self.command_position - self.position
            command, force, v = slave_pd_port(
                b, u, self._stiffness, self._damping, error, self.velocity, self.matching
            )
        else:
            force = -self.measured_force
            command, v = slave_port(b, u, force, self.matching)
        self.command_velocity = np.asarray(command)
        self.port_force = np.asarray(force)
        self.v_out = np.asarray(v)
        self.drives.apply_actuator_forces(
            self.controller.force(self.command_position, self.command_velocity, self.position, self.velocity)
        )
        if self.coder.update_inplace(self.v_out):
            self.endpoint.send(WaveBackward(tuple(self.v_out.tolist())), t)  # type: ignore[arg-type]
        held = self.coder.last
        self.hold_energy += 0.5 * (float(held @ held) - float(self.v_out @ self.v_out)) * TICK
        # x_sd(t + dt) = x_sd(t) + dt ẋ_sd(t): the velocity command integrated (explicit Euler)
        self.command_position = self.command_position + TICK * self.command_velocity

    def sense(self, tick: int, t: float) -> None:
        """After the physics step: read the encoders and the force sensor."""
        self.position, self.velocity = self.encoders.read()
        self.measured_force = self.force_sensor.read()
