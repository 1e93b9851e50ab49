"""Which sides ``direct`` builds for each coupling (``--set coupling=NAME``), with the same
operator, device, robot, wall and link.

===========  ===============================================  ===================================
coupling     the operator's side                              the robot's side
===========  ===============================================  ===================================
direct       the newest measured force, held                  tracks the newest position
wave         the wave port (:mod:`lagless.couplings.wave`)    the wave port, matched, PD-driven
tdpa1        direct, through the one-port passivity           as direct
             controller (:mod:`lagless.couplings.tdpa`)
tdpa2        direct, through the two-port master controller   the slave controller on the
             (:mod:`lagless.couplings.tdpa2`)                 velocity command, drifting
deadband     direct, a command only past the deadband         a state only past the deadband
mmt          the local wall model                             tracks the position, fits the wall
             (:mod:`lagless.systems.direct.wall_model`)       and sends it when it changed
===========  ===============================================  ===================================
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lagless.clock import TICK, Rate
from lagless.codecs.deadband import DeadbandCoder
from lagless.control import CartesianController
from lagless.couplings.tdpa import PassiveFeedback
from lagless.couplings.wave import WaveFilter
from lagless.couplings.wave_sides import WaveLocalSide, WaveMaster, WaveRemoteSide
from lagless.link import Endpoint
from lagless.local import DirectFeedback, LocalSide
from lagless.messages import WaveForward
from lagless.operators import HapticDevice
from lagless.run import SideControl
from lagless.sensors import Encoders, ForceSensor
from lagless.systems.direct.coupled_sides import (
    DeadbandLocalSide,
    DeadbandRemoteSide,
    TwoPortFeedback,
    TwoPortLocalSide,
    TwoPortRemoteSide,
)
from lagless.systems.direct.remote import RemoteSide
from lagless.systems.direct.wall_model import WallFeedback, WallModel, WallModelRemoteSide
from lagless.systems.direct.world import WallParams
from lagless.world import World

if TYPE_CHECKING:
    from lagless.systems.direct.scenario import DirectConfig

__all__ = ["RobotSide", "commanded_position", "local_side", "robot_side", "side_control"]

RobotSide = RemoteSide | WaveRemoteSide
"""A robot site of ``direct``: a position-tracking one, or the wave port's."""


def _outward(config: DirectConfig) -> tuple[float, float, float]:
    """The declared wall's outward normal: against the task's normal, which points in."""
    nx, ny, nz = config.task.normal
    return (-nx, -ny, -nz)


def side_control(config: DirectConfig) -> SideControl:
    """How the live safety layer guards the robot site: the wave and two-port sites keep their
    own control step (a wave drives the wave site without a position)."""
    if config.coupling == "wave":
        return SideControl(True, (WaveForward,))
    return SideControl(config.coupling == "tdpa2")


def robot_side(
    config: DirectConfig,
    world: World,
    endpoint: Endpoint,
    controller: CartesianController,
    force_sensor: ForceSensor,
    encoders: Encoders,
) -> RobotSide:
    """The robot site of ``config.coupling`` (module table)."""
    coupling = config.coupling
    if coupling == "wave":
        b = config.wave.impedance
        return WaveRemoteSide(
            world,
            endpoint,
            controller,
            force_sensor,
            encoders,
            b,
            b if config.wave.matching else 0.0,
            DeadbandCoder(0.0),  # every change of the wave is sent
            WaveFilter(config.wave.wave_filter, TICK),
            config.wave.wave_force,
            home=world.home,
        )
    site = (world, endpoint, controller, force_sensor, encoders, Rate.from_hz(config.state_rate), world.home)
    if coupling == "tdpa2":
        return TwoPortRemoteSide(*site, period=TICK, params=config.tdpa2)
    if coupling == "deadband":
        band = config.deadband
        return DeadbandRemoteSide(*site, coder=DeadbandCoder(band.weber, band.force_floor))
    if coupling == "mmt":
        return WallModelRemoteSide(*site, params=config.mmt, normal=_outward(config))
    return RemoteSide(*site)


def commanded_position(side: RobotSide) -> np.ndarray:
    """Where the robot site drives the tool now [m], world frame."""
    if isinstance(side, WaveRemoteSide):
        return side.command_position
    if isinstance(side, TwoPortRemoteSide):
        return side.commanded()
    return np.array(side.target_position)


def local_side(config: DirectConfig, device: HapticDevice, endpoint: Endpoint, hand_mass: float) -> LocalSide:
    """The operator's side of ``config.coupling`` (module table); ``hand_mass`` [kg] is the
    hand's share of the moving mass at the handle."""
    coupling = config.coupling
    moving = device.params.mass + hand_mass
    peak = device.params.max_force
    commands = Rate.from_hz(config.command_rate)
    if coupling == "wave":
        b = config.wave.impedance
        master = WaveMaster(b, 1.0, config.force_scale, WaveFilter(config.wave.wave_filter, TICK))
        return WaveLocalSide(device, endpoint, master, DeadbandCoder(0.0))
    if coupling == "tdpa1":
        feedback = PassiveFeedback(DirectFeedback(config.force_scale), TICK, config.tdpa, peak, moving)
        return LocalSide(device, endpoint, feedback, commands)
    if coupling == "tdpa2":
        params = config.tdpa2
        two_port = TwoPortFeedback(config.force_scale, TICK, moving, peak, params)
        return TwoPortLocalSide(device, endpoint, two_port, commands, Rate.from_hz(params.report_rate))
    if coupling == "deadband":
        return DeadbandLocalSide(device, endpoint, config.deadband, config.force_scale)
    if coupling == "mmt":
        # the face as the tool's centre meets it: the declared wall less the tool's radius
        face = config.wall_distance - WallParams().tool_radius + config.mmt.declared_error
        declared = WallModel(_outward(config), face, config.mmt.k0)
        return LocalSide(device, endpoint, WallFeedback(declared, config.mmt), commands)
    return LocalSide(device, endpoint, DirectFeedback(config.force_scale), commands)
