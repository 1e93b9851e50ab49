"""Scenario ``direct``: classic position-forward, force-back bilateral teleoperation.

The operator moves the device; its position goes over the link to the remote robot,
which tracks it and touches a wall; the measured force comes back and the device
displays it. With no delay the loop is stable. With a round-trip delay of a few hundred
milliseconds against a stiff wall it generates energy at the operator's port and
oscillates with growing amplitude: the baseline that model mediation is measured
against.

The scenario is composed of two halves that share only the link's endpoints:
:class:`DirectRemoteHalf` (the wall world and the robot site) and :class:`DirectLocalHalf`
(the simulated operator, the device and the operator station). A simulated run puts both
into one scheduler over a :class:`~lagless.link.SimulatedLink`; a live run
(:mod:`lagless.live`) builds each half in its own process, with the same functions, over a
network link.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from lagless.clock import TICK, Rate, Scheduler, StepFn
from lagless.config import as_dict, check, group, param
from lagless.control import CartesianController, CartesianGains
from lagless.couplings.position_sides import DeadbandParams, DeadbandRemoteSide
from lagless.couplings.tdpa import TdpaParams
from lagless.couplings.tdpa2 import TwoPortParams
from lagless.link import Capabilities, Endpoint
from lagless.metrics import operator_port_metrics, rms
from lagless.operators import (
    DEVICE_PRESETS,
    HapticDevice,
    OperatorParams,
    Phase,
    SimulatedOperator,
    WallTask,
    device_preset,
)
from lagless.results import FigureSpec, MetricValue, Panel, RunResult, XYFigure, narrowed
from lagless.run import HalfDefaults, Plan, Streams, run_plan, schedule_robot_site, symmetric_channels
from lagless.scenarios.base import ProgressFn
from lagless.scenarios.loop import OperatorLoop
from lagless.sensors import Encoders, ForceSensor
from lagless.systems.direct.couplings import (
    DirectWaveParams,
    RobotSide,
    local_side,
    robot_side,
    side_control,
)
from lagless.systems.direct.wall_model import WallModelParams
from lagless.systems.direct.world import JOINT_RANGE, WallParams, build_wall_world
from lagless.world import World

__all__ = [
    "DirectConfig",
    "DirectLocalHalf",
    "DirectRemoteHalf",
    "DirectScenario",
    "direct_capabilities",
    "direct_plan",
    "direct_result",
    "direct_streams",
    "operator_metrics",
    "robot_metrics",
    "tracking_metrics",
]


COUPLINGS = ("direct", "wave", "tdpa1", "tdpa2", "deadband", "mmt")
"""The bilateral couplings ``direct`` runs with (``--set coupling=NAME``): direct
position-force, wave variables, the one-port and the two-port passivity controllers, the
perceptual deadband, model mediation (see :mod:`lagless.systems.direct.couplings`)."""


@dataclass(frozen=True)
class DirectConfig:
    """Parameters of the ``direct`` scenario (see ``lagless params direct``)."""

    delay: float = param(
        0.0, "s", "round-trip delay, split equally between the directions", low=0.0, high=10.0
    )
    duration: float = param(8.0, "s", "simulated duration", low=0.01, high=3600.0)
    jitter: float = param(0.0, "s", "delay jitter (normal std) in each direction", low=0.0, high=1.0)
    loss: float = param(0.0, "-", "packet loss probability in each direction", low=0.0, high=1.0)
    command_rate: float = param(1000.0, "Hz", "rate of operator commands (1000/n Hz)", low=1.0, high=1000.0)
    state_rate: float = param(
        1000.0, "Hz", "rate of robot state and force packets (1000/n Hz)", low=1.0, high=1000.0
    )
    device: str = param("omega6", "-", "haptic device preset", choices=tuple(DEVICE_PRESETS))
    force_scale: float = param(1.0, "-", "displayed force per measured force", low=0.0, high=10.0)
    wall_stiffness: float = param(3000.0, "N/m", "wall contact stiffness", low=10.0, high=5e5)
    wall_damping: float = param(
        5.0,
        "N·s/m",
        "wall contact damping (at most what the tool's mass allows at 1 ms)",
        low=0.0,
        high=500.0,
    )
    wall_friction: float = param(0.3, "-", "wall Coulomb friction coefficient", low=0.0, high=2.0)
    wall_distance: float = param(
        0.05, "m", "distance from the robot's home to the wall face", low=0.02, high=0.14
    )
    robot_stiffness: float = param(1500.0, "N/m", "robot position-control stiffness", low=1.0, high=1e5)
    robot_damping: float = param(40.0, "N·s/m", "robot position-control damping", low=0.0, high=1e4)
    robot_force_limit: float = param(20.0, "N", "robot actuator force limit per axis", low=0.1, high=1000.0)
    force_noise: float = param(0.02, "N", "force sensor noise (std per axis)", low=0.0, high=10.0)
    encoder_resolution: float = param(1e-6, "m", "robot encoder resolution", low=1e-9, high=1e-2)
    energy_tolerance: float = param(
        0.05, "J", "energy the operator's port may generate and still count as stable", low=0.0, high=100.0
    )
    coupling: str = param(
        "direct",
        "-",
        "bilateral coupling: direct position-force, wave variables, the one-port (tdpa1) or two-port "
        "(tdpa2) passivity controller, the perceptual deadband, or model mediation (mmt)",
        choices=COUPLINGS,
    )
    operator: OperatorParams = group(OperatorParams)
    task: WallTask = group(WallTask)
    wave: DirectWaveParams = group(DirectWaveParams)
    tdpa: TdpaParams = group(TdpaParams)
    tdpa2: TwoPortParams = group(TwoPortParams)
    deadband: DeadbandParams = group(DeadbandParams)
    mmt: WallModelParams = group(WallModelParams)

    def __post_init__(self) -> None:
        check(self)
        Rate.from_hz(self.command_rate)
        Rate.from_hz(self.state_rate)


def direct_streams(seed: int) -> Streams:
    """The streams of a run with ``seed``: the link's, and the force sensor's noise."""
    link_rng, sensor_rng = np.random.default_rng(seed).spawn(2)
    return Streams(link_rng, (sensor_rng,))


def direct_capabilities(config: DirectConfig, side: str) -> Capabilities:
    """What ``side``'s device can do: the operator's haptic device, or the robot (three
    slides, their travel, the drive rating, the position stiffness)."""
    if side == "local":
        return device_preset(config.device).capabilities()
    travel = (JOINT_RANGE, JOINT_RANGE, JOINT_RANGE)
    return Capabilities(3, travel, config.robot_force_limit, config.robot_stiffness)


class DirectRemoteHalf(HalfDefaults):
    """The robot site of ``direct``: the wall world, the robot's sensors and the remote side.

    config: the scenario's parameters
    endpoint: the remote side's end of the link
    sensor_rng: the generator of the force sensor's noise

    The force sensor is tared at construction, with the robot at rest at home.
    """

    layout: dict[str, int]
    """The recorded series and their widths: ``robot_position`` and ``robot_command`` (where
    the robot site drives the tool) relative to home; with ``coupling=deadband`` also
    ``sent_force``, the force the operator's side holds."""

    def __init__(self, config: DirectConfig, endpoint: Endpoint, sensor_rng: np.random.Generator) -> None:
        wall = WallParams(
            stiffness=config.wall_stiffness,
            damping=config.wall_damping,
            friction=config.wall_friction,
            wall_distance=config.wall_distance,
            force_limit=config.robot_force_limit,
        )
        self.world: World = build_wall_world(wall)
        world = self.world
        gains = CartesianGains(
            stiffness=config.robot_stiffness,
            damping=config.robot_damping,
            mass=wall.tool_mass,
            force_limit=config.robot_force_limit,
        )
        self.remote: RobotSide = robot_side(
            config,
            world,
            endpoint,
            CartesianController(gains),
            ForceSensor(world.tool_force_raw, config.force_noise, sensor_rng),
            Encoders(world, config.encoder_resolution),
        )
        self.remote.calibrate()
        self.layout = {"robot_position": 3, "robot_command": 3, "measured_force": 3, "contact_force": 3}
        if isinstance(self.remote, DeadbandRemoteSide):
            self.layout["sent_force"] = 3

    def schedule(self, scheduler: Scheduler, control: StepFn | None = None) -> None:
        """The robot site's components (:func:`~lagless.run.schedule_robot_site`)."""
        schedule_robot_site(scheduler, self.remote, self.world, control)

    def row(self) -> list[float]:
        """This tick's values of :attr:`layout` (positions in the world frame)."""
        world, remote = self.world, self.remote
        row = [
            *world.tool_position().tolist(),
            *remote.commanded().tolist(),
            *remote.measured_force.tolist(),
            *world.contact_force().tolist(),
        ]
        if isinstance(remote, DeadbandRemoteSide):
            row += remote.sent_force.tolist()
        return row

    def finish(self, series: dict[str, np.ndarray]) -> None:
        """Make the recorded positions relative to home, in place."""
        series["robot_position"] -= self.world.home
        series["robot_command"] -= self.world.home


