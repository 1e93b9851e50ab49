"""The physical truth: the MuJoCo simulation and the scenes it runs.

:class:`World` wraps a model and its data with named, cheap accessors;
:func:`build_wall_world` builds the first scene (a 3-DOF Cartesian tool in front of a rigid
wall) from SI :class:`WallParams`. :func:`build_curved_world` builds the curved-surface scene
(a compliant planar arm whose stick touches a rigid cylinder) from
:class:`CurvedSurfaceParams`, as an :class:`ArmWorld`.
"""

from lagless.world.arm_world import ArmWorld
from lagless.world.contact import CONTACT_IMPEDANCE, contact_solref
from lagless.world.curved import CurvedSurfaceParams, build_curved_world
from lagless.world.wall import WallParams, build_wall_world
from lagless.world.world import Contact, World

__all__ = [
    "CONTACT_IMPEDANCE",
    "ArmWorld",
    "Contact",
    "CurvedSurfaceParams",
    "WallParams",
    "World",
    "build_curved_world",
    "build_wall_world",
    "contact_solref",
]
