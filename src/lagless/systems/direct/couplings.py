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

The position-forward ones (direct, tdpa1, tdpa2, deadband) are built by
:mod:`lagless.couplings.position_sides`, which the point-cloud system's book and plank shares.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from lagless.clock import TICK, Rate
from lagless.codecs.deadband import DeadbandCoder
from lagless.config import check, param
from lagless.control import CartesianController
from lagless.couplings.position_sides import (
    PositionCouplingParams,
    coupling_control,
    position_local_side,
    position_robot_side,
)
from lagless.couplings.wave import WaveFilter
from lagless.couplings.wave_sides import WAVE_FORCES, WaveLocalSide, WaveMaster, WaveRemoteSide
from lagless.link import Endpoint
from lagless.local import LocalSide
from lagless.operators import HapticDevice
from lagless.remote import RemoteSide
from lagless.run import SideControl
from lagless.sensors import Encoders, ForceSensor
from lagless.systems.direct.wall_model import WallFeedback, WallModel, WallModelRemoteSide
from lagless.systems.direct.world import WallParams
from lagless.world import World

if TYPE_CHECKING:
    from lagless.systems.direct.scenario import DirectConfig

__all__ = ["DirectWaveParams", "RobotSide", "local_side", "robot_side", "side_control"]


@dataclass(frozen=True)
class DirectWaveParams:
    """Wave variables on ``direct`` (:mod:`lagless.couplings.wave`, Niemeyer and Slotine)."""

    impedance: float = param(
        20.0,
        "N·s/m",
        "wave impedance b (a channel of one-way delay T feels like a spring b/T)",
        low=0.01,
        high=1e4,
    )
    matching: bool = param(True, "-", "a damper b in parallel at the robot's port (no reflected waves)")
    wave_filter: float = param(
        0.0, "Hz", "cutoff of the low-pass filter of each received wave (0: none)", low=0.0, high=500.0
    )
    wave_force: str = param(
        "controller",
        "-",
        "force of the robot's port: its PD controller's or its sensor's",
        choices=WAVE_FORCES,
    )

    def __post_init__(self) -> None:
        check(self)


RobotSide = RemoteSide | WaveRemoteSide
"""A robot site of ``direct``: a position-tracking one, or the wave port's."""


def _outward(config: DirectConfig) -> tuple[float, float, float]:
    """The declared wall's outward normal: against the task's normal, which points in."""
    nx, ny, nz = config.task.normal
    return (-nx, -ny, -nz)


def side_control(config: DirectConfig) -> SideControl:
    """How the live safety layer guards the robot site
    (:func:`~lagless.couplings.position_sides.coupling_control`)."""
    return coupling_control(config.coupling)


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
    if coupling == "mmt":
        site = (
            world,
            endpoint,
            controller,
            force_sensor,
            encoders,
            Rate.from_hz(config.state_rate),
            world.home,
        )
        return WallModelRemoteSide(*site, params=config.mmt, normal=_outward(config))
    return position_robot_side(
        PositionCouplingParams.of(config),
        world,
        endpoint,
        controller,
        force_sensor,
        encoders,
        period=TICK,
        home=world.home,
    )


def local_side(config: DirectConfig, device: HapticDevice, endpoint: Endpoint, hand_mass: float) -> LocalSide:
    """The operator's side of ``config.coupling`` (module table); ``hand_mass`` [kg] is the
    hand's share of the moving mass at the handle."""
    coupling = config.coupling
    if coupling == "wave":
        b = config.wave.impedance
        master = WaveMaster(b, 1.0, config.force_scale, WaveFilter(config.wave.wave_filter, TICK))
        return WaveLocalSide(device, endpoint, master, DeadbandCoder(0.0))
    if coupling == "mmt":
        # the face as the tool's centre meets it: the declared wall less the tool's radius
        face = config.wall_distance - WallParams().tool_radius + config.mmt.declared_error
        declared = WallModel(_outward(config), face, config.mmt.k0)
        return LocalSide(
            device, endpoint, WallFeedback(declared, config.mmt), Rate.from_hz(config.command_rate)
        )
    return position_local_side(PositionCouplingParams.of(config), device, endpoint, hand_mass, TICK)
