"""The two halves of ``xu_exploration``: the robot site and the operator's site.

The simulated run (:class:`~lagless.systems.pointcloud.exploration.XuExploration`) composes both over a
simulated link; a live run (``lagless serve remote|local xu_exploration``) builds one of
them on each machine, over Zenoh. Each records its own series, counters included (the
metrics come from the series only: :mod:`lagless.systems.pointcloud.report`).

* :class:`XuRemoteHalf`: the book-and-plank world, the robot's force sensor, encoders and
  ToF camera, the geometry pipeline and :class:`~lagless.systems.pointcloud.remote.CloudRemoteSide`.
* :class:`XuLocalHalf`: the contour-following operator (Fig. 11), the haptic device and the
  local side with :class:`~lagless.systems.pointcloud.cloud_feedback.CloudFeedback`. In a live run
  (``live=True``) the cloud's decoding, deprojection and KD-tree build run in threads off
  the haptic loop, and the new tree is swapped in when it is complete.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from lagless.clock import TICK, Rate, Scheduler, StepFn
from lagless.control import CartesianController
from lagless.link import Capabilities, Endpoint
from lagless.local import LocalSide
from lagless.operators import ContourOperator, HapticDevice
from lagless.operators import device_preset as preset
from lagless.run import HalfDefaults, Streams, schedule_robot_site
from lagless.scenarios.loop import OperatorLoop
from lagless.sensors import Encoders, ForceSensor
from lagless.systems.pointcloud.cloud_feedback import CloudFeedback
from lagless.systems.pointcloud.contact_properties import ContactPropertyEstimator
from lagless.systems.pointcloud.geometry import GeometryPipeline, GeometryWorker
from lagless.systems.pointcloud.plan import MAP_ORIGIN, POSITION_SCALE, exploration_plan
from lagless.systems.pointcloud.remote import CloudRemoteSide, geometry_settings
from lagless.systems.pointcloud.tof import ToFCamera
from lagless.systems.pointcloud.world import build_book_plank_world, place_tool

if TYPE_CHECKING:
    from lagless.systems.pointcloud.exploration import XuConfig

__all__ = ["WORKSPACE", "XuLocalHalf", "XuRemoteHalf", "xu_capabilities", "xu_streams"]

WORKSPACE = (0.35, 0.2, 0.16)
"""Half-extents of the book-and-plank robot's slide travel [m] (the scene's joints)."""


def xu_streams(seed: int) -> Streams:
    """The streams of a run with ``seed``: the seed's children 0 (the link's), 1 (the force
    sensor's noise) and 2 (the camera's)."""
    link_rng, force_rng, camera_rng = np.random.default_rng(seed).spawn(3)
    return Streams(link_rng, (force_rng, camera_rng))


def xu_capabilities(config: XuConfig, side: str) -> Capabilities:
    """What ``side``'s device can do: the operator's haptic device, or the robot (three
    slides, their travel, the drive rating, the position stiffness)."""
    if side == "local":
        return preset(config.device).capabilities()
    return Capabilities(3, WORKSPACE, config.scene.force_limit, config.slave.stiffness)


class XuRemoteHalf(HalfDefaults):
    """The robot site of ``xu_exploration`` (see the module notes).

    config: the scenario's parameters
    endpoint: the remote side's end of the link
    force_rng, camera_rng: the generators of the force sensor's and the camera's noise
    live: a live run's robot side: perception (the ToF pipeline, the sent cloud's KD-tree)
        runs in processes of its own and the control loop never waits for it
        (:class:`~lagless.systems.pointcloud.remote.CloudRemoteSide`)

    The force sensor is tared at construction, with the tool at rest in free space.
    """

    layout: ClassVar[dict[str, int]] = {
        "tool_position": 3,
        "measured_force": 3,
        "contact_force": 3,
        "estimated_k": 1,
        "estimated_mu": 1,
        "k_valid": 1,
        "mu_valid": 1,
        "slave_contact": 1,
        "backward_packets": 1,
        "protecting": 1,
        "property_updates": 1,
        "geometry_bytes": 1,
        "frame_errors": 1,
    }
    """The recorded series and their widths; the last four are counts so far, and
    ``geometry_bytes`` the coded geometry bytes sent so far."""

    def __init__(
        self,
        config: XuConfig,
        endpoint: Endpoint,
        force_rng: np.random.Generator,
        camera_rng: np.random.Generator,
        *,
        live: bool = False,
    ) -> None:
        self.world = world = build_book_plank_world(config.scene)
        place_tool(world, MAP_ORIGIN)
        settings = geometry_settings(config.remote, world.timestep)
        geometry: GeometryPipeline | GeometryWorker = (
            GeometryWorker(world.model, config.tof, camera_rng, settings)
            if config.remote.tof_latency or live
            else GeometryPipeline(ToFCamera(world, config.tof, camera_rng), settings)
        )
        codec = None if config.codec == "default" else config.codec
        self.remote = CloudRemoteSide(
            world,
            endpoint,
            CartesianController(config.slave),
            ForceSensor(world.tool_force_raw, config.force_noise, force_rng),
            Encoders(world, config.encoder_resolution),
            geometry,
            config.tof,
            ContactPropertyEstimator(config.estimator),
            config.remote,
            MAP_ORIGIN,
            POSITION_SCALE,
            codec,
            live,
        )
        self.remote.calibrate()
        self._endpoint = endpoint

    def schedule(self, scheduler: Scheduler, control: StepFn | None = None) -> None:
        """The robot site's components (:func:`~lagless.run.schedule_robot_site`)."""
        schedule_robot_site(scheduler, self.remote, self.world, control)

    def row(self) -> list[float]:
        """This tick's values of :attr:`layout`."""
        remote, world = self.remote, self.world
        props = remote.estimator.estimate
        return [
            *world.tool_position().tolist(),
            *remote.measured_force.tolist(),
            *world.contact_force().tolist(),
            props.k,
            props.mu,
            float(props.k_valid),
            float(props.mu_valid),
            float(remote.in_contact),
            float(self._endpoint.stats_out.sent_packets),
            float(remote.protecting),
            float(remote.property_updates),
            float(remote.geometry_bytes_sent),
            float(remote.frame_errors),
        ]

    def close(self) -> None:
        """Stop the perception workers, if any."""
        self.remote.close()


