"""``catching`` and ``contact`` on the operator console's page.

The task frame is the test-bed's (world) frame [m]; the handle maps into it as the
operator's side maps the device (``robot = origin + scale · device`` in x, y; device z
scaled about the working height). The page shows:

* ``/model/pod`` and ``/model/robot``: the pod and the gripper as the display shows them
  in the run's mode (``full``: the propagated pod, or the local contact model while it is
  active, and the virtual robot; ``robot_only``: the delayed pod, the virtual robot;
  ``none``: both delayed), at the display's rate;
* ``/remote/pod`` and ``/remote/robot``: the pod as last seen by the robot site's camera and
  the robot as last reported, translucent, so that the prediction's lead over the delayed
  truth shows at a glance;
* markers where the local contact model's contacts began (red) and where the model
  switched (violet).
"""

from __future__ import annotations

import math

import numpy as np
import viser

from lagless.console.scene import ConsoleScene, ConsoleSite, FloatArray, Markers
from lagless.systems.space.halves import PodLocalHalf
from lagless.systems.space.switching import ActiveModel

__all__ = ["PodScene"]

POD_COLOR = (70, 110, 220)
ROBOT_COLOR = (60, 170, 90)
DELAYED_COLOR = (255, 140, 0)


def _yaw(angle: float) -> tuple[float, float, float, float]:
    """The quaternion (w, x, y, z) of a turn by ``angle`` [rad] about z."""
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


class PodScene(ConsoleScene):
    """The pod and the robot, shown and delayed (module notes)."""

    axes = (True, True, False)  # a task in the plane: the handle moves in x and y
    handle_scale = 0.15

    def __init__(self, rig: ConsoleSite) -> None:
        super().__init__(rig)
        half = rig.local
        if not isinstance(half, PodLocalHalf):
            raise TypeError(f"PodScene shows a space trial, not {type(half).__name__}")
        self.half = half
        self.height = half.shape.height
        self.mode = str(half.feedback.display.mode.value)
        x, y = (float(v) for v in half.feedback.origin[:2])  # the robot's home
        # the test-bed from behind the robot: the pods come from up to 1.4 m in front of it
        self.camera = ((x + 0.2, y - 0.75, 0.85), (x + 0.2, y + 0.45, self.height))
        self.grid = (x + 0.3, y + 0.5, 2.0)
        self._touching = False
        self._switches = 0

    def to_task(self, device: FloatArray) -> FloatArray:
        m = self.half.mapping
        d = np.asarray(device, dtype=float)
        x, y = m.to_world(d).tolist()
        return np.array((x, y, self.height + m.scale * (float(d[2]) - m.height)))

    def to_device(self, task: FloatArray) -> FloatArray:
        m = self.half.mapping
        w = np.asarray(task, dtype=float)
        d = m.to_device(w[:2])
        d[2] = m.height + (float(w[2]) - self.height) / m.scale
        return d

    def add(self, scene: viser.SceneApi) -> None:
        shape = self.half.shape
        pod = np.multiply(2.0, shape.pod_half)
        plate = np.multiply(2.0, shape.effector_half)
        self.pod = self.keep(scene.add_box("/model/pod", color=POD_COLOR, dimensions=pod, visible=False))
        self.pod_seen = self.keep(
            scene.add_box("/remote/pod", color=DELAYED_COLOR, dimensions=pod, opacity=0.35, visible=False)
        )
        self.robot = self.keep(
            scene.add_box("/model/robot", color=ROBOT_COLOR, dimensions=plate, visible=False)
        )
        self.robot_seen = self.keep(
            scene.add_box("/remote/robot", color=DELAYED_COLOR, dimensions=plate, opacity=0.35, visible=False)
        )
        self.contacts = Markers(scene, "/model/contacts", (230, 40, 40), 0.01)
        self.switched = Markers(scene, "/model/switches", (150, 60, 200), 0.012)
        self.keep(self.contacts.handle)
        self.keep(self.switched.handle)

    def update(self, now: float) -> None:
        feedback = self.half.feedback
        yaw = _yaw(feedback.effector_yaw)
        frame = feedback.display.shown(now)
        if frame.pod_known:
            self.pod.position = (*frame.pod_position.tolist(), self.height)
            self.pod.wxyz = _yaw(frame.pod_yaw)
            self.pod.visible = True
        if np.isfinite(frame.robot_position).all():
            self.robot.position = (*frame.robot_position.tolist(), self.height)
            self.robot.wxyz = yaw
            self.robot.visible = True
        seen = feedback.pod_delayed
        if seen is not None:
            self.pod_seen.position = (*seen.position.tolist(), self.height)
            self.pod_seen.wxyz = _yaw(seen.yaw)
            self.pod_seen.visible = True
        robot = feedback.robot_delayed
        if robot is not None:
            self.robot_seen.position = (float(robot[0]), float(robot[1]), self.height)
            self.robot_seen.wxyz = yaw
            self.robot_seen.visible = True
        effector = np.asarray(feedback.effector, dtype=float)
        touching = bool(feedback.in_contact)
        if touching and not self._touching:
            self.contacts.mark(effector)
        self._touching = touching
        switches = int(feedback.switch.switches)
        if switches > self._switches:
            self.switched.mark(effector)
        self._switches = switches
        self.contacts.show()
        self.switched.show()

    def status(self) -> tuple[str, ...]:
        feedback = self.half.feedback
        prediction = feedback.prediction
        model = "local contact model" if feedback.model is ActiveModel.LOCAL else "propagated model"
        lead = "no prediction yet" if prediction is None else f"predicted to t = {prediction.time:.2f} s"
        return (
            f"**display** {self.mode} · **model** {model} · {lead}",
            f"**contacts** {self.contacts.count} · **switches** {self._switches}",
        )
