"""``direct`` on the operator console's page (``lagless console direct``).

The task frame is the device's, relative to the robot's home [m]: the wall as the
operator's side knows it (its declared place, ``wall_distance``), the robot as the robot
side last reported it (one backward delay old), beside the handle, so that the delay shows
at a glance, and a marker where each reported contact began (the reported force over
0.5 N, until it is under 0.2 N).
"""

from __future__ import annotations

import numpy as np
import viser

from lagless.console.scene import ConsoleScene, ConsoleSite, Markers

__all__ = ["DirectScene"]

CONTACT_FORCE = (0.5, 0.2)  # [N]: a contact begins above the first, ends below the second


class DirectScene(ConsoleScene):
    """The wall, the reported robot and its contacts (module notes)."""

    def __init__(self, rig: ConsoleSite) -> None:
        super().__init__(rig)
        self.site = rig
        self.wall_x = float(rig.config.wall_distance)
        self.camera = ((self.wall_x - 0.16, -0.2, 0.12), (self.wall_x * 0.5, 0.0, 0.0))
        self._touching = False

    def add(self, scene: viser.SceneApi) -> None:
        self.wall = self.keep(
            scene.add_box(
                "/scene/wall",
                color=(150, 150, 170),
                dimensions=(0.01, 0.2, 0.2),
                position=(self.wall_x + 0.005, 0.0, 0.0),
                opacity=0.6,
            )
        )
        self.robot = self.keep(
            scene.add_icosphere("/remote/robot", radius=0.008, color=(255, 140, 0), opacity=0.8)
        )
        self.contacts = Markers(scene, "/remote/contacts", (255, 60, 60), 0.006)
        self.keep(self.contacts.handle)

    def update(self, now: float) -> None:
        reports = self.site.reports
        robot, force = reports.robot, reports.robot_force
        if robot is None:
            return
        self.robot.position = tuple(robot.tolist())
        pushing = 0.0 if force is None else float(np.linalg.norm(force))
        touching = pushing > CONTACT_FORCE[1] if self._touching else pushing > CONTACT_FORCE[0]
        if touching and not self._touching:
            self.contacts.mark(robot)
        self._touching = touching
        self.contacts.show()

    def status(self) -> tuple[str, ...]:
        return (f"**contacts reported** {self.contacts.count}",)
