"""What the operator's side knows a priori of the test-bed: the paper's CAD models of the pod
and the end effectors, their nominal compliance, and the robot's home (space paper, Sec.
III-C).

The local models are built from this declared description alone, never from the remote
world: the pod's mass, inertia and hull follow the declared :class:`~.world.PodWorldParams`
(:func:`declared_world`: the scenario's world parameters, changed by a :class:`CadMismatch`
if one is asked for), the heights, the effector plates and the home are the drawings'
numbers below. The scene file (``scenes/air_bearing_pod.xml``) holds the same numbers for
the simulated world; a test checks that the two agree, so that the default is no mismatch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.systems.space.local_contact import ContactLaw, PodShape
from lagless.systems.space.world import PodWorldParams

__all__ = [
    "EFFECTOR_HALF",
    "FACE_POINTS",
    "POD_CENTRE_HEIGHT",
    "POD_HALF_HEIGHT",
    "ROBOT_HOME",
    "CadMismatch",
    "declared_contact",
    "declared_shape",
    "declared_world",
    "robot_home",
]

POD_HALF_HEIGHT = 0.05
"""Half the pod hull's height [m]."""
POD_CENTRE_HEIGHT = 0.06
"""The pod's centre above the floor, on its air bearings [m]."""
EFFECTOR_HALF = {"gripper": (0.005, 0.04, 0.03), "pad": (0.005, 0.03, 0.025)}
"""Half sizes of each end effector's plate: along its normal, across, up [m]."""
FACE_POINTS = 4
"""The points of a face-on contact in both engines: the effector face's corners."""
ROBOT_HOME = (0.0, 0.0, POD_CENTRE_HEIGHT)
"""The robot's home [m], world frame: its effector face's centre with the slides at zero,
at the test-bed's origin and the pod's centre height (for both effectors and any yaw)."""


def robot_home() -> npt.NDArray[np.float64]:
    """:data:`ROBOT_HOME` as a new array (3,) [m]: the scenarios map the operator's device
    around it."""
    return np.array(ROBOT_HOME, dtype=np.float64)


@dataclass(frozen=True)
class CadMismatch:
    """How the operator side's description of the test-bed differs from the test-bed: each a
    factor on the true value (1: no mismatch, the default)."""

    pod_mass: float = param(1.0, "-", "declared pod mass per true mass", low=0.1, high=10.0)
    pod_inertia: float = param(1.0, "-", "declared pod inertia per true inertia", low=0.1, high=10.0)
    pod_size: float = param(1.0, "-", "declared hull length and width per true", low=0.5, high=2.0)
    stiffness: float = param(1.0, "-", "declared effector stiffness and damping per true", low=0.1, high=10.0)
    tilt: float = param(1.0, "-", "declared floor tilt per true tilt", low=-10.0, high=10.0)
    tracker_noise: float = param(
        1.0, "-", "tracker noise the UKF assumes per the tracker's true noise", low=0.1, high=10.0
    )

    def __post_init__(self) -> None:
        check(self)


def declared_world(world: PodWorldParams, mismatch: CadMismatch) -> PodWorldParams:
    """The test-bed as the operator's side declares it: ``world`` with ``mismatch``'s
    factors applied to the pod's mass, inertia, hull, floor tilt and the effectors'
    compliance."""
    m = mismatch
    return dataclasses.replace(
        world,
        pod_mass=world.pod_mass * m.pod_mass,
        pod_inertia=world.pod_inertia * m.pod_inertia,
        pod_length=world.pod_length * m.pod_size,
        pod_width=world.pod_width * m.pod_size,
        tilt_accel_x=world.tilt_accel_x * m.tilt,
        tilt_accel_y=world.tilt_accel_y * m.tilt,
        gripper_stiffness=world.gripper_stiffness * m.stiffness,
        gripper_damping=world.gripper_damping * m.stiffness,
        pad_stiffness=world.pad_stiffness * m.stiffness,
        pad_damping=world.pad_damping * m.stiffness,
    )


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
