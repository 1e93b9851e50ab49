"""The two halves of the ``willaert_*`` scenarios: the robot site and the operator's site.

The simulated run composes both over a simulated link (:func:`~lagless.run.run_plan`); a
live run (``lagless serve remote|local willaert_bilateral``) builds one of them on each
machine, over Zenoh, and the remote side's task execution then runs behind the safety
layer (:class:`~lagless.safety.SafeCommandedSide`, through
:class:`~lagless.systems.planar.remote.PlaneCartesianView`).

* :class:`PlanarRemoteHalf`: the curved-surface world, the arm's force sensor and stereo
  camera (in this process or a vision worker), the plane estimator and
  :class:`~lagless.systems.planar.remote.PlaneRemoteSide`.
* :class:`PlanarLocalHalf`: the contour-following operator (the Fig. 3 or Fig. 4 script),
  the haptic device, and the local side with the plane model rendered by a proxy
  (bilateral) or no force at all (unilateral).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from lagless.clock import TICK, Rate, Scheduler, StepFn
from lagless.link import Capabilities, Endpoint
from lagless.local import DirectFeedback, Feedback, LocalSide
from lagless.operators import ContourOperator, HapticDevice
from lagless.operators import device_preset as preset
from lagless.run import HalfDefaults, Streams, schedule_robot_site
from lagless.scenarios.loop import OperatorLoop
from lagless.sensors import ForceSensor
from lagless.systems.planar.arm_control import ArmForceController
from lagless.systems.planar.plane_model import PlaneFeedback
from lagless.systems.planar.remote import PlaneCartesianView, PlaneRemoteSide
from lagless.systems.planar.report import SOURCE_CODES
from lagless.systems.planar.script import SurfaceLayout, bilateral_plan, estimator_plan
from lagless.systems.planar.selector import PlaneEstimator
from lagless.systems.planar.stereo import StereoCamera, default_camera_model
from lagless.systems.planar.vision_worker import VisionWorker
from lagless.systems.planar.world import build_curved_world

if TYPE_CHECKING:
    from lagless.systems.planar.willaert import WillaertConfig

__all__ = [
    "PlanarLocalHalf",
    "PlanarRemoteHalf",
    "planar_capabilities",
    "planar_streams",
]

_NAN2 = [math.nan, math.nan]
_REACH = 0.15  # half-extent of the tip's task-frame workspace in the plane [m] (simplification: a box)


def planar_streams(seed: int) -> Streams:
    """The streams of a run with ``seed``: the seed's children 0 (the link's), 1 (the force
    sensor's noise), 2 (the camera's) and 3 (the estimator's RANSAC)."""
    link_rng, force_rng, camera_rng, ransac_rng = np.random.default_rng(seed).spawn(4)
    return Streams(link_rng, (force_rng, camera_rng, ransac_rng))


def planar_capabilities(config: WillaertConfig, side: str) -> Capabilities:
    """What ``side``'s device can do: the operator's haptic device, or the arm (two motors in
    the plane, the task execution's force limit and position gain)."""
    if side == "local":
        return preset(config.device).capabilities()
    g = config.execution
    return Capabilities(2, (_REACH, _REACH, 0.001), g.force_limit, g.stiffness)


class PlanarRemoteHalf(HalfDefaults):
    """The robot site of the ``willaert_*`` scenarios (see the module notes).

    config: the scenario's parameters
    endpoint: the remote side's end of the link
    force_rng, camera_rng, ransac_rng: the generators of the force sensor's noise, the
        camera's noise and the estimator's RANSAC

    The force sensor is tared at construction, with the arm at rest in free space.
    """

    layout: ClassVar[dict[str, int]] = {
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
    }
    """The recorded series and their widths, positions in the task frame; vectors are
    recorded as they are and turned into angles by :meth:`finish`."""

    def __init__(
        self,
        config: WillaertConfig,
        endpoint: Endpoint,
        force_rng: np.random.Generator,
        camera_rng: np.random.Generator,
        ransac_rng: np.random.Generator,
    ) -> None:
        self.world = world = build_curved_world(config.surface)
        self.origin = origin = world.tip_position()[:2].copy()
        estimator = PlaneEstimator(config.estimator, rng=ransac_rng)
        camera: StereoCamera | VisionWorker | None = None
        if config.vision:
            camera_model = default_camera_model(config.camera, config.surface)
            if config.camera.latency == 0:
                camera = StereoCamera(world, camera_model, camera_rng, config.camera)
            else:
                camera = VisionWorker(world.model, camera_model, config.camera, camera_rng, estimator.vision)
        limits = (config.surface.shoulder_torque_limit, config.surface.elbow_torque_limit)
        self.side = PlaneRemoteSide(
            world,
            endpoint,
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
        self.side.calibrate()
        self.remote = PlaneCartesianView(self.side)

    def schedule(self, scheduler: Scheduler, control: StepFn | None = None) -> None:
        """The robot site's components, the camera's exposure after the physics step."""
        side = self.side
        schedule_robot_site(
            scheduler, side, self.world, control, after_physics=[("camera", "stereo", side.capture)]
        )

    def _reliable(self, key: str) -> list[float]:
        source = self.side.estimate.sources[key]
        return source.value.tolist() if source.reliable and source.value is not None else _NAN2

    def row(self) -> list[float]:
        """This tick's values of :attr:`layout`."""
        side = self.side
        e = side.estimate
        ox, oy = self.origin.tolist()
        tx, ty, _ = self.world.tip_position().tolist()
        mx, my = side.position.tolist()
        fx, fy, _ = self.world.contact_force().tolist()
        px, py = e.p.tolist() if e.p is not None else _NAN2
        return [
            tx - ox,
            ty - oy,
            mx - ox,
            my - oy,
            fx,
            fy,
            *side.measured_force.tolist(),
            *(e.n.tolist() if e.n is not None else _NAN2),
            px - ox,
            py - oy,
            *self._reliable("n_F"),
            *self._reliable("n_V"),
            *self._reliable("n_T"),
            SOURCE_CODES[e.n_source],
            SOURCE_CODES[e.p_source],
            float(e.in_contact),
        ]

    def finish(self, series: dict[str, np.ndarray]) -> None:
        """Add ``true_normal_deg``, the true normal at the tip, and turn the recorded normals
        into their angles against the x axis [°] (``model_normal_deg``, ``n_force_deg``...)."""
        inward = self.world.surface_center - (series["tip_position"] + self.origin)
        series["true_normal_deg"] = np.degrees(np.arctan2(inward[:, 1], inward[:, 0]))
        for name in ("model_normal", "n_force", "n_vision", "n_trajectory"):
            vector = series.pop(name)
            series[f"{name}_deg"] = np.degrees(np.arctan2(vector[:, 1], vector[:, 0]))

    def close(self) -> None:
        """Stop the vision worker, if any."""
        self.side.close()


class PlanarLocalHalf(HalfDefaults):
    """The operator's site of the ``willaert_*`` scenarios (see the module notes).

    config: the scenario's parameters
    endpoint: the local side's end of the link
    bilateral: render the plane model (Fig. 4) rather than nothing (Fig. 3, unilateral)
    """

    layout: ClassVar[dict[str, int]] = {
        "operator_position": 3,
        "operator_velocity": 3,
        "hand_force": 3,
        "display_force": 3,
        "model_depth": 1,
    }
    """The recorded series and their widths; ``model_depth`` is the device's distance from
    the proxy on the model plane [m]."""

    def __init__(self, config: WillaertConfig, endpoint: Endpoint, bilateral: bool) -> None:
        self.device = HapticDevice(preset(config.device))
        feedback: Feedback = (
            PlaneFeedback(config.proxy_stiffness, config.model_smoothing)
            if bilateral
            else DirectFeedback(0.0)
        )
        self.plane = feedback if isinstance(feedback, PlaneFeedback) else None
        self.local = LocalSide(self.device, endpoint, feedback, Rate.from_hz(config.command_rate))
        layout = SurfaceLayout.declared(config.surface)
        script = (bilateral_plan if bilateral else estimator_plan)(layout, config.press_force)
        operator = ContourOperator(config.operator, script, TICK)
        self.hands = OperatorLoop(operator, self.local, config.operator.hand_mass)

    def schedule(self, scheduler: Scheduler) -> None:
        """Add "operator", "local" and "device" to ``scheduler``, at the haptic rate."""
        self.hands.add_to(scheduler)

    def row(self) -> list[float]:
        """This tick's values of :attr:`layout`."""
        device, plane = self.device, self.plane
        depth = math.dist(plane.proxy_position.tolist(), device.position.tolist()) if plane else 0.0
        return [
            *device.position.tolist(),
            *device.velocity.tolist(),
            *self.hands.hand_force.tolist(),
            *device.force.tolist(),
            depth,
        ]
