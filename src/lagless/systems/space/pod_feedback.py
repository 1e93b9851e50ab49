"""The local side's environment model of the space paper (Sec. II): what the operator sees
and feels of the free-floating pod.

At each sample of the local controller (every ``control_period`` haptic ticks: 2 ms, the
paper's 500 Hz, Sec. III-C.3), :class:`PodFeedback` (a :class:`lagless.local.Feedback`):

1. drives the virtual robot (:class:`lagless.systems.space.phantom.robot.VirtualRobot`) to where the
   device points (``x = origin + scale · x_device``, world frame);
2. advances the propagated model (:class:`lagless.systems.space.propagation.PodPropagator`) from the
   newest vision state, estimated from the delayed fiducial poses
   (:mod:`lagless.systems.space.pod_state`);
3. applies Fig. 3's switch (:class:`lagless.systems.space.switching.ModelSwitch`): while the
   virtual robot's end effector touches the propagated pod, the local model
   (:class:`lagless.systems.space.local_contact.LocalContactModel`, reset to the propagated state at
   the switch) takes over, and its contact force goes to the virtual robot and, opposite,
   to the device; in free space the device feels nothing;
4. feeds the display (:class:`lagless.systems.space.display.Display`) with the delayed and the
   predicted pod and robot (the local model's pod while it is active).

Every haptic tick the device gets the held contact force plus the virtual fixtures' force
(:mod:`lagless.systems.space.fixtures`), computed at the tick's device position. Each pose that
arrives is kept in :attr:`PodFeedback.arrivals` with its arrival time, so that another
estimator can be run on exactly the same inputs after the run.

Only decoded packets come in: :class:`~lagless.systems.space.remote.PodPose` (the fiducial poses) and
:class:`~lagless.messages.RobotState` (the remote robot, delayed).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lagless.clock import TICK
from lagless.errors import ConfigError
from lagless.messages import Message, OperatorCommand, Packet, PodPose, RobotState
from lagless.operators.device import HapticDevice
from lagless.systems.space.display import Display, PodView
from lagless.systems.space.fiducial import FiducialReading
from lagless.systems.space.fixtures import VirtualFixtures
from lagless.systems.space.local_contact import LocalContactModel
from lagless.systems.space.phantom.robot import VirtualRobot
from lagless.systems.space.pod import PodParams
from lagless.systems.space.pod_state import PodStateEstimator, model_state
from lagless.systems.space.propagation import (
    PaperLoopPropagator,
    PodMeasurement,
    PodPrediction,
    PodPropagator,
)
from lagless.systems.space.switching import ActiveModel, ModelSwitch

__all__ = ["PodFeedback"]

FloatArray = npt.NDArray[np.float64]


class PodFeedback:
    """The environment model of the module docstring.

    estimator: the pod-state estimator (the paper's Butterworth or the UKF);
    propagator: the propagated model (its delay: the round trip); robot: the virtual robot;
    local: the local contact model; switch: Fig. 3's rule; display: what the operator sees;
    origin, scale: the device-to-world mapping [m], [-]; effector_yaw: the direction the
    end effector's face points [rad]; pod: the pod's parameters (for the display's velocity);
    fixtures: the virtual fixtures on the device (None: none); control_period: haptic ticks
    per controller sample (2: 500 Hz); local_model: False keeps the propagated model through
    contact, as in the paper's catching experiment (Sec. IV-A: no contact mechanics, so the
    operator feels nothing and the shown pod goes on through the robot); max_force: bound
    on the force to the device [N] (its peak force)

    The virtual robot's position is the centre of the effector's contact face (as the remote
    robot's); the local model's effector box lies behind it, its centre half the box's depth
    back along the face's normal.
    """

    renders_model = True  # a local model: it stays valid while the link is down

    def __init__(
        self,
        estimator: PodStateEstimator,
        propagator: PodPropagator | PaperLoopPropagator,
        robot: VirtualRobot,
        local: LocalContactModel,
        switch: ModelSwitch,
        display: Display,
        origin: npt.ArrayLike,
        scale: float,
        effector_yaw: float,
        pod: PodParams,
        fixtures: VirtualFixtures | None = None,
        control_period: int = 2,
        local_model: bool = True,
        max_force: float = math.inf,
    ) -> None:
        self.estimator = estimator
        self.propagator = propagator
        self.robot = robot
        self.local = local
        self.switch = switch
        self.display = display
        self.origin = np.asarray(origin, dtype=float)
        x, y, z = self.origin.tolist()
        self._origin = (x, y, z)  # the same as plain floats, for the per-tick arithmetic
        self.scale = float(scale)
        self.effector_yaw = float(effector_yaw)
        self.pod = pod
        self.fixtures = fixtures
        self.local_model = bool(local_model)
        if not max_force > 0:
            raise ConfigError(f"max_force must be > 0 N, got {max_force!r}")
        self.max_force = float(max_force)
        if control_period < 1:
            raise ConfigError(f"control_period must be >= 1 tick, got {control_period}")
        self.control_period = int(control_period)
        depth = local.shape.effector_half[0]
        self._box_offset = -depth * np.array((math.cos(effector_yaw), math.sin(effector_yaw), 0.0))
        self._dt = self.control_period * TICK
        self._measurement: PodMeasurement | None = None  # the newest vision state, not yet used
        self.arrivals: list[tuple[float, FiducialReading]] = []
        """Every pose received: (arrival time [s], the reading), in arrival order."""
        self._unstamped: list[FiducialReading] = []
        self.prediction: PodPrediction | None = None  # the propagated model's, this sample
        self.contact_force = np.zeros(3)  # the local model's force on the effector [N], held
        self.in_contact = False  # the local model's effector touches its pod
        self.pod_delayed: PodView | None = None
        self.pod_shown: FloatArray | None = None  # the state of the model in use (6,)
        self._robot_delayed: tuple[float, float, float] | None = None  # device frame [m]
        self.effector = robot.position
        """The virtual robot's end effector at the last sample, world frame (3,) [m]."""
        self.force_out = np.zeros(3)  # on the device [N]
        self.model = ActiveModel.PROPAGATED

    def on_packet(self, packet: Packet) -> None:
        msg = packet.message
        if isinstance(msg, PodPose):
            reading = FiducialReading(msg.t, msg.x, msg.y, msg.yaw, packet.send_time)
            self._unstamped.append(reading)
            estimate = self.estimator.update(reading)
            if estimate.valid:
                self._measurement = PodMeasurement(estimate.t, model_state(estimate, self.pod))
                self.pod_delayed = PodView.from_estimate(estimate)
        elif isinstance(msg, RobotState):
            self._robot_delayed = msg.position  # mapped to the world when the display draws it

    @property
    def robot_delayed(self) -> FloatArray | None:
        """The newest remote robot position received, world frame (3,) [m]; None before one."""
        if self._robot_delayed is None:
            return None
        out: FloatArray = self.origin + self.scale * np.array(self._robot_delayed)
        return out

    def force(self, t: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        if self._unstamped:  # the poses handed over this tick arrived at t
            self.arrivals.extend((t, reading) for reading in self._unstamped)
            self._unstamped.clear()
        if round(t / TICK) % self.control_period == 0:
            self._sample(t, position)
        # the operator feels what the virtual robot feels, plus the fixtures (in plain floats)
        fx, fy, fz = self.contact_force.tolist()
        if self.fixtures is not None:
            gx, gy, gz = self.fixtures.force_floats(position, velocity)
            fx, fy, fz = fx + gx, fy + gy, fz + gz
        norm = math.hypot(fx, fy, fz)
        if norm > self.max_force:  # the device's peak: the direction kept
            scale = self.max_force / norm
            fx, fy, fz = fx * scale, fy * scale, fz * scale
        force = self.force_out = np.array((fx, fy, fz))
        return force

    def _sample(self, t: float, position: np.ndarray) -> None:
        """One sample of the local controller (the module docstring's steps 1-4)."""
        robot = self.robot
        (o0, o1, o2), s = self._origin, self.scale
        x0, x1, x2 = position.tolist()
        effector, effector_velocity = robot.track((o0 + s * x0, o1 + s * x1, o2 + s * x2), self._dt)
        self.effector = effector
        prediction = self.propagator.update(t, self._measurement)
        self._measurement = None
        self.prediction = prediction
        force = np.zeros(3)
        if prediction is not None:
            if not self.local_model:
                touching = False
            elif self.model is ActiveModel.LOCAL:  # contact in the model in use: the local one
                touching = self.in_contact
            else:
                touching = self.local.touching(
                    prediction.state, effector + self._box_offset, self.effector_yaw
                )
            step = self.switch.update(t, touching)
            if step.reset_local:
                self.local.reset(prediction.state)  # Fig. 3: no jump at the switch
            self.model = step.model
            if step.model is ActiveModel.LOCAL:
                box = effector + self._box_offset
                local = self.local.step(self._dt, box, effector_velocity, self.effector_yaw)
                force = local.force_on_effector
                self.pod_shown = local.state
                self.in_contact = local.contacts > 0
            else:
                self.pod_shown = prediction.state
                self.in_contact = False
        robot.apply_contact_force(force)
        self.contact_force = force
        display = self.display
        if display.due(t):
            shown = None if self.pod_shown is None else PodView.from_state(self.pod_shown, self.pod)
            local_view = shown if self.model is ActiveModel.LOCAL else None
            display.feed(
                t,
                pod_delayed=self.pod_delayed,
                pod_predicted=shown,
                robot_delayed=self.robot_delayed,
                robot_predicted=effector,
                pod_local=local_view,
            )

    def command(self, device: HapticDevice) -> Message:
        # the operator's force on the handle: the force the device resists it with (quasi-static)
        return OperatorCommand(
            tuple(device.position.tolist()),  # type: ignore[arg-type]
            tuple(device.velocity.tolist()),  # type: ignore[arg-type]
            _negated(device.force.tolist()),
        )


def _negated(v: list[float]) -> tuple[float, float, float]:
    a, b, c = v
    return -a, -b, -c
