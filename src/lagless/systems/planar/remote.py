"""The remote side of planar model-mediated teleoperation (vision-augmented MMT paper).

:class:`PlaneRemoteSide` drives the arm, reads its encoders, force sensor and stereo camera,
estimates the plane model from the five information sources, sends it back, and executes
the operator's task against it with the hybrid force/position law of eq. (4). It touches
the world only through its sensors and actuators.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
import numpy.typing as npt

from lagless.clock import Rate
from lagless.control import CartesianController, CartesianGains
from lagless.link import Endpoint
from lagless.messages import NewestOnly, OperatorCommand, RobotState, TaskCommand
from lagless.safety import Actuated
from lagless.sensors import ForceSensor
from lagless.systems.planar.arm_control import ArmForceController
from lagless.systems.planar.arm_world import ArmWorld, MotorEncoders
from lagless.systems.planar.hybrid import HybridGains, hybrid_force
from lagless.systems.planar.plane_model import plane_update
from lagless.systems.planar.selector import Frame, PlaneEstimator
from lagless.systems.planar.stereo import StereoCamera
from lagless.systems.planar.vision import VisionFrame
from lagless.systems.planar.vision_worker import VisionWorker

__all__ = ["ArmDrives", "PlaneCartesianView", "PlaneRemoteSide"]


class ArmDrives:
    """The arm's two motors, driven by a wanted tip force: the torques of the transposed
    Jacobian of the rigid model (:class:`ArmForceController`) at the joint angles the
    encoders read last (:attr:`joint_positions`, set by the remote side).

    world: the arm world (its motors); controller: the force-to-torque map
    """

    def __init__(self, world: ArmWorld, controller: ArmForceController) -> None:
        self.world = world
        self.controller = controller
        self.joint_positions = world.joint_positions()

    def apply_actuator_forces(self, force: npt.ArrayLike) -> None:
        """Drive the tip with ``force`` (x, y[, z]) [N], world frame; a z part is ignored (the
        arm moves in its horizontal plane)."""
        f = cast("Sequence[float]", force)
        self.world.apply_joint_torques(
            self.controller.torques(self.joint_positions, (float(f[0]), float(f[1])))
        )


class PlaneRemoteSide:
    """The robot site of planar model-mediated teleoperation (vision-augmented MMT paper).

    Every tick, around the physics step:

    * :meth:`control` takes the newest task and executes it: the hybrid force/position
      law of eq. (4) against the current model while the operator touches the model,
      position control otherwise (and for plain :class:`OperatorCommand` positions, in a
      unilateral setting);
    * :meth:`capture` (at the stereo rate) exposes a disparity image;
    * :meth:`sense` reads the encoders and the force sensor, runs the plane estimator
      (Sec. III-IV) and sends the model at the model rate and the robot state at the state
      rate.

    Positions on the link are in the task frame: world x/y minus ``origin`` (the tip's
    position when the device is at its origin), z = 0.

    world: the arm world (only its motors, encoders, force sensor and camera are used)
    endpoint: this side's end of the link
    force_sensor: the tip's force sensor
    camera: the stereo camera (in this process or in a vision worker), or None for no vision
    estimator: the plane estimator
    controller: turns a Cartesian force into motor torques (the side drives the arm
        through :attr:`drives`, an :class:`ArmDrives`)
    gains: the task-execution gains
    model_rate, state_rate: how often the model and the robot state are sent
    origin: the task frame's origin, world x/y [m]
    estimator_rate: how often the estimator runs (default every tick); a camera frame waits
        for its next run
    """

    def __init__(
        self,
        world: ArmWorld,
        endpoint: Endpoint,
        force_sensor: ForceSensor,
        camera: StereoCamera | VisionWorker | None,
        estimator: PlaneEstimator,
        controller: ArmForceController,
        gains: HybridGains,
        model_rate: Rate,
        state_rate: Rate,
        origin: np.ndarray,
        estimator_rate: Rate | None = None,
    ) -> None:
        self.world = world
        self.endpoint = endpoint
        self.force_sensor = force_sensor
        self.camera = camera
        self.estimator = estimator
        self._arm = ArmDrives(world, controller)
        self.drives: Actuated = self._arm
        self.kinematics = controller.kinematics
        self.gains = gains
        self.model_rate = model_rate
        self.state_rate = state_rate
        self.estimator_rate = Rate(1) if estimator_rate is None else estimator_rate
        self.origin = np.asarray(origin, dtype=float)[:2]
        self.encoders = MotorEncoders(world)
        self.height = self.kinematics.height  # the arm's working plane [m] (fixed)
        self._tasks = NewestOnly[TaskCommand | OperatorCommand](TaskCommand, OperatorCommand)
        self.task_position = self.origin.copy()  # x_task, world x/y [m]
        self.task_force = np.zeros(2)  # F_task [N]
        self.task_in_contact = False
        self._frame: Frame | VisionFrame | None = None  # for the next estimation step
        self.revision = 0
        self.position, self.velocity = self._encoders()
        self.measured_force = np.zeros(2)
        self.estimate = estimator.step(0.0, self.position, self.measured_force)

    def calibrate(self) -> None:
        """Tare the force sensor; call it with the arm at rest in free space."""
        self.force_sensor.tare()

    def _encoders(self) -> tuple[np.ndarray, np.ndarray]:
        """Tip position [m] and velocity [m/s], x/y world, from the motor encoders and the
        arm's rigid kinematics (the arm's compliance and backlash make them err)."""
        q, qd = self.encoders.read()
        self._arm.joint_positions = q
        return self.kinematics.tip_motion(q, qd)

    def control(self, tick: int, t: float) -> None:
        """Before the physics step: take the newest task, drive the motors."""
        for packet in self.endpoint.receive(t):
            msg = self._tasks.take(packet)
            if msg is None:
                continue
            self.task_position = self.origin + np.array(msg.position[:2])
            if isinstance(msg, TaskCommand):
                self.task_force = np.array(msg.force[:2])
                self.task_in_contact = msg.in_contact
        e = self.estimate
        normal = e.n if (self.task_in_contact and e.valid) else None
        force = hybrid_force(
            self.gains, self.task_position, self.task_force, self.position, self.velocity, normal
        )
        # The encoders as read after the last physics step: nothing has moved since.
        fx, fy = force.tolist()
        self.drives.apply_actuator_forces((fx, fy, 0.0))

    def capture(self, tick: int, t: float) -> None:
        """At the stereo rate: expose a disparity image, the tip where the encoders put it.
        A camera in this process gives it to the next estimation step; a
        :class:`~lagless.systems.planar.vision_worker.VisionWorker` searches it meanwhile,
        and its outcome goes
        to the estimation step after the next exposure."""
        camera = self.camera
        if camera is None:
            return
        tip = np.array([*self.position.tolist(), self.height])
        if isinstance(camera, VisionWorker):
            if camera.pending:
                self._frame = camera.collect()
            camera.submit(self.world.data, tip)
        else:
            self._frame = (camera.capture(), camera.camera, tip)

    def close(self) -> None:
        """Stop the vision worker, if any (at the end of a run)."""
        if isinstance(self.camera, VisionWorker):
            self.camera.close()

    def sense(self, tick: int, t: float) -> None:
        """After the physics step: sensors, estimation, and the messages to the local side."""
        now = t + self.world.timestep
        self.position, self.velocity = self._encoders()
        self.measured_force = self.force_sensor.read()[:2]
        if tick % self.estimator_rate.period == 0:
            self.estimate = self.estimator.step(now, self.position, self.measured_force, self._frame)
            self._frame = None
        if tick % self.model_rate.period == 0:
            self.revision += 1
            e = self.estimate
            if e.valid and e.p is not None and e.n is not None:
                point = np.array([*(e.p - self.origin).tolist(), 0.0])
                self.endpoint.send(plane_update(self.revision, point, np.array([*e.n.tolist(), 0.0])), now)
            else:
                self.endpoint.send(plane_update(self.revision, None, None), now)
        if tick % self.state_rate.period == 0:
            state = RobotState(
                (*(self.position - self.origin).tolist(), 0.0),  # type: ignore[arg-type]
                (*self.velocity.tolist(), 0.0),  # type: ignore[arg-type]
                (*self.measured_force.tolist(), 0.0),  # type: ignore[arg-type]
            )
            self.endpoint.send(state, now)


class PlaneCartesianView:
    """A :class:`PlaneRemoteSide` as the safety layer sees a Cartesian robot
    (:class:`~lagless.safety.CartesianSide`): positions in 3-D, the z the arm's working plane,
    its home the task frame's origin at that height, and a hold controller with the task
    execution's gains (no weight to carry: the arm moves in a horizontal plane).

    Its ``endpoint`` and ``drives`` are the side's own, so that the layer can stand between
    the side and its link and motors (:class:`~lagless.safety.SafeCommandedSide`).
    """

    def __init__(self, side: PlaneRemoteSide) -> None:
        self.side = side
        self.height = side.height
        g = side.gains
        self.controller = CartesianController(
            CartesianGains(stiffness=g.stiffness, damping=g.damping, mass=0.0, force_limit=g.force_limit)
        )
        self.home = np.array([*side.origin.tolist(), self.height])
        self.position_scale = 1.0

    @property
    def endpoint(self) -> Endpoint:
        return self.side.endpoint

    @endpoint.setter
    def endpoint(self, endpoint: Endpoint) -> None:
        self.side.endpoint = endpoint

    @property
    def drives(self) -> Actuated:
        return self.side.drives

    @drives.setter
    def drives(self, drives: Actuated) -> None:
        self.side.drives = drives

    @property
    def position(self) -> np.ndarray:
        """The tip's measured position [m], world frame, at the working plane's height."""
        return np.array([*self.side.position.tolist(), self.height])

    @property
    def velocity(self) -> np.ndarray:
        """The tip's measured velocity [m/s], none along z."""
        return np.array([*self.side.velocity.tolist(), 0.0])

    def control(self, tick: int, t: float) -> None:
        self.side.control(tick, t)

    def sense(self, tick: int, t: float) -> None:
        self.side.sense(tick, t)
