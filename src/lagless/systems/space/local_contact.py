"""The local environment model of the space paper (Sec. II-A): the pod's dynamics of eq. (1)
with contact mechanics, integrated with Bogacki-Shampine, computed on the local side once per
control sample.

MuJoCo is the contact engine (the paper used Bullet): a small scene holds the pod's shape
and the virtual robot's end effector, posed (never simulated by MuJoCo) from the pod state
and from the virtual robot; ``mj_collision`` finds every contact point between them
(multi-point contact: a flat face on a flat face gives several). The force at each point
follows a compliance law of the environment and robot, ``f = max(0, k d + b ḋ)`` along the
contact normal, d the penetration [m] and ḋ its rate [m/s] (the relative normal velocity of
the two bodies at the point); their sum is bounded by ``max_force`` (the robot cannot push
harder). The forces act on the pod (a force and a moment about its centre, in eq. (1)'s body
frame) and, opposite, on the virtual robot and so on the operator's device.

The dynamics are integrated with the Bogacki-Shampine RK3(2) method, the contact evaluated at
each stage (the end effector held where the virtual robot is at the sample's start:
simplification, its motion within one 2 ms step is neglected).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.systems.space.integrators import bogacki_shampine_step
from lagless.systems.space.pod import PodParams, pod_dynamics

__all__ = ["ContactLaw", "LocalContactModel", "LocalStep", "PodShape"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ContactLaw:
    """The compliance of the environment and robot at a contact point."""

    stiffness: float = param(2000.0, "N/m", "normal stiffness k per contact point", low=1.0, high=1e6)
    damping: float = param(5.0, "N·s/m", "normal damping b per contact point", low=0.0, high=1e4)
    max_force: float = param(
        8.5, "N", "bound on the total contact force (the robot's peak force)", low=0.01, high=1e4
    )

    def __post_init__(self) -> None:
        check(self)


@dataclass(frozen=True)
class PodShape:
    """The shapes in contact: the pod as a box (half sizes [m]) at the working height, and
    the end effector as a box (a gripper face or a pad, half sizes [m])."""

    pod_half: tuple[float, float, float] = (0.075, 0.075, 0.05)
    effector_half: tuple[float, float, float] = (0.005, 0.04, 0.03)
    height: float = 0.05  # of the pod's centre above the floor [m]

    def __post_init__(self) -> None:
        for name in ("pod_half", "effector_half"):
            sizes = getattr(self, name)
            if len(sizes) != 3 or not all(math.isfinite(s) and s > 0 for s in sizes):
                raise ConfigError(f"{name} [m] must be three sizes > 0, got {sizes!r}")


class LocalStep(NamedTuple):
    """One sample of the local model: the new pod state (6,), the force the pod exerted on
    the end effector over the step (3,) world frame [N] (for the virtual robot and the
    device), and the number of contact points at the new state."""

    state: FloatArray
    force_on_effector: FloatArray
    contacts: int


def _scene(shape: PodShape) -> mujoco.MjModel:
    px, py, pz = shape.pod_half
    ex, ey, ez = shape.effector_half
    return mujoco.MjModel.from_xml_string(f"""
    <mujoco>
      <worldbody>
        <body name="pod"><freejoint/><geom name="pod" type="box" size="{px} {py} {pz}"/></body>
        <body name="effector"><freejoint/>
          <geom name="effector" type="box" size="{ex} {ey} {ez}"/></body>
      </worldbody>
    </mujoco>""")


class LocalContactModel:
    """The pod and the end effector in contact (see the module docstring).

    pod: the pod's parameters; law: the contact compliance; shape: the geometry
    """

    def __init__(self, pod: PodParams, law: ContactLaw, shape: PodShape) -> None:
        self.pod = pod
        self.law = law
        self.shape = shape
        self.model = _scene(shape)
        self.data = mujoco.MjData(self.model)
        # both bodies are posed, never simulated: their free joints only make MuJoCo look
        # for contacts between them (it skips pairs of bodies fixed to the world)
        self._pod_q = int(self.model.jnt_qposadr[self.model.body("pod").jntadr[0]])
        self._effector_q = int(self.model.jnt_qposadr[self.model.body("effector").jntadr[0]])
        self._pod_geom = self.model.geom("pod").id
        self._force6 = np.zeros(6)
        self.state = np.zeros(6)
        self._effector = np.zeros(3)
        self._effector_velocity = np.zeros(3)
        self._effector_yaw = 0.0
        # the sum of the two shapes' bounding-circle radii in the plane [m]
        self._reach = math.hypot(*shape.pod_half[:2]) + math.hypot(*shape.effector_half[:2])

    def reset(self, state: npt.ArrayLike) -> None:
        """Start from ``state`` (6,), the propagated model's at the switch (Fig. 3)."""
        x = np.array(state, dtype=float).reshape(-1)
        if x.shape != (6,) or not np.isfinite(x).all():
            raise ConfigError(f"a pod state must be 6 finite numbers, got {state!r}")
        self.state = x

    def touching(self, state: npt.ArrayLike, effector: npt.ArrayLike, effector_yaw: float = 0.0) -> bool:
        """Whether the end effector at ``effector`` (3,) [m] touches a pod in ``state`` (6,)
        (what Fig. 3's switch asks of the propagated model); the model's own state is kept."""
        x = np.array(state, dtype=float).reshape(-1)
        e = np.array(effector, dtype=float).reshape(-1)
        if x.shape != (6,) or e.shape != (3,):
            return False
        x0, x1, *_ = xs = x.tolist()
        e0, e1, _ = es = e.tolist()
        if not math.isfinite(sum(xs) + sum(es)):  # NaN, inf, or so large that it overflows: far away
            return False
        if math.hypot(x0 - e0, x1 - e1) > self._reach:  # bounding circles apart: no contact
            return False
        self._effector, self._effector_yaw = e, float(effector_yaw)
        self._pose(x)
        return any(float(self.data.contact[i].dist) < 0.0 for i in range(int(self.data.ncon)))

    def _pose(self, x: FloatArray) -> None:
        q = self.data.qpos
        half = 0.5 * x[2]
        q[self._pod_q : self._pod_q + 7] = (
            x[0],
            x[1],
            self.shape.height,
            math.cos(half),
            0.0,
            0.0,
            math.sin(half),
        )
        half = 0.5 * self._effector_yaw
        e = self._effector
        q[self._effector_q : self._effector_q + 7] = (
            e[0],
            e[1],
            e[2],
            math.cos(half),
            0.0,
            0.0,
            math.sin(half),
        )
        d = self.data
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_collision(self.model, d)

    def _wrench(self, x: FloatArray) -> tuple[FloatArray, float, FloatArray, int]:
        """The force (world, on the pod) and moment about its centre from the contacts of the
        pod posed at ``x``, the force in eq. (1)'s body frame, and the contact count."""
        self._pose(x)
        d = self.data
        c, s = math.cos(x[2]), math.sin(x[2])
        # the pod's world velocity (eq. (1): ṗ = R(θ) v') and yaw rate
        v_pod = np.array((c * x[3] - s * x[4], s * x[3] + c * x[4], 0.0))
        total = np.zeros(3)
        moment = 0.0
        centre = np.array((x[0], x[1], self.shape.height))
        for i in range(int(d.ncon)):
            contact = d.contact[i]
            depth = -float(contact.dist)
            if depth <= 0.0:
                continue
            normal = np.array(contact.frame[:3])  # from geom1 to geom2
            if int(contact.geom1) == self._pod_geom:
                normal = -normal  # now: from the effector into the pod
            r = np.array(contact.pos) - centre
            v_point = v_pod + x[5] * np.array((-r[1], r[0], 0.0))
            closing = float((self._effector_velocity - v_point) @ normal)  # ḋ: the effector moving in
            f = max(0.0, self.law.stiffness * depth + self.law.damping * closing)
            force = f * normal  # on the pod
            total += force
            moment += r[0] * force[1] - r[1] * force[0]
        # Bound the total (force and moment scaled alike): a pod whose prediction jumped deep
        # into the end effector is pushed out at the robot's peak force, not launched by k d.
        norm = float(np.linalg.norm(total))
        if norm > self.law.max_force:
            scale = self.law.max_force / norm
            total, moment = total * scale, moment * scale
        body = np.array((c * total[0] + s * total[1], -s * total[0] + c * total[1]))  # R(θ)ᵀ F
        return total, moment, body, int(d.ncon)

    def step(
        self, dt: float, effector: npt.ArrayLike, effector_velocity: npt.ArrayLike, effector_yaw: float = 0.0
    ) -> LocalStep:
        """Advance by ``dt`` [s] with the end effector at ``effector`` (3,) [m], moving at
        ``effector_velocity`` (3,) [m/s], turned ``effector_yaw`` [rad] about the vertical."""
        e = np.array(effector, dtype=float).reshape(-1)
        v = np.array(effector_velocity, dtype=float).reshape(-1)
        if e.shape != (3,) or v.shape != (3,) or not (np.isfinite(e).all() and np.isfinite(v).all()):
            # a bad sample: hold the pod where it is, push nothing (never a NaN force)
            return LocalStep(self.state.copy(), np.zeros(3), 0)
        self._effector, self._effector_velocity, self._effector_yaw = e, v, float(effector_yaw)

        forces: list[FloatArray] = []

        def f(x: FloatArray) -> FloatArray:
            total, moment, body, _ = self._wrench(x)
            forces.append(total)
            return pod_dynamics(x, self.pod, body, moment)

        self.state, _ = bogacki_shampine_step(f, self.state, dt)
        # the force over the step as the method weighs its stages (2/9, 1/3, 4/9): the
        # impulse the pod took, so the robot and the device get its opposite
        mean = (2.0 / 9.0) * forces[0] + (1.0 / 3.0) * forces[1] + (4.0 / 9.0) * forces[2]
        count = int(self.data.ncon)  # of the last evaluation, at the new state
        return LocalStep(self.state.copy(), -mean, count)
