"""Scenario ``xu_wave``: the wave-variable comparator of the point-cloud MMT paper's Table IV.

"LCWV - Weber-inspired deadband" (the paper's ref. [42]: Vittorias, Kammerl, Hirche and
Steinbach, "Perceptual coding of haptic data in time-delayed teleoperation", World Haptics
2009): direct bilateral teleoperation through wave variables (Niemeyer & Slotine), which keep
the delayed loop passive, with a perceptual deadband (Weber fraction 10 %) on the locally
computed wave variables in both directions. The paper reports 245 packets/s for it (at a
30 ms round trip in [42]) against 103 packets/s for its point-cloud MMT.

The task is that of ``xu_exploration``: the simulated operator (:class:`ContourOperator`)
follows :func:`~lagless.systems.pointcloud.plan.exploration_plan` on an Omega.6 mapped onto the
book-and-plank scene by ``MAP_ORIGIN`` and ``POSITION_SCALE``: it presses on the book at A,
slides over the book's edge onto the sloped plank, holds, and leaves at B. The sides are in
:mod:`lagless.couplings.wave_sides`, its two halves in
:mod:`lagless.systems.pointcloud.wave_halves`; the result (metrics, figures) in
:mod:`lagless.systems.pointcloud.wave_report`.

Choices (measured on this task at 1 s round trip; see ``lagless params xu_wave``):

* A wave channel of one-way delay T feels like a spring b/T: pressing with F needs the
  master to travel T F / b (robot scale) beyond the slave. Along z, the surfaces' normal,
  b = 150 N·s/m keeps that to 1.3 cm at 4 N, within the operator's reach.
* Along x and y the device feels the damping κ s b. The simulated operator reads the surface
  normal from the direction of the force it feels (one reaction time late) and pushes along
  it; with b much above 10 N·s/m along the surface (a drag of 20 N·s/m at the device) it
  takes the drag for the surface, and its regulation oscillates at about 1 / reaction time
  (6 Hz). Hence a diagonal impedance, b = 10 N·s/m along x and y (a diagonal impedance is as
  passive as a scalar one); a scalar b fails one way or the other on this task.
* Impedance matching at the slave (on): without it the robot overshoots and rings with a
  period of twice the round trip.
* A 2 Hz low-pass filter on each received wave (passive, Niemeyer & Slotine): it stops the
  robot's inertia from being echoed back to the operator a round trip later.
* The slave's wave carries the force its sensor measures, as a real slave's would (in
  [42] the slave's wave is built from the measured force); ``wave_force = controller`` uses
  its PD controller's force instead (noise-free in simulation, so far fewer packets).

Other couplings on the same path (``--set coupling=NAME``): ``direct`` position-force,
``tdpa1`` and ``tdpa2`` (the one-port and two-port passivity controllers) and ``deadband``
(the perceptual deadband), with the sides of :mod:`lagless.couplings.position_sides` that
``direct``'s wall uses too; model mediation on this path is ``xu_exploration``.

Simplification: the robot starts at the tool position that the device origin maps to
(``MAP_ORIGIN``), at rest, as after a homing move; the world is placed there before the run.
"""

from __future__ import annotations

from dataclasses import dataclass

from lagless.clock import Rate
from lagless.config import check, group, param
from lagless.couplings.position_sides import POSITION_COUPLINGS, DeadbandParams, coupling_control
from lagless.couplings.tdpa import TdpaParams
from lagless.couplings.tdpa2 import TwoPortParams
from lagless.couplings.wave_sides import WAVE_FORCES
from lagless.operators import DEVICE_PRESETS, OperatorParams
from lagless.results import RunResult
from lagless.run import Plan, SideControl, run_plan, symmetric_channels
from lagless.scenarios.base import ProgressFn
from lagless.systems.pointcloud.wave_halves import (
    WaveLocalHalf,
    WaveRemoteHalf,
    wave_capabilities,
    wave_streams,
)
from lagless.systems.pointcloud.wave_report import (
    wave_joint_metrics,
    wave_local_metrics,
    wave_remote_metrics,
    xu_wave_result,
)
from lagless.systems.pointcloud.world import BookPlankParams

__all__ = ["BOOK_COUPLINGS", "XuWave", "XuWaveConfig", "side_control", "wave_plan"]

BOOK_COUPLINGS = ("wave", *POSITION_COUPLINGS)
"""The bilateral couplings ``xu_wave`` runs with (``--set coupling=NAME``); model mediation on
the same path is the point-cloud system itself, ``xu_exploration``."""