class DirectLocalHalf(HalfDefaults):
    """The operator's site of ``direct``: the simulated operator, the haptic device and the
    local side with direct force feedback.

    config: the scenario's parameters
    endpoint: the local side's end of the link
    """

    layout: ClassVar[dict[str, int]] = {
        "operator_position": 3,
        "operator_velocity": 3,
        "hand_target": 3,
        "hand_force": 3,
        "display_force": 3,
        "phase": 1,
    }
    """The recorded series and their widths."""

    def __init__(self, config: DirectConfig, endpoint: Endpoint) -> None:
        self.device = HapticDevice(device_preset(config.device))
        self.operator = SimulatedOperator(config.operator, config.task, TICK)
        self.local = local_side(config, self.device, endpoint, config.operator.hand_mass)
        self.hands = OperatorLoop(self.operator, self.local, config.operator.hand_mass)

    def schedule(self, scheduler: Scheduler) -> None:
        """Add "operator", "local" and "device" to ``scheduler``, at the haptic rate."""
        self.hands.add_to(scheduler)

    def row(self) -> list[float]:
        """This tick's values of :attr:`layout`."""
        device = self.device
        return [
            *device.position.tolist(),
            *device.velocity.tolist(),
            *self.operator.target_xyz,
            *self.hands.hand_force.tolist(),
            *device.force.tolist(),
            self.operator.phase,
        ]


