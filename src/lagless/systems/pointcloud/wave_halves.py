"""The two halves of ``xu_wave``: the robot site and the operator's site of wave-variable
teleoperation with deadband coding, or of another classic coupling (``coupling``).

The simulated run composes both over a simulated link (:func:`~lagless.run.run_plan`); a
live run (``lagless serve remote|local xu_wave``) builds one of them on each machine. The
wave side keeps its own control step behind the safety layer: a forward wave carries no
position, so each one counts there as a command to stay where the robot is
(:class:`~lagless.safety.SafeCommandedSide`'s ``drive_messages``).

* :class:`WaveRemoteHalf`: the book-and-plank world with the tool placed at ``MAP_ORIGIN``,
  the robot's force sensor and encoders, and
  :class:`~lagless.couplings.wave_sides.WaveRemoteSide` (``coupling=wave``) or the
  coupling's robot site from :func:`~lagless.couplings.position_sides.position_robot_side`.
* :class:`WaveLocalHalf`: the contour-following operator (the ``xu_exploration`` plan), the
  haptic device and :class:`~lagless.couplings.wave_sides.WaveLocalSide` or the coupling's
  operator's side from :func:`~lagless.couplings.position_sides.position_local_side`.

Each records its own series, the packets it sent so far (and, with waves, its deadband's
hold energy) included, so that the metrics come from the series alone
(:mod:`lagless.systems.pointcloud.wave_report`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from lagless.clock import TICK, Scheduler, StepFn
from lagless.codecs.deadband import DeadbandCoder
from lagless.control import CartesianController, CartesianGains
from lagless.couplings.position_sides import PositionCouplingParams, position_local_side, position_robot_side
from lagless.couplings.wave import WaveFilter
from lagless.couplings.wave_sides import WaveLocalSide, WaveMaster, WaveRemoteSide
from lagless.link import Capabilities, Endpoint
from lagless.local import LocalSide
from lagless.operators import ContourOperator, HapticDevice, device_preset
from lagless.remote import RemoteSide
from lagless.run import HalfDefaults, Streams, schedule_robot_site
from lagless.scenarios.loop import OperatorLoop
from lagless.sensors import Encoders, ForceSensor
from lagless.systems.pointcloud.plan import MAP_ORIGIN, POSITION_SCALE, exploration_plan
from lagless.systems.pointcloud.sides import WORKSPACE
from lagless.systems.pointcloud.world import build_book_plank_world, place_tool

if TYPE_CHECKING:
    from lagless.systems.pointcloud.wave_comparator import XuWaveConfig

__all__ = ["WaveLocalHalf", "WaveRemoteHalf", "position_params", "wave_capabilities", "wave_streams"]


def wave_streams(seed: int) -> Streams:
    """The streams of a run with ``seed``: the seed's children 0 (the link's) and 1 (the
    force sensor's noise)."""
    link_rng, sensor_rng = np.random.default_rng(seed).spawn(2)
    return Streams(link_rng, (sensor_rng,))


def wave_capabilities(config: XuWaveConfig, side: str) -> Capabilities:
    """What ``side``'s device can do: the operator's haptic device, or the robot (three
    slides, their travel, the drive rating, the position stiffness)."""
    if side == "local":
        return device_preset(config.device).capabilities()
    return Capabilities(3, WORKSPACE, config.scene.force_limit, config.robot_stiffness)


def _impedance(config: XuWaveConfig) -> np.ndarray:
    """The diagonal wave impedance b (x, y, z) [N·s/m]."""
    return np.array((config.wave_impedance_xy, config.wave_impedance_xy, config.wave_impedance))


def _deadband(config: XuWaveConfig) -> DeadbandCoder:
    """One direction's deadband coder. Its force floor as a wave [√W]; simplification: the
    deadband acts on the 3-D wave's norm, so it has one floor, converted with the z (normal)
    impedance."""
    floor = config.deadband_floor / math.sqrt(2.0 * config.wave_impedance)
    return DeadbandCoder(config.weber, floor)


def position_params(config: XuWaveConfig) -> PositionCouplingParams:
    """The position-forward couplings' parameters from ``config``; the two-port's energy
    reports are converted by ``force_scale / POSITION_SCALE`` (the robot moves twice the
    handle under the same force, so it does twice the work)."""
    return PositionCouplingParams.of(config, energy_scale=config.force_scale / POSITION_SCALE)


class WaveRemoteHalf(HalfDefaults):
    """The robot site of ``xu_wave`` (see the module notes).

    config: the scenario's parameters
    endpoint: the remote side's end of the link
    sensor_rng: the generator of the force sensor's noise

    The force sensor is tared at construction, with the tool at rest in free space.
    """

    layout: dict[str, int]
    """The recorded series and their widths: positions in the world frame while recording,
    made relative to ``MAP_ORIGIN`` by :meth:`finish`; ``sent_backward`` the packets sent so
    far; with ``coupling=wave`` also ``wave_backward`` and ``hold_energy_backward``, the
    deadband's hold energy so far [J]."""

    def __init__(self, config: XuWaveConfig, endpoint: Endpoint, sensor_rng: np.random.Generator) -> None:
        scene = config.scene
        self.world = world = build_book_plank_world(scene)
        place_tool(world, MAP_ORIGIN)
        gains = CartesianGains(
            stiffness=config.robot_stiffness,
            damping=config.robot_damping,
            mass=scene.tool_mass,
            force_limit=scene.force_limit,
        )
        parts = (
            world,
            endpoint,
            CartesianController(gains),
            ForceSensor(world.tool_force_raw, config.force_noise, sensor_rng),
            Encoders(world, config.encoder_resolution),
        )
        self.remote: WaveRemoteSide | RemoteSide
        if config.coupling == "wave":
            b = _impedance(config)
            self.remote = WaveRemoteSide(
                *parts,
                b.copy(),
                b.copy() if config.impedance_matching else 0.0,
                _deadband(config),
                WaveFilter(config.wave_filter, TICK),
                config.wave_force,
                home=MAP_ORIGIN,
                position_scale=POSITION_SCALE,
            )
        else:
            params = position_params(config)
            self.remote = position_robot_side(
                params, *parts, period=TICK, home=MAP_ORIGIN, position_scale=POSITION_SCALE
            )
        self.remote.calibrate()
        self._endpoint = endpoint
        self.layout = {"robot_position": 3, "robot_command": 3, "measured_force": 3, "contact_force": 3}
        self.layout["sent_backward"] = 1
        if isinstance(self.remote, WaveRemoteSide):
            self.layout |= {"wave_backward": 3, "hold_energy_backward": 1}

    def schedule(self, scheduler: Scheduler, control: StepFn | None = None) -> None:
        """The robot site's components (:func:`~lagless.run.schedule_robot_site`)."""
        schedule_robot_site(scheduler, self.remote, self.world, control)

    def row(self) -> list[float]:
        """This tick's values of :attr:`layout`."""
        remote, world = self.remote, self.world
        row = [
            *world.tool_position().tolist(),
            *remote.commanded().tolist(),
            *remote.measured_force.tolist(),
            *world.contact_force().tolist(),
            float(self._endpoint.stats_out.sent_packets),
        ]
        if isinstance(remote, WaveRemoteSide):
            row += [*remote.v_out.tolist(), remote.hold_energy]
        return row

    def finish(self, series: dict[str, np.ndarray]) -> None:
        """Make the robot's positions relative to ``MAP_ORIGIN``, in place."""
        series["robot_position"] -= MAP_ORIGIN
        series["robot_command"] -= MAP_ORIGIN


class WaveLocalHalf(HalfDefaults):
    """The operator's site of ``xu_wave`` (see the module notes).

    config: the scenario's parameters
    endpoint: the local side's end of the link
    """

    layout: dict[str, int]
    """The recorded series and their widths; ``sent_forward`` is the packets sent so far,
    ``segment`` the plan's waypoint the operator is heading for; with ``coupling=wave`` also
    ``wave_forward`` and ``hold_energy_forward``, the deadband's hold energy so far [J]."""

    def __init__(self, config: XuWaveConfig, endpoint: Endpoint) -> None:
        scene = config.scene
        self.device = HapticDevice(device_preset(config.device))
        plan = exploration_plan(config.press_force, scene.tool_radius, scene)
        self.operator = ContourOperator(config.operator, plan, TICK)
        self.local: WaveLocalSide | LocalSide
        if config.coupling == "wave":
            master = WaveMaster(
                _impedance(config), POSITION_SCALE, config.force_scale, WaveFilter(config.wave_filter, TICK)
            )
            self.local = WaveLocalSide(self.device, endpoint, master, _deadband(config))
        else:
            hand = config.operator.hand_mass
            self.local = position_local_side(position_params(config), self.device, endpoint, hand, TICK)
        self.hands = OperatorLoop(self.operator, self.local, config.operator.hand_mass)
        self._endpoint = endpoint
        self.layout = {
            "operator_position": 3,
            "operator_velocity": 3,
            "hand_target": 3,
            "hand_force": 3,
            "display_force": 3,
            "sent_forward": 1,
            "segment": 1,
        }
        if isinstance(self.local, WaveLocalSide):
            self.layout |= {"wave_forward": 3, "hold_energy_forward": 1}

    def schedule(self, scheduler: Scheduler) -> None:
        """Add "operator", "local" and "device" to ``scheduler``, at the haptic rate."""
        self.hands.add_to(scheduler)

    def row(self) -> list[float]:
        """This tick's values of :attr:`layout`."""
        device = self.device
        row = [
            *device.position.tolist(),
            *device.velocity.tolist(),
            *self.operator.target.tolist(),
            *self.hands.hand_force.tolist(),
            *device.force.tolist(),
            float(self._endpoint.stats_out.sent_packets),
            float(self.operator.segment),
        ]
        if isinstance(self.local, WaveLocalSide):
            row += [*self.local.master.u_out.tolist(), self.local.hold_energy]
        return row
