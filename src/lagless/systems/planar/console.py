"""``willaert_estimator`` and ``willaert_bilateral`` on the operator console's page.

The task frame is the arm's, relative to its home [m], the plane of motion z = 0; the
handle is the device (scale 1). The page shows ``/model/plane``, the plane model the
operator's side renders (``willaert_bilateral``; the estimator scenario is unilateral and renders
no model, so none is shown), drawn as a wall 0.3 m wide through
the model's point along its normal; ``/model/proxy``, the proxy on it; ``/remote/robot``, the
robot as last reported; markers where each model update put the plane's point (green)
and where each contact began (red).
"""

from __future__ import annotations

import math

import numpy as np
import viser

from lagless.console.scene import ConsoleScene, ConsoleSite, Markers
from lagless.systems.planar.sides import PlanarLocalHalf

__all__ = ["PlaneScene"]


class PlaneScene(ConsoleScene):
    """The plane model, the proxy, the reported robot (module notes)."""

    axes = (True, True, False)  # a task in the plane: the handle moves in x and y

    camera = ((-0.3, -0.35, 0.3), (0.0, 0.05, 0.0))

    def __init__(self, rig: ConsoleSite) -> None:
        super().__init__(rig)
        self.site = rig
        half = rig.local
        if not isinstance(half, PlanarLocalHalf):
            raise TypeError(f"PlaneScene shows a willaert scenario, not {type(half).__name__}")
        self.half = half
        self._plane: tuple[list[float], list[float]] | None = None
        self._touching = False

    def add(self, scene: viser.SceneApi) -> None:
        self.plane = self.keep(
            scene.add_box(
                "/model/plane",
                color=(150, 150, 170),
                dimensions=(0.004, 0.3, 0.08),
                opacity=0.6,
                visible=False,
            )
        )
        self.proxy = self.keep(scene.add_icosphere("/model/proxy", radius=0.005, color=(60, 170, 90)))
        self.robot = self.keep(
            scene.add_icosphere(
                "/remote/robot", radius=0.008, color=(255, 140, 0), opacity=0.8, visible=False
            )
        )
        self.updates = Markers(scene, "/model/updates", (40, 200, 80), 0.006)
        self.contacts = Markers(scene, "/model/contacts", (230, 40, 40), 0.006)
        self.keep(self.updates.handle)
        self.keep(self.contacts.handle)

    def update(self, now: float) -> None:
        plane = self.half.plane
        if plane is not None:
            rendered = plane.rendered_plane
            if rendered is not None and rendered is not self._plane:
                if self._plane is None or rendered[0] != self._plane[0]:
                    self.updates.mark(np.array(rendered[0]))
                self._plane = rendered
                (px, py, pz), (nx, ny, _) = rendered
                yaw = math.atan2(ny, nx)
                self.plane.position = (px, py, pz)
                self.plane.wxyz = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
                self.plane.visible = True
            elif rendered is None:
                self.plane.visible = False
                self._plane = None
            self.proxy.position = tuple(plane.proxy_position.tolist())
            touching = plane.in_contact
            if touching and not self._touching:
                self.contacts.mark(plane.proxy_position.copy())
            self._touching = touching
        robot = self.site.reports.robot
        if robot is not None:
            self.robot.position = tuple(robot.tolist())
            self.robot.visible = True
        self.updates.show()
        self.contacts.show()

    def status(self) -> tuple[str, ...]:
        if self.half.plane is None:
            return ("**unilateral** (Fig. 3): no model is rendered; the robot's force is shown",)
        model = "a plane" if self._plane is not None else "none yet"
        return (
            f"**plane model** {model} · **updates** {self.updates.count} "
            f"· **contacts** {self.contacts.count}",
        )
