"""Scenarios ``willaert_estimator`` and ``willaert_bilateral``: planar MMT over a curved
surface with a plane model estimated from five information sources (Willaert et al.,
vision-augmented multi-DOF MMT paper).

* ``willaert_estimator`` (Fig. 3): unilateral teleoperation. The operator slides the slave
  along the surface, with no force feedback; the remote side runs the plane estimator,
  and the run records the normal angle from the force, camera and trajectory sources
  against the true surface normal.
* ``willaert_bilateral`` (Fig. 4): model-mediated teleoperation at 1 s round-trip delay.
  The operator touches the surface on its side badly seen by the camera, then moves to
  its centre, where the camera sees it well, and slides along it and back. The local side
  renders the plane model with a proxy; the remote side executes the task with the
  hybrid controller of eq. (4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lagless.clock import TICK, Rate, Scheduler, ticks_for
from lagless.config import as_dict, check, group, param
from lagless.link import SimulatedLink
from lagless.local import DirectFeedback, Feedback, LocalSide
from lagless.operators import DEVICE_PRESETS, ContourOperator, HapticDevice, OperatorParams, Waypoint
from lagless.operators import device_preset as preset
from lagless.recorder import Recorder
from lagless.results import RunResult
from lagless.run import schedule_robot_site
from lagless.scenarios.base import ProgressFn
from lagless.scenarios.loop import OperatorLoop
from lagless.sensors import ForceSensor
from lagless.systems.planar.arm_control import ArmForceController
from lagless.systems.planar.arm_world import ArmWorld
from lagless.systems.planar.hybrid import HybridGains
from lagless.systems.planar.plane_model import PlaneFeedback
from lagless.systems.planar.remote import PlaneRemoteSide
from lagless.systems.planar.report import SOURCE_CODES, willaert_result
from lagless.systems.planar.selector import PlaneEstimator, PlaneEstimatorParams
from lagless.systems.planar.stereo import StereoCamera, StereoParams, default_camera_model
from lagless.systems.planar.vision_worker import VisionWorker
from lagless.systems.planar.world import CurvedSurfaceParams, build_curved_world

__all__ = ["WillaertBilateral", "WillaertConfig", "WillaertEstimator", "WillaertEstimatorConfig"]


@dataclass(frozen=True)
class WillaertConfig:
    """Parameters of ``willaert_bilateral`` (see ``lagless params willaert_bilateral``)."""

    delay: float = param(
        1.0, "s", "round-trip delay, split equally between the directions", low=0.0, high=10.0
    )
    duration: float = param(18.0, "s", "simulated duration", low=0.01, high=3600.0)
    jitter: float = param(0.0, "s", "delay jitter (normal std) in each direction", low=0.0, high=1.0)
    loss: float = param(0.0, "-", "packet loss probability in each direction", low=0.0, high=1.0)
    device: str = param("omega6", "-", "haptic device preset", choices=tuple(DEVICE_PRESETS))
    proxy_stiffness: float = param(
        3000.0, "N/m", "stiffness K of the rendered plane, eq. (3)", low=1.0, high=1e5
    )
    model_smoothing: float = param(
        0.05,
        "s",
        "time constant of the local plane following updates (0: eq. (2) as published)",
        low=0.0,
        high=10.0,
    )
    command_rate: float = param(1000.0, "Hz", "rate of task packets (1000/n Hz)", low=1.0, high=1000.0)
    model_rate: float = param(100.0, "Hz", "rate of plane model packets (1000/n Hz)", low=1.0, high=1000.0)
    state_rate: float = param(100.0, "Hz", "rate of robot state packets (1000/n Hz)", low=1.0, high=1000.0)
    estimator_rate: float = param(
        250.0, "Hz", "rate of the plane estimator (1000/n Hz)", low=1.0, high=1000.0
    )
    force_noise: float = param(0.05, "N", "force sensor noise (std per axis)", low=0.0, high=10.0)
    press_force: float = param(2.0, "N", "force the operator presses with", low=0.1, high=20.0)
    vision: bool = param(True, "-", "use the stereo camera (false: force, position and history only)")
    energy_tolerance: float = param(
        0.05, "J", "energy the operator's port may generate and still count as stable", low=0.0, high=100.0
    )
    # A 0.1 m radius keeps the explored arc inside the device's workspace; a stiffer arm than
    # the scene's default still errs by 10-17 mm under 3 N over the explored arc (3-6 mm near
    # its centre) and keeps the measured contact points usable.
    surface: CurvedSurfaceParams = group(
        CurvedSurfaceParams,
        start_clearance=0.03,
        surface_radius=0.1,
        shoulder_stiffness=200.0,
        elbow_stiffness=30.0,
    )
    camera: StereoParams = group(StereoParams)
    estimator: PlaneEstimatorParams = group(PlaneEstimatorParams)
    # Damping along the model normal (our addition to eq. (4); 0 is the law as published)
    # settles the loop the 1 s delay closes through the arm's compliance: the measured contact
    # point, hence the model plane, moves with the slave's force by several mm/N. Without it
    # the force wobbles while sliding, and so does the measured path, so the trajectory normal
    # is seldom reliable (about 1 % of the contact time at seeds 0-2, against 12-15 % with it).
    execution: HybridGains = group(HybridGains, normal_damping=100.0)
    operator: OperatorParams = group(OperatorParams)

    def __post_init__(self) -> None:
        check(self)
        for rate in (self.command_rate, self.model_rate, self.state_rate, self.estimator_rate):
            Rate.from_hz(rate)


@dataclass(frozen=True)
class WillaertEstimatorConfig(WillaertConfig):
    """Parameters of ``willaert_estimator``: as the bilateral ones, with no delay by default."""

    delay: float = param(
        0.0, "s", "round-trip delay, split equally between the directions", low=0.0, high=10.0
    )
    duration: float = param(15.0, "s", "simulated duration", low=0.01, high=3600.0)


def _to_task(
    world: ArmWorld, origin: np.ndarray, angle_deg: float, offset: float
) -> tuple[float, float, float]:
    """The task-frame point ``offset`` [m] outside the surface (negative: inside) at the arc
    angle ``angle_deg`` [°] (positive on the camera's side)."""
    x, y = (world.arc_point(math.radians(angle_deg), offset + world.tip_radius) - origin).tolist()
    return (x, y, 0.0)


def _slide(
    world: ArmWorld,
    origin: np.ndarray,
    start: float,
    end: float,
    offset: float,
    duration: float,
    press: bool,
    press_force: float,
) -> list[Waypoint]:
    """Waypoints along the arc from ``start`` to ``end`` [°] (one every 5° or less), ``offset``
    [m] outside the surface, taking ``duration`` [s] in all."""
    steps = max(1, math.ceil(abs(end - start) / 5.0))
    return [
        Waypoint(
            _to_task(world, origin, start + (end - start) * k / steps, offset),
            duration / steps,
            press,
            press_force,
        )
        for k in range(1, steps + 1)
    ]


def bilateral_plan(world: ArmWorld, origin: np.ndarray, press_force: float) -> tuple[Waypoint, ...]:
    """The Fig. 4 exploration: a short touch on the side the camera sees at a grazing angle
    (-40°), a move to the well seen centre (+10°), a slide to +40° and back. Press moves aim
    8 mm inside the surface."""

    def at(angle: float, offset: float, duration: float, press: bool = False) -> Waypoint:
        return Waypoint(_to_task(world, origin, angle, offset), duration, press, press_force)

    return (
        Waypoint((0.0, 0.0, 0.0), 0.5),
        at(-40, 0.02, 1.5),
        at(-40, -0.008, 1.0, press=True),
        at(-40, -0.008, 1.5, press=True),
        at(-40, 0.02, 1.0),
        at(10, 0.02, 1.5),
        at(10, -0.008, 1.5, press=True),
        at(10, -0.008, 1.0, press=True),
        *_slide(world, origin, 10, 40, -0.008, 3.0, True, press_force),
        *_slide(world, origin, 40, 10, -0.008, 3.0, True, press_force),
        at(10, 0.04, 1.0),
        Waypoint((0.0, 0.0, 0.0), 1.0),
    )


def estimator_plan(world: ArmWorld, origin: np.ndarray, press_force: float) -> tuple[Waypoint, ...]:
    """The Fig. 3 recording: into contact within about 1 s, then slides along the arc from
    +35° to -55° and back, 6 mm inside the surface (the slave's position control presses)."""
    inside = -0.006
    return (
        Waypoint(_to_task(world, origin, 35, inside), 1.0),
        Waypoint(_to_task(world, origin, 35, inside), 1.0),
        *_slide(world, origin, 35, -55, inside, 5.0, False, press_force),
        *_slide(world, origin, -55, 35, inside, 5.0, False, press_force),
        *_slide(world, origin, 35, -10, inside, 3.0, False, press_force),
    )


class _Willaert:
    """What both scenarios share: the world, the two sides, the link, and the recording."""

    name = ""
    description = ""
    bilateral = True

    def default_config(self) -> WillaertConfig:
        return WillaertConfig()

    def run(
        self,
        config: WillaertConfig,
        *,
        seed: int = 0,
        on_progress: ProgressFn | None = None,
        profile: bool = False,
    ) -> RunResult:
        rng = np.random.default_rng(seed)
        link_rng, force_rng, camera_rng, ransac_rng = rng.spawn(4)
        world = build_curved_world(config.surface)
        origin = world.tip_position()[:2].copy()
        link = SimulatedLink.symmetric(config.delay, link_rng, jitter=config.jitter, loss=config.loss)

        # The local side: the device, the plane model (or, unilateral, nothing to feel).
        device = HapticDevice(preset(config.device))
        feedback: Feedback = (
            PlaneFeedback(config.proxy_stiffness, config.model_smoothing)
            if self.bilateral
            else DirectFeedback(0.0)
        )
        local = LocalSide(device, link.local, feedback, Rate.from_hz(config.command_rate))
        plan = (bilateral_plan if self.bilateral else estimator_plan)(world, origin, config.press_force)
        operator = ContourOperator(config.operator, plan, TICK)

        # The remote side: the arm's sensors, the estimator, the task execution.
        estimator = PlaneEstimator(config.estimator, rng=ransac_rng)
        camera: StereoCamera | VisionWorker | None = None
        if config.vision:
            camera_model = default_camera_model(config.camera, config.surface)
            if config.camera.latency == 0:
                camera = StereoCamera(world, camera_model, camera_rng, config.camera)
            else:
                camera = VisionWorker(world.model, camera_model, config.camera, camera_rng, estimator.vision)
        limits = (config.surface.shoulder_torque_limit, config.surface.elbow_torque_limit)
        remote = PlaneRemoteSide(
            world,
            link.remote,
            ForceSensor(world.tip_force_raw, config.force_noise, force_rng),
            camera,
            estimator,
            ArmForceController(world.kinematics, limits),
            config.execution,
            Rate.from_hz(config.model_rate),
            Rate.from_hz(config.state_rate),
            origin,
            Rate.from_hz(config.estimator_rate),
        )
        remote.calibrate()

        hands = OperatorLoop(operator, local, config.operator.hand_mass)

        nan2 = [math.nan, math.nan]

        def reliable(key: str) -> list[float]:
            source = remote.estimate.sources[key]
            return source.value.tolist() if source.reliable and source.value is not None else nan2

        # Vectors are recorded as they are; angles are derived from them after the run.
        layout = {
            "operator_position": 3,
            "operator_velocity": 3,
            "hand_force": 3,
            "display_force": 3,
            "tip_position": 2,
            "tip_measured": 2,
            "contact_force": 2,
            "measured_force": 2,
            "model_normal": 2,
            "model_point": 2,
            "n_force": 2,
            "n_vision": 2,
            "n_trajectory": 2,
            "n_source": 1,
            "p_source": 1,
            "estimator_contact": 1,
            "model_depth": 1,
        }
        plane = feedback if isinstance(feedback, PlaneFeedback) else None

        ox, oy = origin.tolist()

        def row() -> list[float]:
            e = remote.estimate
            depth = math.dist(plane.proxy_position.tolist(), device.position.tolist()) if plane else 0.0
            tx, ty, _ = world.tip_position().tolist()
            mx, my = remote.position.tolist()
            fx, fy, _ = world.contact_force().tolist()
            px, py = e.p.tolist() if e.p is not None else nan2
            return [
                *device.position.tolist(),
                *device.velocity.tolist(),
                *hands.hand_force.tolist(),
                *device.force.tolist(),
                tx - ox,
                ty - oy,
                mx - ox,
                my - oy,
                fx,
                fy,
                *remote.measured_force.tolist(),
                *(e.n.tolist() if e.n is not None else nan2),
                px - ox,
                py - oy,
                *reliable("n_F"),
                *reliable("n_V"),
                *reliable("n_T"),
                SOURCE_CODES[e.n_source],
                SOURCE_CODES[e.p_source],
                float(e.in_contact),
                depth,
            ]

        n = ticks_for(config.duration)
        recorder = Recorder(n, layout, row)
        scheduler = Scheduler()
        hands.add_to(scheduler)
        schedule_robot_site(scheduler, remote, world, after_physics=[("camera", "stereo", remote.capture)])
        scheduler.add("recorder", "haptics", lambda tick, t: recorder.sample(t))

        report = None if on_progress is None else (lambda done: on_progress(done / max(n, 1)))
        try:
            timing = scheduler.run(n, on_progress=report, profile=profile)
        finally:
            remote.close()
        t, series = recorder.result()
        inward = world.surface_center - (series["tip_position"] + origin)  # true normal at the tip
        series["true_normal_deg"] = np.degrees(np.arctan2(inward[:, 1], inward[:, 0]))
        for name in ("model_normal", "n_force", "n_vision", "n_trajectory"):
            vector = series.pop(name)
            series[f"{name}_deg"] = np.degrees(np.arctan2(vector[:, 1], vector[:, 0]))
        result = willaert_result(
            self.name, as_dict(config), seed, t, series, link, timing, world, origin, config, self.bilateral
        )
        result.timing = timing
        return result


class WillaertEstimator(_Willaert):
    """Unilateral recording of the normal estimates over a curved surface (Fig. 3)."""

    name = "willaert_estimator"
    description = "planar plane estimation from force, camera and trajectory over a curved surface (Fig. 3)"
    bilateral = False

    def default_config(self) -> WillaertEstimatorConfig:
        return WillaertEstimatorConfig()


class WillaertBilateral(_Willaert):
    """Model-mediated teleoperation over a curved surface at 1 s delay (Fig. 4)."""

    name = "willaert_bilateral"
    description = "planar model-mediated teleoperation from five information sources, 1 s delay (Fig. 4)"
    bilateral = True
