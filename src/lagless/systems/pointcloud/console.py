"""``xu_exploration`` and ``xu_wave`` on the operator console's page.

The task frame is the robot's world frame [m]; the handle maps into it as the operator's
side maps the device (the haptic interaction point, ``origin + scale · device``).

``xu_exploration`` (:class:`CloudScene`) shows the local model as the operator's side holds
it: ``/model/cloud``, the newest point cloud (at most :data:`SHOWN_POINTS` of its points,
evenly picked), with the age of its last update in the status panel; ``/model/proxy``, the
proxy the force is rendered from (the tool's size); markers where the handle was when each
model update arrived (green) and where each contact began (red). The robot site reports no
robot state in this scenario, only model updates, so there is no delayed robot to show.

``xu_wave`` (:class:`WaveScene`) has no local model: wave variables carry force and motion
only. Its page shows the handle and the force.
"""

from __future__ import annotations

import numpy as np
import viser

from lagless.console.scene import ConsoleScene, ConsoleSite, FloatArray, Markers
from lagless.systems.pointcloud.plan import MAP_ORIGIN, POSITION_SCALE
from lagless.systems.pointcloud.proxy import ContactState
from lagless.systems.pointcloud.sides import XuLocalHalf

__all__ = ["SHOWN_POINTS", "CloudScene", "WaveScene"]

SHOWN_POINTS = 20_000
"""The most points of the cloud the page shows (a larger cloud is thinned evenly)."""


class _ToolFrame(ConsoleScene):
    """The robot's world frame: the device mapped as the book-and-plank operator maps it."""

    camera = ((-0.35, -0.45, 0.35), (0.0, 0.0, 0.0))

    def to_task(self, device: FloatArray) -> FloatArray:
        task: FloatArray = MAP_ORIGIN + POSITION_SCALE * np.asarray(device, dtype=float)
        return task

    def to_device(self, task: FloatArray) -> FloatArray:
        device: FloatArray = (np.asarray(task, dtype=float) - MAP_ORIGIN) / POSITION_SCALE
        return device


class CloudScene(_ToolFrame):
    """The point cloud, the proxy, the updates and contacts (module notes)."""

    def __init__(self, rig: ConsoleSite) -> None:
        super().__init__(rig)
        half = rig.local
        if not isinstance(half, XuLocalHalf):
            raise TypeError(f"CloudScene shows xu_exploration, not {type(half).__name__}")
        self.half = half
        self.radius = float(rig.config.scene.tool_radius)
        self._revision = -1  # of the cloud shown
        self._update_revision = -1  # of the newest model update seen
        self._updated_at = float("nan")  # the run's time it was seen [s]
        self._touching = False
        self._now = 0.0  # the run's time of the last update [s]

    def add(self, scene: viser.SceneApi) -> None:
        self.cloud = self.keep(
            scene.add_point_cloud(
                "/model/cloud",
                points=np.zeros((1, 3), np.float32),
                colors=(120, 160, 200),
                point_size=0.003,
                visible=False,
            )
        )
        self.proxy = self.keep(
            scene.add_icosphere("/model/proxy", radius=self.radius, color=(60, 170, 90), opacity=0.7)
        )
        self.updates = Markers(scene, "/model/updates", (40, 200, 80), 0.006)
        self.contacts = Markers(scene, "/model/contacts", (230, 40, 40), 0.006)
        self.keep(self.updates.handle)
        self.keep(self.contacts.handle)

    def update(self, now: float) -> None:
        feedback = self.half.feedback
        snapshot = feedback.model.current()
        if snapshot.revision != self._revision and snapshot.size:
            self._revision = snapshot.revision
            points = snapshot.world_points()
            if len(points) > SHOWN_POINTS:
                points = points[:: -(-len(points) // SHOWN_POINTS)]
            self.cloud.points = points.astype(np.float32)
            self.cloud.visible = True
        hip = self.to_task(self.half.device.position.copy())
        if feedback.revision != self._update_revision:
            self._update_revision = feedback.revision
            self._updated_at = now
            self.updates.mark(hip)
        state = getattr(feedback, "state", None)
        if state is not None:
            self.proxy.position = tuple(np.asarray(state.proxy, dtype=float).tolist())
            touching = state.state is not ContactState.FREE
            if touching and not self._touching:
                self.contacts.mark(state.proxy)
            self._touching = touching
        self._now = now
        self.updates.show()
        self.contacts.show()

    def status(self) -> tuple[str, ...]:
        feedback = self.half.feedback
        snapshot = feedback.model.current()
        k, mu = feedback.rendered
        age = self._now - self._updated_at
        age_text = "no update yet" if np.isnan(age) else f"{age:.1f} s ago"
        return (
            f"**cloud** {snapshot.size} points · **last update** {age_text} · {self.updates.count} updates",
            f"**rendered** k {k:.0f} N/m, µ {mu:.2f} · **contacts** {self.contacts.count}",
        )


class WaveScene(_ToolFrame):
    """``xu_wave``: no local model to show (module notes)."""

    def status(self) -> tuple[str, ...]:
        return ("**wave variables**: no local model; the force comes over the link",)
