"""The remote side of point-cloud model-mediated teleoperation (point-cloud MMT paper).

Like :mod:`lagless.remote`, it runs in two steps around each physics step:

* :meth:`CloudRemoteSide.control`, before it: take the newest operator command and drive
  the Cartesian impedance controller to it, with the force protection of eq. (13);
* :meth:`CloudRemoteSide.sense`, after it: read the encoders, the force/torque sensor and
  the ToF camera, and run the update controller of Fig. 7 (left):

  - in free space (``|f_s| < f_thres``, eq. (8)) the geometry: every ToF frame (50 fps) is
    prefiltered (median, temporal average over N = round(50 / r) frames, inpainting,
    Sec. III-C); at the rate r = min(2 + v_s, 25) Hz (eq. (4)) the filtered map, with the
    robot's own pixels removed, is quantised, stream-encoded and sent with the camera's pose;
  - in contact the physical properties: k and µ estimated from the force and the remote
    side's own copy of the sent cloud (Sec. III-E.2), sent when they change by more than a
    JND (eq. (9));
  - the position error compensation of Sec. IV: a shift of the whole model, sent to the
    local side and applied to the own copy alike.

Our additions, each a parameter with the paper's behaviour one setting away:

* Sec. IV's case 2 (over-estimation: the slave free, the master touching) also needs the
  slave to feel no more than ``touch_force`` and the master more than ``master_free_force``.
  As published (f_s <= f_thres, f_m > 0) it also holds during every touch-down, while the
  slave's force rises from 0 to f_thres and the master's (rendered with the initial k0) is
  already above 0: the model then moved 0.2-0.8 mm down at the first touch, all of it
  error, and k came out 10-15 % high wherever the tool went afterwards.
* the force sensor is tared over ``tare_samples`` readings: a tare of one reading keeps its
  noise (0.02 N per axis) as a bias of every later reading, up to 10 % of the friction
  force on the book.
* the geometry pipeline's ``prefilter`` (:mod:`lagless.systems.pointcloud.geometry`).

It touches the world only through its sensors and actuators; everything it tells the
local side is a :class:`~lagless.messages.ModelUpdate` (see :mod:`lagless.systems.pointcloud.cloud_feedback`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lagless.codecs.stream import DepthStreamEncoder
from lagless.config import check, param
from lagless.control import CartesianController
from lagless.link import Endpoint
from lagless.messages import NewestOnly, OperatorCommand
from lagless.safety.side import Actuated
from lagless.sensors import Encoders, ForceSensor
from lagless.systems.pointcloud.cloud_feedback import (
    CloudFrame,
    cloud_points,
    cloud_update,
    properties_update,
    shift_update,
)
from lagless.systems.pointcloud.cloud_model import CloudModel, ProcessTreeBuilder
from lagless.systems.pointcloud.contact_properties import ContactPropertyEstimator, contact_depth
from lagless.systems.pointcloud.force_protection import ModelShift, position_error_case, protect_velocity
from lagless.systems.pointcloud.geometry import (
    PREFILTERS,
    GeometryFrame,
    GeometryPipeline,
    GeometrySettings,
    GeometryWorker,
)
from lagless.systems.pointcloud.jnd import JndTrigger
from lagless.systems.pointcloud.local_surface import surface_at
from lagless.systems.pointcloud.self_filter import RobotShape
from lagless.systems.pointcloud.tof import ToFParams
from lagless.world import World

__all__ = ["CloudRemoteParams", "CloudRemoteSide", "geometry_settings"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class CloudRemoteParams:
    """The update controller and modelling of the remote side."""

    f_thres: float = param(0.3, "N", "contact threshold of eq. (8)", low=0.01, high=10.0)
    k_jnd: float = param(0.23, "-", "stiffness JND of eq. (9)", low=0.0, high=10.0)
    mu_jnd: float = param(0.10, "-", "friction JND of eq. (9)", low=0.0, high=10.0)
    tof_period: int = param(20, "ticks", "ToF frame period (20 ticks: 50 fps)", low=1, high=1000)
    depth_scale: float = param(1e-4, "m", "depth per count of the sent uint16 maps", low=1e-6, high=0.1)
    contact_radius: float = param(
        0.01, "m", "tool radius the modelling and the local proxy share (R2)", low=0.001, high=0.05
    )
    normal_radius: float = param(
        0.025, "m", "points within this of the tool centre give the normal and surface", low=0.005, high=0.1
    )
    edge_jump: float = param(
        0.015,
        "m",
        "depth step to a neighbour that marks a pixel as flying and removes it",
        low=0.001,
        high=1.0,
    )
    surface_reuse: float = param(
        0.0005, "m", "tool motion within which the surface fit at the tool is reused", low=0.0, high=0.01
    )
    new_view: float = param(
        0.05, "m", "camera motion after which a less averaged frame may replace the model", low=0.0, high=10.0
    )
    free_time: float = param(
        0.2, "s", "free space needed before geometry is sent again after a contact", low=0.0, high=10.0
    )
    self_dilation: int = param(1, "px", "pixels around the robot's outline also removed", low=0, high=20)
    plane_tolerance: float = param(
        0.004, "m", "points this far off the first plane fit are left out of the second", low=1e-4, high=0.1
    )
    self_margin: float = param(
        0.003, "m", "margin around the robot's own geometry removed from frames", low=0.0, high=0.1
    )
    rod_length: float = param(0.27, "m", "length of the tool's rod above the tool centre", low=0.0, high=1.0)
    rod_radius: float = param(0.006, "m", "radius of the tool's rod", low=0.0, high=0.05)
    normal: str = param(
        "pca",
        "-",
        "surface normal at the tool: pca (plane fit) or average (eq. (11))",
        choices=("pca", "average"),
    )
    tof_latency: int = param(
        0,
        "frames",
        "ToF frames from capture to a map's sending (1: the pipeline in a process of its own)",
        low=0,
        high=1,
    )
    compensation: bool = param(True, "-", "position error compensation and force protection (Sec. IV)")
    average_motion: float = param(
        0.001,
        "m",
        "camera motion that restarts the temporal average (10: never, as published)",
        low=0.0,
        high=10.0,
    )
    release_rate: float = param(
        0.005, "m/s", "rate at which depth held back by eq. (13) is given back", low=0.0, high=1.0
    )
    touch_force: float = param(
        0.1,
        "N",
        "Sec. IV's case 2 (over-estimation) only while the slave feels at most this (paper: f_thres)",
        low=0.0,
        high=10.0,
    )
    master_free_force: float = param(
        0.3,
        "N",
        "Sec. IV: the master counts as free below this force (paper: f_m ≈ 0; ours: f_thres, as the slave)",
        low=0.0,
        high=10.0,
    )
    tare_samples: int = param(
        1000,
        "readings",
        "readings the force sensor's tare averages (1: one, whose noise then biases every reading)",
        low=1,
        high=100000,
    )
    prefilter: str = param(
        "centred",
        "-",
        "paper (5x5 median of the valid pixels) or centred (robot silhouette out, whole windows only)",
        choices=PREFILTERS,
    )

    def __post_init__(self) -> None:
        check(self)


def geometry_settings(params: CloudRemoteParams, timestep: float) -> GeometrySettings:
    """The geometry pipeline's settings from the remote side's parameters."""
    p = params
    shape = RobotShape(p.contact_radius, p.rod_radius, p.rod_length, p.self_margin, p.self_dilation)
    return GeometrySettings(
        shape,
        p.edge_jump,
        p.average_motion,
        p.new_view,
        p.depth_scale,
        timestep,
        p.prefilter,  # type: ignore[arg-type]
    )


class CloudRemoteSide:
    """The robot site of point-cloud MMT (see the module docstring).

    world: the scene (only the robot's motors, encoders, force sensor and camera are used)
    endpoint: this side's end of the link
    controller: the tool's Cartesian impedance controller
    force_sensor, encoders, camera: the robot's sensors
    estimator: k and µ from contact samples; params: the update controller's parameters
    origin, scale: the device-to-robot mapping ``x = origin + scale · x_device`` [m], [-]
    codec: the depth codec of the geometry stream (None: the default)
    live: a live run's robot side: the geometry worker (if ``geometry`` is one) is asked for a
        map only when it has finished the last, and its maps are taken whenever they are
        ready, never waited for; the sent cloud's KD-tree is built in a process of its own
        (:class:`~lagless.systems.pointcloud.cloud_model.ProcessTreeBuilder`). So the
        control loop never waits for perception; which frames are used then depends on the
        machine's timing (a simulated run, ``live`` false, stays deterministic)
    """

    def __init__(
        self,
        world: World,
        endpoint: Endpoint,
        controller: CartesianController,
        force_sensor: ForceSensor,
        encoders: Encoders,
        geometry: GeometryPipeline | GeometryWorker,
        tof: ToFParams,
        estimator: ContactPropertyEstimator,
        params: CloudRemoteParams,
        origin: npt.ArrayLike,
        scale: float,
        codec: str | None = None,
        live: bool = False,
    ) -> None:
        self.world = world
        self.drives: Actuated = world  # the Cartesian drives (a safety layer may stand between)
        self.endpoint = endpoint
        self.controller = controller
        self.force_sensor = force_sensor
        self.encoders = encoders
        self.geometry = geometry
        self.tof = tof
        self.estimator = estimator
        self.params = params
        self.origin = np.asarray(origin, dtype=float)
        self.scale = float(scale)
        self.stream = DepthStreamEncoder(codec=codec)
        self.jnd = JndTrigger(params.k_jnd, params.mu_jnd, k0=estimator.params.k0, mu0=estimator.params.mu0)
        self.live = live
        self._trees = ProcessTreeBuilder() if live else None
        self.cloud = CloudModel(deterministic=not live, tree_builder=self._trees)  # what was sent
        self._discard = False  # the frame in the worker was asked for before a contact: drop it
        self.shift = ModelShift()
        self.revision = 0
        self.position, self.velocity = encoders.read()
        self.measured_force = np.zeros(3)
        self.in_contact = False
        self.protecting = False
        self.normal: FloatArray | None = None  # the cloud's outward normal at the tool, in contact
        self.penetration = 0.0
        self.geometry_bytes: list[int] = []  # per sent geometry frame
        self.geometry_bytes_sent = 0  # their sum
        self.property_updates = 0
        self._target = self.origin.copy()
        self.command = self.origin.copy()  # the position the controller is driving to now [m]
        self._target_velocity = np.zeros(3)
        self._master_force = np.zeros(3)
        self._commands = NewestOnly(OperatorCommand)
        self._last_contact = -math.inf  # when the tool last touched [s]
        self._surface_cache: tuple[int, FloatArray, tuple[FloatArray, FloatArray] | None] | None = None
        self._offset = 0.0  # eq. (13): depth of the master's command not followed, along n [m]
        self._offset_normal = np.array((0.0, 0.0, 1.0))

    @property
    def home(self) -> FloatArray:
        """Where the device origin maps in the world [m] (the ``origin``)."""
        return self.origin

    @property
    def position_scale(self) -> float:
        """Robot metres per device metre [-]."""
        return self.scale

    def calibrate(self) -> None:
        """Tare the force sensor over ``tare_samples`` readings; call it with the tool at rest
        in free space."""
        self.force_sensor.tare(self.params.tare_samples)

    # --- before the physics step -------------------------------------------------------
    def control(self, tick: int, t: float) -> None:
        """Take the newest command; drive the tool to it (eq. (13) in contact)."""
        for packet in self.endpoint.receive(t):
            msg = self._commands.take(packet)
            if msg is not None:
                self._target = self.origin + self.scale * np.array(msg.position)
                self._target_velocity = self.scale * np.array(msg.velocity)
                self._master_force = np.array(msg.force)
        target, velocity = self._target, self._target_velocity
        n = self.normal
        self.protecting = False
        if self.params.compensation and self.in_contact and n is not None:
            # eq. (13) on the commanded velocity: while the slave presses harder than the
            # master, the command does not follow the master into the object; the depth not
            # followed is kept as an offset along n, given back at a bounded rate afterwards
            protected = protect_velocity(
                velocity, self.measured_force, self._master_force, n, self.params.f_thres
            )
            self.protecting = protected.active
            step = self.world.timestep
            if protected.active:
                self._offset += max(0.0, -float(velocity @ n)) * step
            else:
                self._offset = max(0.0, self._offset - self.params.release_rate * step)
            self._offset_normal = n
            velocity = protected.velocity
        else:
            self._offset = max(0.0, self._offset - self.params.release_rate * self.world.timestep)
        if self._offset > 0.0:
            target = target + self._offset * self._offset_normal
        self.command = target
        force = self.controller.force(target, velocity, self.position, self.velocity)
        self.drives.apply_actuator_forces(force)

    # --- after the physics step --------------------------------------------------------
    def sense(self, tick: int, t: float) -> None:
        """Sensors, then the update controller (geometry in free space, k and µ in contact)."""
        now = t + self.world.timestep
        self.position, self.velocity = self.encoders.read()
        self.measured_force = self.force_sensor.read()
        magnitude = math.hypot(*self.measured_force.tolist())
        self.in_contact = magnitude > self.params.f_thres  # eq. (8)
        if self.in_contact:
            self._last_contact = now
            self._drop_geometry()
            self._model_contact(now)
        else:
            self.normal = None
            # our addition: a bounce is no free space; geometry resumes after free_time
            settled = now - self._last_contact >= self.params.free_time
            if settled and tick % self.params.tof_period == 0:
                self._model_geometry(tick, now)
        if self.params.compensation:
            self._compensate(now, magnitude)

    def _speed(self) -> float:
        return math.hypot(*self.velocity.tolist())

    @property
    def frame_errors(self) -> int:
        """ToF frames the geometry pipeline could not use (empty or invalid)."""
        return self.geometry.frame_errors

    def close(self) -> None:
        """Stop the geometry worker and the tree builder, if any (at the end of a run)."""
        if isinstance(self.geometry, GeometryWorker):
            self.geometry.close()
        self.cloud.close()
        if self._trees is not None:
            self._trees.close()

    def _model_geometry(self, tick: int, now: float) -> None:
        """One ToF frame through the geometry pipeline; send the map it gives, if any (one
        frame later when the pipeline runs in its worker)."""
        g = self.geometry
        if isinstance(g, GeometryWorker) and self.live:
            frame = None
            if g.pending and g.ready:
                frame = None if self._discard else g.collect()
                self._discard = False
            if not g.pending:
                g.submit(self.world.data, tick, self.position, self._speed())
        elif isinstance(g, GeometryWorker):
            frame = g.collect() if g.pending else None
            g.submit(self.world.data, tick, self.position, self._speed())
        else:
            frame = g.frame(tick, self.position, self._speed())
        if frame is not None:
            self._send_geometry(frame, now)

    def _drop_geometry(self) -> None:
        """In contact: no geometry goes out, and none is being made."""
        g = self.geometry
        if isinstance(g, GeometryWorker) and self.live:
            self._discard = g.pending > 0  # dropped when it comes: the loop does not wait for it
        elif isinstance(g, GeometryWorker):
            while g.pending:
                g.collect()

    def _send_geometry(self, frame: GeometryFrame, now: float) -> None:
        packet = self.stream.encode(frame.counts)
        tof = self.tof
        fx = fy = tof.focal_length
        cx, cy = tof.principal_point
        scale = self.params.depth_scale
        self.revision += 1
        update = cloud_update(self.revision, packet, frame.camera_in_world, (fx, fy, cx, cy), scale)
        self.endpoint.send(update, now)
        self.geometry_bytes.append(len(packet))
        self.geometry_bytes_sent += len(packet)
        sent = CloudFrame(frame.camera_in_world, fx, fy, cx, cy, scale, packet)
        self.cloud.submit(cloud_points(sent, frame.counts))
        self.shift.reset()  # the new frame replaces the shifted model

    def _surface(self) -> tuple[FloatArray, FloatArray] | None:
        """The cloud's outward normal and a surface point near the tool, from the points
        within ``normal_radius`` of its centre (:func:`lagless.systems.pointcloud.local_surface.surface_at`);
        None where the cloud has too few."""
        snapshot = self.cloud.current()
        tree = snapshot.tree
        if tree is None:
            return None
        # the cloud is static between updates: reuse the fit while the tool stays near
        cached = self._surface_cache
        if (
            cached is not None
            and cached[0] == snapshot.revision
            and float(np.linalg.norm(self.position - cached[1])) < self.params.surface_reuse
        ):
            return cached[2]
        p = self.params
        found = surface_at(snapshot, self.position, p.normal_radius, p.plane_tolerance, p.normal)  # type: ignore[arg-type]
        self._surface_cache = (snapshot.revision, self.position.copy(), found)
        return found

    def _model_contact(self, now: float) -> None:
        """One contact sample for k and µ; an update when they change by a JND (eq. (9))."""
        surface = self._surface()
        if surface is None:
            self.normal = None
            return
        n, point = surface
        self.normal = n
        # eq. (6): d by the estimator's method; by default how far the commanded position lies
        # below the surface of the cloud (the one the local side renders): k = f_n / d is then
        # the stiffness the operator must feel for the slave to press as hard as the model
        method = self.estimator.params.method
        depth = contact_depth(method, self.position, self.command, point, n, self.params.contact_radius)
        self.penetration = max(0.0, depth)
        props = self.estimator.step_inplace(self.measured_force, self.velocity, n, self.penetration)
        if not (props.k_valid or props.mu_valid):
            return
        if self.jnd.should_send(props.k, props.mu):
            self.jnd.sent(props.k, props.mu)
            self.revision += 1
            self.endpoint.send(properties_update(self.revision, props.k, props.mu), now)
            self.property_updates += 1

    def _compensate(self, now: float, slave_force: float) -> None:
        """Sec. IV: shift the model where it lies too deep or too high, here and locally."""
        p = self.params
        master = math.hypot(*self._master_force.tolist())
        case = position_error_case(slave_force, master, p.f_thres, p.master_free_force)
        if case == "over" and slave_force > p.touch_force:
            case = "none"  # our addition: a slave that feels a force is not in free space
        if case == "none":
            return
        surface = self._surface()
        if surface is None:
            return
        n, point = surface
        real = self.position - p.contact_radius * n if case == "under" else None
        step = self.shift.step_inplace(case, self._target, self._target_velocity, point, n, real)
        if not np.any(step.shift):
            return
        self.cloud.shift(step.shift)
        self.revision += 1
        self.endpoint.send(shift_update(self.revision, step.shift), now)
