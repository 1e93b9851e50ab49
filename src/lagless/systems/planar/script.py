"""The simulated operator's scripts of the ``willaert_*`` scenarios (Figs. 3 and 4), in the
task frame.

A script is written against the curved surface as the scenario declares it
(:class:`SurfaceLayout`, from the scene's parameters): the operator of the paper sees the
remote scene on video and knows roughly where the surface is. The layout comes from a
scene built from those parameters on the operator's own side, never from the remote
side's world.
"""

from __future__ import annotations

import math

import numpy as np

from lagless.operators import Waypoint
from lagless.systems.planar.arm_world import ArmWorld
from lagless.systems.planar.world import CurvedSurfaceParams, build_curved_world

__all__ = ["SurfaceLayout", "bilateral_plan", "estimator_plan"]


class SurfaceLayout:
    """The surface's arc in the task frame: the frame's origin is the tip's start position.

    world: a curved-surface scene at its start (built from the declared parameters by
    :meth:`declared`)
    """

    def __init__(self, world: ArmWorld) -> None:
        self._world = world
        self.origin = world.tip_position()[:2].copy()
        """The task frame's origin: the tip's start position, (x, y) world [m]."""
        self.tip_radius = world.tip_radius

    @classmethod
    def declared(cls, params: CurvedSurfaceParams) -> SurfaceLayout:
        """The layout of the scene that ``params`` declare."""
        return cls(build_curved_world(params))

    def task_point(self, angle_deg: float, offset: float) -> tuple[float, float, float]:
        """The task-frame point ``offset`` [m] outside the surface (negative: inside) for the
        tip's centre at the arc angle ``angle_deg`` [°] (positive on the camera's side)."""
        point = self._world.arc_point(math.radians(angle_deg), offset + self.tip_radius) - self.origin
        x, y = point.tolist()
        return (x, y, 0.0)

    def arc(self, angles: np.ndarray) -> np.ndarray:
        """The surface's points (N, 2) [m], task frame, at the arc angles ``angles`` [rad]."""
        return np.array([self._world.arc_point(a) - self.origin for a in angles])


def _slide(
    layout: SurfaceLayout,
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
            layout.task_point(start + (end - start) * k / steps, offset), duration / steps, press, press_force
        )
        for k in range(1, steps + 1)
    ]


def bilateral_plan(layout: SurfaceLayout, press_force: float) -> tuple[Waypoint, ...]:
    """The Fig. 4 exploration: a short touch on the side the camera sees at a grazing angle
    (-40°), a move to the well seen centre (+10°), a slide to +40° and back. Press moves aim
    8 mm inside the surface, with ``press_force`` [N]."""

    def at(angle: float, offset: float, duration: float, press: bool = False) -> Waypoint:
        return Waypoint(layout.task_point(angle, offset), duration, press, press_force)

    return (
        Waypoint((0.0, 0.0, 0.0), 0.5),
        at(-40, 0.02, 1.5),
        at(-40, -0.008, 1.0, press=True),
        at(-40, -0.008, 1.5, press=True),
        at(-40, 0.02, 1.0),
        at(10, 0.02, 1.5),
        at(10, -0.008, 1.5, press=True),
        at(10, -0.008, 1.0, press=True),
        *_slide(layout, 10, 40, -0.008, 3.0, True, press_force),
        *_slide(layout, 40, 10, -0.008, 3.0, True, press_force),
        at(10, 0.04, 1.0),
        Waypoint((0.0, 0.0, 0.0), 1.0),
    )


def estimator_plan(layout: SurfaceLayout, press_force: float) -> tuple[Waypoint, ...]:
    """The Fig. 3 recording: into contact within about 1 s, then slides along the arc from
    +35° to -55° and back, 6 mm inside the surface (the slave's position control presses)."""
    inside = -0.006
    return (
        Waypoint(layout.task_point(35, inside), 1.0),
        Waypoint(layout.task_point(35, inside), 1.0),
        *_slide(layout, 35, -55, inside, 5.0, False, press_force),
        *_slide(layout, -55, 35, inside, 5.0, False, press_force),
        *_slide(layout, 35, -10, inside, 3.0, False, press_force),
    )
