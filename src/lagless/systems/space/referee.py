"""The pod test-bed's catch referee: each new contact of the pod with the end effector judged
a catch or a hit (space paper, Sec. III-C.4 and IV-A).

When a new contact of the pod's hull with the effector begins, the relative normal speed of
the pod's contact point towards the effector face and the angle between the pod's catching
face and the effector face are taken from the state at the start of that step (just before
the contact force acts). If the speed is within ``[catch_speed_min, catch_speed_max]``, the
angle within ``±catch_angle`` and the gripper's centre within ``±catch_offset`` of the pod
face's centre along the face (a gripper off the face's middle lands partly beside it: an
improper contact, Sec. IV-A), the latch engages
(:meth:`lagless.systems.space.world.PodWorld.engage_latch`: a weld with the relative pose at
that instant holds the pod to the gripper). Otherwise the contact is a hit, and the pod
bounces off with the restitution of the contact's stiffness and damping. A contact ends
after 10 ms without touching.

Simplification: the catch is judged once, at the start of a contact, from the impact's
normal speed and face angle. The truss's collapse, its nonlinear spring and boom, the
outriggers' alignment and the adhesive's shear limit are not modelled; the latch closes at
once and holds until released.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from lagless.systems.space.world import PodWorld, PodWorldParams

__all__ = ["FACE_ANGLE", "SEPARATION_TICKS", "CatchReferee", "Impact", "wrap_angle"]

FACE_ANGLE = {"+x": 0.0, "+y": math.pi / 2, "-x": math.pi, "-y": -math.pi / 2}
"""Each pod face's outward normal, pod frame [rad]."""
SEPARATION_TICKS = 10
"""A contact ends after this many ticks without touching (10 ms)."""


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to [-π, π) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class Impact(NamedTuple):
    """The start of one end-effector contact with the pod, as the referee judged it.

    time: simulated time of the step in which the contact began [s]; normal_speed: the speed
    of the pod's contact point towards the effector face, along its normal, relative to the
    effector, just before the contact [m/s]; angle_error: the angle between the pod's catching
    face (the nearest one when any face catches) and the effector face, from face-on [rad];
    caught: whether the latch engaged (always False for the pad); offset: the pod's centre
    from the effector face's centre, along the face (to the normal's left) [m].
    """

    time: float
    normal_speed: float
    angle_error: float
    caught: bool
    offset: float = 0.0


class CatchReferee:
    """Judges the pod's contacts with the effector (see the module notes).

    params: the test-bed's parameters (the catch envelope, the effector's yaw, the catching
    face); can_latch: the effector has a latch (the gripper; the pad has none)
    """

    def __init__(self, params: PodWorldParams, can_latch: bool) -> None:
        self.params = params
        self.can_latch = can_latch
        psi = params.effector_yaw
        self._normal = np.array((math.cos(psi), math.sin(psi)))  # the effector face's outward normal
        self.reset()

    def reset(self) -> None:
        """No contact yet, nothing caught."""
        self.caught = False
        """Whether the latch holds the pod."""
        self.catch_time: float | None = None
        """Simulated time of the (last) catch [s], None until the pod is caught."""
        self.hits = 0
        """Contacts that began and did not latch."""
        self.impacts: list[Impact] = []
        """Every contact start, as judged."""
        self._touching = False
        self._apart = SEPARATION_TICKS

    def judge(self, world: PodWorld) -> None:
        """After a physics step of ``world``: judge a contact that began in it."""
        point = world.effector_contact()
        if point is None:
            self._apart += 1
            if self._apart >= SEPARATION_TICKS:
                self._touching = False
            return
        self._apart = 0
        if self._touching or self.caught:
            return
        self._touching = True
        speed, angle = self._approach(world, point)
        offset = self._offset(world)
        p = self.params
        catch = bool(
            self.can_latch
            and p.catch_speed_min <= speed <= p.catch_speed_max
            and abs(angle) <= p.catch_angle
            and abs(offset) <= p.catch_offset
        )
        t = world.pre_step_time
        self.impacts.append(Impact(t, speed, angle, catch, offset))
        if catch:
            world.engage_latch()
            self.caught = True
            self.catch_time = t
        else:
            self.hits += 1

    def _approach(self, world: PodWorld, point: np.ndarray) -> tuple[float, float]:
        """Normal approach speed [m/s] and face angle error [rad] from the pre-step state."""
        pose, v, (tool_vx, tool_vy) = world.pre_step_motion()
        rx = float(point[0]) - pose.x
        ry = float(point[1]) - pose.y
        rel = (v.vx - v.wz * ry - tool_vx, v.vy + v.wz * rx - tool_vy)
        speed = -(rel[0] * self._normal[0] + rel[1] * self._normal[1])
        psi = self.params.effector_yaw
        face = self.params.catch_face
        if face == "any":
            angle = wrap_angle(4.0 * (pose.yaw - psi - math.pi)) / 4.0  # nearest of the four faces
        else:
            angle = wrap_angle(pose.yaw + FACE_ANGLE[face] - psi - math.pi)
        return float(speed), angle

    def _offset(self, world: PodWorld) -> float:
        """The pod's centre from the effector face's centre, along the face (to the normal's
        left) [m], from the pre-step pod and the present effector."""
        pose, _, _ = world.pre_step_motion()
        tool = world.tool_position()
        dx = pose.x - float(tool[0])
        dy = pose.y - float(tool[1])
        return float(-dx * self._normal[1] + dy * self._normal[0])
