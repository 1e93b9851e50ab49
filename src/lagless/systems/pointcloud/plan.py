"""The exploration of the point-cloud MMT paper's Fig. 11, as a plan for the simulated
operator, shared by ``xu_exploration`` and its wave-variable comparator.

The operator's device maps onto the robot's workspace as ``x_robot = MAP_ORIGIN +
POSITION_SCALE · x_device`` (world frame, metres): the Omega.6's ±8 cm cover the 26 cm from
point A on the book to point B on the plank. The plan (device frame): rest, move above A in
free space, press down onto the book at A and hold (t1-t2 of the paper's Table I), slide
across the book and over the boundary onto the plank (t2-t4), hold on the plank (t4-t5),
and leave the surface at B (after t5).
"""

from __future__ import annotations

import numpy as np

from lagless.operators import Waypoint
from lagless.systems.pointcloud.world import BookPlankParams, surface_height

__all__ = ["MAP_ORIGIN", "POINT_A", "POINT_B", "POSITION_SCALE", "exploration_plan", "to_device"]

MAP_ORIGIN = np.array((0.07, 0.0, 0.11))
"""The robot tool position the device origin maps to, world frame [m]."""
POSITION_SCALE = 2.0
"""Robot displacement per device displacement [-]."""
POINT_A = -0.06
"""World x of the first touch, on the book [m]."""
POINT_B = 0.20
"""World x where the tool leaves the plank [m]."""
_HOVER = 0.025  # height of the tool's underside above the surface before touching [m]
_PRESS = 0.006  # how far below the surface the press moves aim [m]


def to_device(x: float, z: float) -> tuple[float, float, float]:
    """The device position [m] that maps to the robot tool at world (x, 0, z) [m]."""
    dx, _, dz = ((np.array((x, 0.0, z)) - MAP_ORIGIN) / POSITION_SCALE).tolist()
    return (dx, 0.0, dz)


def exploration_plan(
    press_force: float, tool_radius: float = 0.01, scene: BookPlankParams | None = None
) -> tuple[Waypoint, ...]:
    """The Fig. 11 path: about 16.5 s, pressing with ``press_force`` [N] while in contact, over
    the scene ``scene`` (None: the default book and plank)."""
    scene = BookPlankParams() if scene is None else scene

    def at(x: float, offset: float) -> tuple[float, float, float]:
        return to_device(x, float(surface_height(x, scene)) + tool_radius + offset)

    a, b = POINT_A, POINT_B
    return (
        Waypoint((0.0, 0.0, 0.0), 0.5),
        Waypoint(at(a, _HOVER), 2.0),  # free space: the camera models the objects
        Waypoint(at(a, _HOVER), 1.0),  # held still: the model averages 25 frames
        Waypoint(at(a, -_PRESS), 1.5, True, press_force),  # touch A (t1)
        Waypoint(at(a, -_PRESS), 1.5, True, press_force),  # hold (t1-t2)
        Waypoint(at(0.1, -_PRESS), 3.0, True, press_force),  # slide on the book to its edge (t2-t3)
        Waypoint(at(b, -_PRESS), 3.0, True, press_force),  # on over the plank (t3-t4)
        Waypoint(at(b, -_PRESS), 1.5, True, press_force),  # hold on the plank (t4-t5)
        Waypoint(at(b, 2 * _HOVER), 1.5),  # leave at B (t5)
        Waypoint(at(b, 2 * _HOVER), 1.0),
    )
