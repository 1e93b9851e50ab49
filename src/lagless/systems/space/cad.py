"""What the operator's side knows a priori of the test-bed: the paper's CAD models of the pod
and the end effectors, and their nominal compliance (space paper, Sec. III-C).

The local contact model is built from this declared description alone, never from the
remote world: the pod's hull follows the declared :class:`~.world.PodWorldParams` (its
length and width), the heights and the effector plates are the drawings' numbers below.
The scene file (``scenes/air_bearing_pod.xml``) holds the same numbers for the simulated
world; a test checks that the two agree, so that the default is no mismatch.
"""

from __future__ import annotations

from lagless.systems.space.local_contact import ContactLaw, PodShape
from lagless.systems.space.world import PodWorldParams

__all__ = [
    "EFFECTOR_HALF",
    "FACE_POINTS",
    "POD_CENTRE_HEIGHT",
    "POD_HALF_HEIGHT",
    "declared_contact",
    "declared_shape",
]

POD_HALF_HEIGHT = 0.05
"""Half the pod hull's height [m]."""
POD_CENTRE_HEIGHT = 0.06
"""The pod's centre above the floor, on its air bearings [m]."""
EFFECTOR_HALF = {"gripper": (0.005, 0.04, 0.03), "pad": (0.005, 0.03, 0.025)}
"""Half sizes of each end effector's plate: along its normal, across, up [m]."""
FACE_POINTS = 4
"""The points of a face-on contact in both engines: the effector face's corners."""


def declared_shape(world: PodWorldParams) -> PodShape:
    """The pod and the effector as the drawings give them, for the declared ``world``."""
    return PodShape(
        pod_half=(world.pod_length / 2, world.pod_width / 2, POD_HALF_HEIGHT),
        effector_half=EFFECTOR_HALF[world.effector],
        height=POD_CENTRE_HEIGHT,
    )


def declared_contact(world: PodWorldParams) -> ContactLaw:
    """The effector's nominal compliance, shared over its face's contact points, and the
    robot's peak force as the bound."""
    gripper = world.effector == "gripper"
    stiffness = world.gripper_stiffness if gripper else world.pad_stiffness
    damping = world.gripper_damping if gripper else world.pad_damping
    return ContactLaw(
        stiffness=stiffness / FACE_POINTS, damping=damping / FACE_POINTS, max_force=world.force_limit
    )
