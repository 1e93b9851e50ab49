"""The virtual (local) robot of the space-pod paper: a PHANToM Premium 1.5 under joint PID.

Sec. III-C.2 of the space-pod paper: the local robot is a PHANToM Premium 1.5A with the
dynamic model of Abbott's thesis (its ref. [16]; here Cavusoglu et al. 2002's closed form,
see :mod:`lagless.systems.space.phantom.dynamics`), in joint coordinates, with one PID per joint,
a static torque offset on joint 2 and an open-loop gain on joint 3's desired angle; the
contact forces of the local model act on it as joint torques τ = Jᵀ F. This module holds
the kinematics and :class:`VirtualRobot`; the parameters, the dynamics and the PID are in
:mod:`~lagless.systems.space.phantom.params`, :mod:`~lagless.systems.space.phantom.dynamics` and
:mod:`~lagless.systems.space.phantom.pid`, re-exported here.

Conventions (Cavusoglu et al. 2002's joint angles):

- q1: base yaw about the vertical axis, positive counter-clockwise seen from above;
- q2: upper-arm elevation above the horizontal, positive up;
- q3: forearm angle from the downward vertical, positive swinging the tip forward (the
  parallelogram drives it directly, so q3 is absolute, not relative to the upper arm).

The home pose q = 0 has the upper arm horizontal and the forearm hanging straight down. The
end-effector point is the forearm's end (the gimbal centre). Its frame: origin at the
shoulder (where the yaw axis meets the q2 and q3 axes) plus ``base``; z up, x forward (the
arm's direction at q1 = 0), y = z x x::

    r = l1 cos q2 + l2 sin q3                       (horizontal reach)
    p = base + (r cos q1, r sin q1, l1 sin q2 - l2 cos q3)

Cavusoglu's own Cartesian frame (y up, z towards the user, origin at the tip in the home
pose) is this one permuted and shifted: x = z_C + l1, y = x_C, z = y_C - l2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError
from lagless.systems.space.phantom import kernels as kernels
from lagless.systems.space.phantom.dynamics import MAX_RATE, PhantomDynamics
from lagless.systems.space.phantom.params import PhantomParams, vec3
from lagless.systems.space.phantom.pid import PhantomJointPID, PhantomPIDGains

__all__ = [
    "PhantomDynamics",
    "PhantomJointPID",
    "PhantomKinematics",
    "PhantomPIDGains",
    "PhantomParams",
    "VirtualRobot",
]

FloatArray = npt.NDArray[np.float64]


class PhantomKinematics:
    """Forward kinematics, Jacobian and inverse of the PHANToM (conventions: module docstring).

    l1, l2: upper-arm and forearm lengths [m]; base: the shoulder point, world frame (3,) [m];
    q23_range: the least and most q2 - q3 [rad] (the parallelogram's limits), which bound the
    reach: the elbow angle between the links is δ = q2 - q3 + π/2.
    """

    def __init__(
        self,
        l1: float = 0.215,
        l2: float = 0.170,
        base: Sequence[float] = (0.0, 0.0, 0.0),
        q23_range: tuple[float, float] = (-55 * math.pi / 180, 65 * math.pi / 180),
    ) -> None:
        self.l1, self.l2 = float(l1), float(l2)
        self._base = np.array(vec3(base, "base [m]"))
        lo, hi = (float(v) for v in q23_range)
        if not (self.l1 > 0 and self.l2 > 0 and all(math.isfinite(v) for v in self._base)):
            raise ConfigError(f"l1, l2 [m] must be > 0 and base [m] finite, got {l1!r}, {l2!r}, {base!r}")
        if not (-math.pi / 2 < lo < hi < math.pi / 2):
            raise ConfigError(f"q23_range [rad] must be lo < hi within (-π/2, π/2), got {q23_range!r}")
        # reach: shoulder-to-tip distance in the arm's plane, at the elbow angles π/2 + hi and π/2 + lo
        self.reach = (self._distance(math.pi / 2 + hi), self._distance(math.pi / 2 + lo))

    @classmethod
    def from_params(cls, params: PhantomParams, base: Sequence[float] = (0.0, 0.0, 0.0)) -> PhantomKinematics:
        """The kinematics of the arm described by ``params``."""
        return cls(params.l1, params.l2, base, (params.q23_min, params.q23_max))

    @property
    def base(self) -> FloatArray:
        """The shoulder point (3,) world [m]."""
        return self._base.copy()

    def _distance(self, elbow: float) -> float:
        return math.sqrt(self.l1**2 + self.l2**2 + 2 * self.l1 * self.l2 * math.cos(elbow))

    def position(self, q: npt.ArrayLike) -> FloatArray:
        """The end-effector position (3,) world [m] at joint angles ``q`` (3,) [rad]."""
        q1, q2, q3 = vec3(q, "q [rad]")
        return np.array(kernels.tip_position(self.l1, self.l2, self._base, q1, q2, q3))

    def velocity(self, q: npt.ArrayLike, qdot: npt.ArrayLike) -> FloatArray:
        """The end-effector velocity ``J(q) q̇`` (3,) world [m/s] (:meth:`jacobian`'s product,
        in plain floats)."""
        q1, q2, q3 = vec3(q, "q [rad]")
        w1, w2, w3 = vec3(qdot, "qdot [rad/s]")
        return np.array(kernels.tip_velocity(self.l1, self.l2, q1, q2, q3, w1, w2, w3))

    def jacobian(self, q: npt.ArrayLike) -> FloatArray:
        """``∂p/∂q`` (3, 3) [m/rad] at ``q`` (3,) [rad]: end-effector velocity = J @ q̇."""
        q1, q2, q3 = vec3(q, "q [rad]")
        return np.array(kernels.jacobian(self.l1, self.l2, q1, q2, q3)).reshape(3, 3)

    def inverse(self, point: npt.ArrayLike, *, clamp: bool = False, q1_ref: float = 0.0) -> FloatArray:
        """Joint angles (3,) [rad] that put the end effector at ``point`` (3,) world [m].

        The elbow branch is the PHANToM's (elbow angle δ in (0, π)); the base yaw faces the
        point (horizontal reach r >= 0), or is ``q1_ref`` [rad] for a point on the yaw axis. A
        point outside :attr:`reach` raises :class:`ConfigError`, or with ``clamp`` is moved
        radially from the shoulder onto the reach's nearest bound. Joint ranges other than the
        parallelogram's are not checked here (see :meth:`PhantomParams.clamp`).
        """
        px, py, pz = vec3(point, "point [m]")
        near, far = self.reach
        reached, q1, q2, q3 = kernels.inverse(
            self.l1, self.l2, self._base, near, far, px, py, pz, float(q1_ref), clamp
        )
        if not reached:
            bx, by, bz = self._base.tolist()
            dx, dy, dz = px - bx, py - by, pz - bz  # plain floats: an overflow is inf, no warning
            raise ConfigError(
                f"point ({dx:.4g}, {dy:.4g}, {dz:.4g}) m from the shoulder is {math.hypot(dx, dy, dz):.4g} m "
                f"away, out of the arm's reach [{near:.4g}, {far:.4g}] m"
            )
        return np.array((q1, q2, q3))


class VirtualRobot:
    """The PHANToM model under joint PID, driven by a Cartesian target, pushed by contacts.

    params: the arm; gains: the controller; base: the shoulder point, world frame [m]; q0: the
    joint angles [rad] where it starts, at rest (home pose by default; see :meth:`reset`). Each
    :meth:`step_inplace` runs the PID on the current joint target and integrates the arm over
    one tick, with the last contact force acting on the end effector.
    """

    def __init__(
        self,
        params: PhantomParams | None = None,
        gains: PhantomPIDGains | None = None,
        base: Sequence[float] = (0.0, 0.0, 0.0),
        q0: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> None:
        self.params = params if params is not None else PhantomParams()
        self.kinematics = PhantomKinematics.from_params(self.params, base)
        self.dynamics = PhantomDynamics(self.params, q0)
        self.pid = PhantomJointPID(gains)
        self.q_target = self.dynamics.q.copy()
        self.rejected_targets = 0  # count of non-finite targets held over
        self._force = np.zeros(3)
        self.reset(q0)
        d, k = self.dynamics, self.kinematics
        # the kernels' fixed arguments: the arm's constants and gains, and its reach
        self._arm = (d.constants, d.limits, self.pid.packed, k.l1, k.l2)
        self._reach = (k._base, *k.reach)
        self._load_kernels()

    def _load_kernels(self) -> None:
        """Call the sample's kernels once on scratch copies (nothing of the robot changes), so
        they are compiled or loaded here, not on a paced loop's first tick."""
        d = self.dynamics
        q, qdot, integral, target = d.q.copy(), d.qdot.copy(), self.pid.integral.copy(), self.q_target.copy()
        kernels.robot_step(*self._arm, q, qdot, integral, target, self._force, 0.001, MAX_RATE)
        x, y, z = self.position.tolist()
        kernels.robot_track(
            *self._arm, *self._reach, q, qdot, integral, target, self._force, x, y, z, 0.001, MAX_RATE
        )

    def reset(self, q: npt.ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Put the arm at rest at ``q`` [rad] (clamped into the limits) in equilibrium, and clear
        the contact force.

        The joint target is the one whose PID reference is ``q`` (so q3's target is q3 / joint3_gain),
        and the integral is preloaded with the torque that holds the arm there (gravity minus the
        static offset), so a resting arm stays at rest.
        """
        d, pid = self.dynamics, self.pid
        d.reset(q)
        gain = pid.gains.joint3_gain
        self.q_target = d.q / np.array((1.0, 1.0, gain if gain > 0 else 1.0))
        pid.preload_inplace(d.gravity(d.q) - np.array((0.0, pid.gains.joint2_offset, 0.0)))
        self._force = np.zeros(3)

    def set_target(self, position: npt.ArrayLike) -> bool:
        """Aim the robot at ``position`` (3,) world [m], the operator's command.

        The joint target is the inverse kinematics of the position, moved into the reach and
        the joint limits. A NaN or infinite position is refused: the last target is held and
        False is returned. A wrong shape raises :class:`ConfigError`.
        """
        x, y, z = vec3(position, "position [m]")
        k = self.kinematics
        if not kernels.aim(k.l1, k.l2, *self._reach, self.dynamics.limits, self.q_target, x, y, z):
            self.rejected_targets += 1  # NaN, infinite, or so large that the offset overflows
            return False
        return True

    def apply_contact_force(self, force: npt.ArrayLike) -> None:
        """Set the contact force (3,) world [N] acting ON the end effector, held until the next call.

        It enters the dynamics as the joint torques ``Jᵀ(q) F``, outside the motors' torque
        limits. A NaN or infinite force is taken as zero.
        """
        fx, fy, fz = vec3(force, "force [N]")
        self._force = np.array((fx, fy, fz)) if math.isfinite(fx + fy + fz) else np.zeros(3)

    @property
    def contact_torques(self) -> FloatArray:
        """``Jᵀ(q) F`` (3,) [N·m] for the held contact force at the current joint angles."""
        q1, q2, q3 = self.dynamics.q.tolist()
        fx, fy, fz = self._force.tolist()
        return np.array(kernels.joint_torques(self.kinematics.l1, self.kinematics.l2, q1, q2, q3, fx, fy, fz))

    def step_inplace(self, dt: float = 0.001) -> None:
        """Advance the robot by one tick ``dt`` [s]: PID torques plus contact torques, integrated
        (:func:`~lagless.systems.space.phantom.kernels.robot_step`)."""
        if not (0.0 < dt <= 0.01):
            raise ConfigError(f"dt [s] must be in (0, 0.01] (the tick is 0.001 s), got {dt!r}")
        try:
            kernels.robot_step(
                *self._arm,
                self.dynamics.q,
                self.dynamics.qdot,
                self.pid.integral,
                self.q_target,
                self._force,
                dt,
                MAX_RATE,
            )
        except (ValueError, OverflowError):  # interpreted (LAGLESS_JIT=0): an overflowing stage
            self.dynamics.stop_inplace()

    def track(self, position: npt.ArrayLike, dt: float = 0.001) -> tuple[FloatArray, FloatArray]:
        """:meth:`set_target` then :meth:`step_inplace` in one compiled call
        (:func:`~lagless.systems.space.phantom.kernels.robot_track`): the controller's sample. Returns
        the end effector's new position (3,) world [m] and velocity (3,) [m/s]."""
        x, y, z = vec3(position, "position [m]")
        if not (0.0 < dt <= 0.01):
            raise ConfigError(f"dt [s] must be in (0, 0.01] (the tick is 0.001 s), got {dt!r}")
        d = self.dynamics
        try:
            out = kernels.robot_track(
                *self._arm,
                *self._reach,
                d.q,
                d.qdot,
                self.pid.integral,
                self.q_target,
                self._force,
                x,
                y,
                z,
                dt,
                MAX_RATE,
            )
        except (ValueError, OverflowError):  # interpreted (LAGLESS_JIT=0): an overflowing stage
            d.stop_inplace()
            return self.position, self.velocity
        if not out[0]:
            self.rejected_targets += 1
        return np.array(out[1:4]), np.array(out[4:7])

    @property
    def position(self) -> FloatArray:
        """The end-effector position (3,) world [m]."""
        return self.kinematics.position(self.dynamics.q)

    @property
    def velocity(self) -> FloatArray:
        """The end-effector velocity ``J(q) q̇`` (3,) world [m/s]."""
        return self.kinematics.velocity(self.dynamics.q, self.dynamics.qdot)

    @property
    def target(self) -> FloatArray:
        """The position (3,) world [m] of the joint target (the command after clamping)."""
        return self.kinematics.position(self.q_target)