@dataclass(frozen=True)
class XuWaveConfig:
    """Parameters of the ``xu_wave`` scenario (see ``lagless params xu_wave``)."""

    coupling: str = param(
        "wave",
        "-",
        "bilateral coupling: wave variables with deadband coding, direct position-force, the one-port "
        "(tdpa1) or two-port (tdpa2) passivity controller, or the perceptual deadband",
        choices=BOOK_COUPLINGS,
    )
    delay: float = param(
        1.0, "s", "round-trip delay, split equally between the directions", low=0.0, high=10.0
    )
    duration: float = param(16.0, "s", "simulated duration (the plan takes 15.5 s)", low=0.01, high=3600.0)
    jitter: float = param(0.0, "s", "delay jitter (normal std) in each direction", low=0.0, high=1.0)
    loss: float = param(0.0, "-", "packet loss probability in each direction", low=0.0, high=1.0)
    device: str = param("omega6", "-", "haptic device preset", choices=tuple(DEVICE_PRESETS))
    wave_impedance: float = param(
        150.0,
        "N·s/m",
        "wave impedance b along z (the surfaces' normal), on the robot's scale",
        low=0.01,
        high=1e4,
    )
    wave_impedance_xy: float = param(
        10.0, "N·s/m", "wave impedance b along x and y (along the surfaces)", low=0.01, high=1e4
    )
    impedance_matching: bool = param(
        True, "-", "a damper b in parallel at the slave port, so free-space waves are not reflected"
    )
    wave_force: str = param(
        "sensor", "-", "force of the slave port: its sensor's or its PD controller's", choices=WAVE_FORCES
    )
    wave_filter: float = param(
        2.0, "Hz", "cutoff of the low-pass filter of each received wave (0: none)", low=0.0, high=500.0
    )
    weber: float = param(
        0.1, "-", "Weber fraction k of the deadband on each direction's wave", low=0.0, high=0.99
    )
    deadband_floor: float = param(
        0.0,
        "N",
        "absolute deadband floor, as the force change it stands for (wave floor = value / sqrt(2 b_z))",
        low=0.0,
        high=10.0,
    )
    force_scale: float = param(1.0, "-", "displayed force per master-port force", low=0.01, high=10.0)
    press_force: float = param(4.0, "N", "force the operator aims for while pressing", low=0.1, high=20.0)
    robot_stiffness: float = param(1500.0, "N/m", "robot position-control stiffness", low=1.0, high=1e5)
    robot_damping: float = param(40.0, "N·s/m", "robot position-control damping", low=0.0, high=1e4)
    force_noise: float = param(0.02, "N", "force sensor noise (std per axis)", low=0.0, high=10.0)
    encoder_resolution: float = param(1e-6, "m", "robot encoder resolution", low=1e-9, high=1e-2)
    contact_threshold: float = param(
        0.3, "N", "measured force above which the slave counts as in contact", low=0.01, high=10.0
    )
    energy_tolerance: float = param(
        0.05, "J", "energy the operator's port may generate and still count as stable", low=0.0, high=100.0
    )
    command_rate: float = param(
        1000.0,
        "Hz",
        "rate of operator commands, position-forward couplings (1000/n Hz)",
        low=1.0,
        high=1000.0,
    )
    state_rate: float = param(
        1000.0, "Hz", "rate of robot states, position-forward couplings (1000/n Hz)", low=1.0, high=1000.0
    )
    operator: OperatorParams = group(OperatorParams)
    scene: BookPlankParams = group(BookPlankParams)
    tdpa: TdpaParams = group(TdpaParams)
    tdpa2: TwoPortParams = group(TwoPortParams)
    deadband: DeadbandParams = group(DeadbandParams)

    def __post_init__(self) -> None:
        check(self)
        Rate.from_hz(self.command_rate)
        Rate.from_hz(self.state_rate)


def side_control(config: XuWaveConfig) -> SideControl:
    """How the live safety layer guards the robot site
    (:func:`~lagless.couplings.position_sides.coupling_control`)."""
    return coupling_control(config.coupling)


def wave_plan() -> Plan:
    """The plan of ``xu_wave``: its two halves over a link, and its metrics."""
    return Plan(
        name="xu_wave",
        streams=wave_streams,
        link_configs=symmetric_channels,
        build_remote=lambda config, endpoint, rngs, live: WaveRemoteHalf(config, endpoint, *rngs),
        build_local=lambda config, endpoint, rngs, live: WaveLocalHalf(config, endpoint),
        capabilities=wave_capabilities,
        remote_metrics=wave_remote_metrics,
        local_metrics=wave_local_metrics,
        joint_metrics=wave_joint_metrics,
        result=xu_wave_result,
        control=side_control,
    )


class XuWave:
    """Wave-variable teleoperation with deadband coding on the book-and-plank exploration."""

    name = "xu_wave"
    description = (
        "wave variables + 10 % Weber deadband on the book-and-plank exploration (Table IV), "
        "or another classic coupling"
    )

    def default_config(self) -> XuWaveConfig:
        return XuWaveConfig()

    def plan(self) -> Plan:
        return wave_plan()

    def run(
        self,
        config: XuWaveConfig,
        *,
        seed: int = 0,
        on_progress: ProgressFn | None = None,
        profile: bool = False,
    ) -> RunResult:
        return run_plan(wave_plan(), config, seed=seed, on_progress=on_progress, profile=profile)
