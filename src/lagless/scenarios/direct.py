"""Scenario ``direct``: classic position-forward, force-back bilateral teleoperation.

The operator moves the device; its position goes over the link to the remote robot,
which tracks it and touches a wall; the measured force comes back and the device
displays it. With no delay the loop is stable. With a round-trip delay of a few hundred
milliseconds against a stiff wall it generates energy at the operator's port and
oscillates with growing amplitude: the baseline that model mediation is measured
against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lagless.clock import TICK, Rate, Scheduler, ticks_for
from lagless.config import as_dict, check, group, param
from lagless.control import CartesianController, CartesianGains
from lagless.link import SimulatedLink
from lagless.local import DirectFeedback, LocalSide
from lagless.metrics import energy_generated, link_metrics, port_energy, rms
from lagless.operators import (
    DEVICE_PRESETS,
    HapticDevice,
    OperatorParams,
    SimulatedOperator,
    WallTask,
    device_preset,
)
from lagless.recorder import Recorder
from lagless.remote import RemoteSide
from lagless.results import FigureSpec, MetricValue, Panel, RunResult
from lagless.scenarios.base import ProgressFn
from lagless.scenarios.loop import OperatorLoop
from lagless.sensors import Encoders, ForceSensor
from lagless.world import WallParams, build_wall_world

__all__ = ["DirectConfig", "DirectScenario"]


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
    wall_damping: float = param(5.0, "N·s/m", "wall contact damping", low=0.0, high=1e4)
    wall_friction: float = param(0.3, "-", "wall Coulomb friction coefficient", low=0.0, high=2.0)
    wall_distance: float = param(
        0.05, "m", "distance from the robot's home to the wall face", low=0.02, high=0.14
    )
    robot_stiffness: float = param(1500.0, "N/m", "robot position-control stiffness", low=1.0, high=1e5)
    robot_damping: float = param(40.0, "N·s/m", "robot position-control damping", low=0.0, high=1e4)
    robot_force_limit: float = param(20.0, "N", "robot actuator force limit per axis", low=0.1, high=1000.0)
    force_noise: float = param(0.02, "N", "force sensor noise (std per axis)", low=0.0, high=10.0)
    encoder_resolution: float = param(1e-6, "m", "robot encoder resolution", low=0.0, high=1e-2)
    energy_tolerance: float = param(
        0.05, "J", "energy the operator's port may generate and still count as stable", low=0.0, high=100.0
    )
    operator: OperatorParams = group(OperatorParams)
    task: WallTask = group(WallTask)

    def __post_init__(self) -> None:
        check(self)
        Rate.from_hz(self.command_rate)
        Rate.from_hz(self.state_rate)


class DirectScenario:
    """Direct bilateral teleoperation against a wall (the unstable-with-delay baseline)."""

    name = "direct"
    description = "direct position-force teleoperation against a wall: stable at 0 s, unstable with delay"

    def default_config(self) -> DirectConfig:
        return DirectConfig()

    def run(
        self,
        config: DirectConfig,
        *,
        seed: int = 0,
        on_progress: ProgressFn | None = None,
        profile: bool = False,
    ) -> RunResult:
        rng = np.random.default_rng(seed)
        link_rng, sensor_rng = rng.spawn(2)
        wall = WallParams(
            stiffness=config.wall_stiffness,
            damping=config.wall_damping,
            friction=config.wall_friction,
            wall_distance=config.wall_distance,
            force_limit=config.robot_force_limit,
        )
        world = build_wall_world(wall)
        link = SimulatedLink.symmetric(config.delay, link_rng, jitter=config.jitter, loss=config.loss)
        device = HapticDevice(device_preset(config.device))
        operator = SimulatedOperator(config.operator, config.task, TICK)
        local = LocalSide(
            device, link.local, DirectFeedback(config.force_scale), Rate.from_hz(config.command_rate)
        )
        gains = CartesianGains(
            stiffness=config.robot_stiffness,
            damping=config.robot_damping,
            mass=wall.tool_mass,
            force_limit=config.robot_force_limit,
        )
        remote = RemoteSide(
            world,
            link.remote,
            CartesianController(gains),
            ForceSensor(world.tool_force_raw, config.force_noise, sensor_rng),
            Encoders(world, config.encoder_resolution),
            Rate.from_hz(config.state_rate),
            world.home,
        )
        remote.calibrate()

        hands = OperatorLoop(operator, local, config.operator.hand_mass)

        def step_world(tick: int, t: float) -> None:
            world.step()

        n = ticks_for(config.duration)
        layout = {
            "operator_position": 3,
            "operator_velocity": 3,
            "hand_target": 3,
            "hand_force": 3,
            "display_force": 3,
            "robot_position": 3,  # world frame while recording; made relative to home below
            "measured_force": 3,
            "contact_force": 3,
            "phase": 1,
        }

        def row() -> list[float]:
            return [
                *device.position.tolist(),
                *device.velocity.tolist(),
                *operator.target_xyz,
                *hands.hand_force.tolist(),
                *device.force.tolist(),
                *world.tool_position().tolist(),
                *remote.measured_force.tolist(),
                *world.contact_force().tolist(),
                operator.phase,
            ]

        recorder = Recorder(n, layout, row)

        scheduler = Scheduler()
        hands.add_to(scheduler)
        scheduler.add("remote_control", "robot_control", remote.control)
        scheduler.add("world", "robot_control", step_world)
        scheduler.add("remote_sense", "robot_control", remote.sense)
        scheduler.add("recorder", "haptics", lambda tick, t: recorder.sample(t))

        report = None if on_progress is None else (lambda done: on_progress(done / max(n, 1)))
        timing = scheduler.run(n, on_progress=report, profile=profile)
        t, series = recorder.result()
        series["robot_position"] -= world.home
        result = self._result(config, seed, t, series, link, timing.sim_time_s, timing.wall_time_s)
        result.timing = timing
        return result

    def _result(
        self,
        config: DirectConfig,
        seed: int,
        t: np.ndarray,
        series: dict[str, np.ndarray],
        link: SimulatedLink,
        sim_time: float,
        wall_time: float,
    ) -> RunResult:
        # The hand force of a tick acts while the handle moves at the tick's new velocity.
        energy = port_energy(series["hand_force"], series["operator_velocity"], TICK)
        series["operator_energy"] = energy
        generated = energy_generated(energy)
        finite = all(np.isfinite(v).all() for v in series.values())
        contact = np.linalg.norm(series["contact_force"], axis=1)
        in_contact = contact > 0.1
        metrics: dict[str, MetricValue] = {
            "stable": bool(finite and generated <= config.energy_tolerance),
            "energy_generated_J": generated,
            "operator_energy_J": float(energy[-1]) if energy.size else 0.0,
            "max_operator_force_N": float(
                np.max(np.linalg.norm(series["display_force"], axis=1), initial=0.0)
            ),
            "max_contact_force_N": float(np.max(contact, initial=0.0)),
            "mean_contact_force_N": float(contact[in_contact].mean()) if in_contact.any() else 0.0,
            "contact_time_s": float(np.count_nonzero(in_contact) * TICK),
            "position_error_rms_m": rms(series["robot_position"] - series["operator_position"]),
            "force_error_rms_N": rms(series["display_force"] - config.force_scale * series["contact_force"]),
            **link_metrics(link.forward.stats, link.backward.stats, sim_time),
            "sim_time_s": sim_time,
            "wall_time_s": wall_time,
            "real_time_factor": sim_time / wall_time if wall_time > 0 else float("inf"),
        }
        units = {
            "operator_position": "m",
            "operator_velocity": "m/s",
            "hand_target": "m",
            "hand_force": "N",
            "display_force": "N",
            "robot_position": "m",
            "measured_force": "N",
            "contact_force": "N",
            "phase": "-",
            "operator_energy": "J",
        }
        figures = (
            FigureSpec(
                "position",
                "Operator and robot position",
                (
                    Panel(
                        ("operator_position[0]", "robot_position[0]", "hand_target[0]"),
                        "x, into the wall [m]",
                    ),
                    Panel(
                        ("operator_position[1]", "robot_position[1]", "hand_target[1]"),
                        "y, along the wall [m]",
                    ),
                ),
            ),
            FigureSpec(
                "force",
                "Displayed and contact force",
                (
                    Panel(("display_force[0]", "contact_force[0]", "measured_force[0]"), "force x [N]"),
                    Panel(("display_force[1]", "contact_force[1]"), "force y [N]"),
                ),
            ),
            FigureSpec(
                "energy", "Energy at the operator's port", (Panel(("operator_energy",), "energy in [J]"),)
            ),
        )
        topics = {
            "/operator": (
                "operator_position",
                "operator_velocity",
                "hand_target",
                "hand_force",
                "display_force",
                "operator_energy",
                "phase",
            ),
            "/robot": ("robot_position", "measured_force", "contact_force"),
        }
        return RunResult("direct", as_dict(config), seed, t, series, units, metrics, figures, topics)
