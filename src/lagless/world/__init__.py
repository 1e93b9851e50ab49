"""The physical truth: the MuJoCo simulation and the scenes it runs.

:class:`World` wraps a model and its data with named, cheap accessors;
:func:`build_wall_world` builds the first scene (a 3-DOF Cartesian tool in front of a rigid
wall) from SI :class:`WallParams`.
"""

from lagless.world.wall import CONTACT_IMPEDANCE, WallParams, build_wall_world, contact_solref
from lagless.world.world import Contact, World

__all__ = [
    "CONTACT_IMPEDANCE",
    "Contact",
    "WallParams",
    "World",
    "build_wall_world",
    "contact_solref",
]
