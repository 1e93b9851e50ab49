"""The physical truth: what every system's MuJoCo scene is built on.

:class:`World` wraps a model and its data with named, cheap accessors (the robot's joints,
its tool, its contacts); :func:`contact_solref` gives a contact an SI stiffness and damping.
Each scene lives with its system (``lagless.systems.*.world`` and its ``scenes/`` folder).
"""

from lagless.world.contact import CONTACT_IMPEDANCE, contact_solref
from lagless.world.world import Contact, World

__all__ = [
    "CONTACT_IMPEDANCE",
    "Contact",
    "World",
    "contact_solref",
]