class XuLocalHalf(HalfDefaults):
    """The operator's site of ``xu_exploration`` (see the module notes).

    config: the scenario's parameters
    endpoint: the local side's end of the link
    live: build and swap the cloud off the haptic loop (a live run) instead of at once
    """

    layout: ClassVar[dict[str, int]] = {
        "operator_position": 3,
        "operator_velocity": 3,
        "hand_force": 3,
        "display_force": 3,
        "hip": 3,
        "proxy": 3,
        "rendered_k": 1,
        "rendered_mu": 1,
        "proxy_state": 1,
        "rejected_updates": 1,
    }
    """The recorded series and their widths; ``rejected_updates`` is a count so far."""

    def __init__(self, config: XuConfig, endpoint: Endpoint, *, live: bool = False) -> None:
        self.device = device = HapticDevice(preset(config.device))
        proxy = dataclasses.replace(config.proxy, max_force=device.params.max_force)
        self.feedback = CloudFeedback(
            proxy, config.blend_period, MAP_ORIGIN, POSITION_SCALE, deterministic=not live
        )
        self.local = LocalSide(device, endpoint, self.feedback, Rate(1))
        plan = exploration_plan(config.press_force, config.scene.tool_radius, config.scene)
        self.operator = ContourOperator(config.operator, plan, TICK)
        self.hands = OperatorLoop(self.operator, self.local, config.operator.hand_mass)

    def schedule(self, scheduler: Scheduler) -> None:
        """Add "operator", "local" and "device" to ``scheduler``, at the haptic rate."""
        self.hands.add_to(scheduler)

    def row(self) -> list[float]:
        """This tick's values of :attr:`layout`."""
        device, feedback = self.device, self.feedback
        k, mu = feedback.rendered
        state = feedback.state
        return [
            *device.position.tolist(),
            *device.velocity.tolist(),
            *self.hands.hand_force.tolist(),
            *device.force.tolist(),
            *feedback.hip(device.position).tolist(),
            *(state.proxy.tolist() if state is not None else _NAN3),
            k,
            mu,
            float(state.state) if state is not None else 0.0,
            float(feedback.rejected),
        ]

    def close(self) -> None:
        """Stop the cloud's threads, if any."""
        self.feedback.close()


_NAN3 = [math.nan] * 3