def operator_metrics(config: DirectConfig, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """:func:`lagless.metrics.operator_port_metrics` with the config's energy tolerance, and
    the stiffness the operator felt (:func:`felt_stiffness`)."""
    return {
        **operator_port_metrics(series, config.energy_tolerance),
        "felt_stiffness_N_per_m": felt_stiffness(series, np.asarray(config.task.normal)),
    }


def felt_stiffness(series: dict[str, np.ndarray], normal: np.ndarray) -> float | None:
    """The wall's stiffness as the operator felt it [N/m]: the mean normal force felt while
    pressing (phase press) over how far the handle then was, on average, beyond where the
    felt force last rose through 0.2 N before the press began (the contact it pressed on),
    along ``normal`` (into the wall). A secant stiffness: a soft coupling lets the handle
    sink further for the same force. None without a felt contact, or with less than 0.1 mm
    between the two depths."""
    felt = -(series["display_force"] @ normal)
    depth = series["operator_position"] @ normal
    pressing = series["phase"] == Phase.PRESS
    if not pressing.any():
        return None
    rises = np.flatnonzero((felt[1:] > 0.2) & (felt[:-1] <= 0.2)) + 1
    rises = rises[rises <= np.argmax(pressing)]  # the contact the press began on
    if rises.size == 0:
        return None
    sunk = float(depth[pressing].mean() - depth[rises[-1]])
    return float(felt[pressing].mean()) / sunk if sunk >= 1e-4 else None


def deadband_metrics(config: DirectConfig, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """With ``coupling=deadband``: the share of ticks at which the force the operator's side
    holds is within the Weber deadband of the force the robot measures,
    ``|f − f_sent| ≤ max(k |f_sent|, floor)``, at the robot's side (the hold's error before
    the delay)."""
    if "sent_force" not in series:
        return {}
    band = config.deadband
    held = series["sent_force"]
    error = np.linalg.norm(series["measured_force"] - held, axis=1)
    bound = np.maximum(band.weber * np.linalg.norm(held, axis=1), band.force_floor)
    return {"force_within_deadband_share": float(np.mean(error <= bound * (1 + 1e-9)))}


def robot_metrics(config: DirectConfig, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """The contact between the robot's tool and the wall (a contact is above 0.1 N), and the
    deadband's (:func:`deadband_metrics`)."""
    contact = np.linalg.norm(series["contact_force"], axis=1)
    in_contact = contact > 0.1
    return {
        "max_contact_force_N": float(np.max(contact, initial=0.0)),
        "mean_contact_force_N": float(contact[in_contact].mean()) if in_contact.any() else 0.0,
        "contact_time_s": float(np.count_nonzero(in_contact) * TICK),
        **deadband_metrics(config, series),
    }


def tracking_metrics(config: DirectConfig, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """How well the robot followed the operator and the display the contact (both halves'
    series, on one time base); ``position_drift_m`` is the distance between the robot's
    command and the handle at the end of the run [m], when both have long been at rest (the
    drift a passivity controller or a wave channel leaves)."""
    return {
        "position_error_rms_m": rms(series["robot_position"] - series["operator_position"]),
        "force_error_rms_N": rms(series["display_force"] - config.force_scale * series["contact_force"]),
        "position_drift_m": float(
            np.linalg.norm(series["robot_command"][-1] - series["operator_position"][-1])
        ),
    }


_UNITS = {
    "operator_position": "m",
    "operator_velocity": "m/s",
    "hand_target": "m",
    "hand_force": "N",
    "display_force": "N",
    "robot_position": "m",
    "robot_command": "m",
    "sent_force": "N",
    "measured_force": "N",
    "contact_force": "N",
    "phase": "-",
    "operator_energy": "J",
}

_HANDLE = "handle (operator's device)"
_TOOL = "robot tool"
_FIGURES: tuple[FigureSpec | XYFigure, ...] = (
    FigureSpec(
        "position",
        "Operator and robot position, relative to the robot's home",
        (
            Panel(
                ("operator_position[0]", "robot_position[0]", "hand_target[0]"),
                "x, into the wall [m]",
                (_HANDLE, _TOOL, "operator's hand target"),
            ),
            Panel(
                ("operator_position[1]", "robot_position[1]", "hand_target[1]"),
                "y, along the wall [m]",
                (_HANDLE, _TOOL, "operator's hand target"),
            ),
        ),
    ),
    FigureSpec(
        "force",
        "Displayed and contact force",
        (
            Panel(
                ("display_force[0]", "contact_force[0]", "measured_force[0]"),
                "force x, into the wall [N]",
                ("displayed on the handle", "wall on the robot tool (true)", "robot's force sensor"),
            ),
            Panel(
                ("display_force[1]", "contact_force[1]"),
                "force y, along the wall [N]",
                ("displayed on the handle", "wall on the robot tool (true)"),
            ),
        ),
    ),
    FigureSpec(
        "energy",
        "Energy at the operator's port",
        (Panel(("operator_energy",), "energy into the port [J]", ("from the hand (below 0: generated)",)),),
    ),
    XYFigure(
        "paths",
        "Handle and robot tool paths seen from above, relative to the robot's home",
        (
            (_HANDLE, "operator_position[0]", "operator_position[1]"),
            (_TOOL, "robot_position[0]", "robot_position[1]"),
        ),
        "x, into the wall [m]",
        "y, along the wall [m]",
    ),
)

_TOPICS = {
    "/operator": (
        "operator_position",
        "operator_velocity",
        "hand_target",
        "hand_force",
        "display_force",
        "operator_energy",
        "phase",
    ),
    "/robot": ("robot_position", "robot_command", "measured_force", "contact_force", "sent_force"),
}


def direct_result(
    config: DirectConfig,
    seed: int,
    t: np.ndarray,
    series: dict[str, np.ndarray],
    metrics: dict[str, MetricValue],
) -> RunResult:
    """The :class:`RunResult` of ``direct`` for the series recorded (both halves', or one
    half's: the units, figures and MCAP topics are narrowed to the series present)."""
    usual = [name for name in _UNITS if name in series]
    series = {name: series[name] for name in [*usual, *(n for n in series if n not in _UNITS)]}
    units, figures, topics = narrowed(series, _UNITS, _FIGURES, _TOPICS)
    figures = tuple(_with_wall(f, config, series) if isinstance(f, XYFigure) else f for f in figures)
    return RunResult("direct", as_dict(config), seed, t, series, units, metrics, figures, topics)


def _with_wall(figure: XYFigure, config: DirectConfig, series: dict[str, np.ndarray]) -> XYFigure:
    """``figure`` (the paths seen from above) with the wall's face drawn where the tool's
    centre meets it, ``wall_distance`` less the tool's radius from home along x, over the
    paths' span along y (and 1 cm beyond each end)."""
    face = config.wall_distance - WallParams().tool_radius
    along = [series[name][:, 1] for name in ("operator_position", "robot_position") if name in series]
    low = min((float(y.min()) for y in along if y.size), default=0.0) - 0.01
    high = max((float(y.max()) for y in along if y.size), default=0.0) + 0.01
    wall = ("wall face, where the tool's centre meets it", (face, face), (low, high))
    return dataclasses.replace(figure, static=(wall,))


def direct_plan() -> Plan:
    """The plan of ``direct``: its two halves over a link, and its metrics."""
    return Plan(
        name="direct",
        streams=direct_streams,
        link_configs=symmetric_channels,
        build_remote=lambda config, endpoint, rngs, live: DirectRemoteHalf(config, endpoint, *rngs),
        build_local=lambda config, endpoint, rngs, live: DirectLocalHalf(config, endpoint),
        capabilities=direct_capabilities,
        remote_metrics=robot_metrics,
        local_metrics=operator_metrics,
        joint_metrics=tracking_metrics,
        result=direct_result,
        control=side_control,
    )


class DirectScenario:
    """Direct bilateral teleoperation against a wall (the unstable-with-delay baseline)."""

    name = "direct"
    description = "direct position-force teleoperation against a wall: stable at 0 s, unstable with delay"

    def default_config(self) -> DirectConfig:
        return DirectConfig()

    def plan(self) -> Plan:
        return direct_plan()

    def run(
        self,
        config: DirectConfig,
        *,
        seed: int = 0,
        on_progress: ProgressFn | None = None,
        profile: bool = False,
    ) -> RunResult:
        return run_plan(direct_plan(), config, seed=seed, on_progress=on_progress, profile=profile)
