"""Joint PID of the space-pod paper's virtual PHANToM (Sec. III-C.2): gains, offset, joint-3 gain.

One PID per joint with the paper's gains, a static torque offset on joint 2 and an open-loop
gain on joint 3's desired angle, with a clamped integral (anti-windup) and the motors' torque
limits. Joint conventions as in :mod:`lagless.systems.space.phantom.robot`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.systems.space.phantom.kernels import pid_torques
from lagless.systems.space.phantom.params import vec3

__all__ = ["PhantomJointPID", "PhantomPIDGains"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PhantomPIDGains:
    """Joint PID gains and limits of the virtual robot.

    Gains, offset and joint-3 gain: the space-pod paper, Sec. III-C.2 (joint labels of its
    ref. [16], Abbott's thesis, whose sign conventions could not be checked: here they act in
    this module's convention). Torque limits: the Maxon RE 25's stall torque 0.129 N·m times
    the capstan ratio (13.3, 11.2, 11.2). Integral limit: about the motors' continuous torque
    (0.0286 N·m x 11.2). The paper does not say where its D term acts; here it acts on the
    measured rate.

    With this module's q3 (absolute, from the downward vertical), ``joint3_gain = 0.83`` makes
    the arm settle away from the command (2.1 cm at q = (0, 0.3, 0.6)); ``joint3_gain = 1`` and
    ``joint2_offset = 0`` give a robot that settles on the command.
    """

    kp1: float = param(0.55, "N·m/rad", "joint 1 proportional gain (space-pod paper)", low=0.0, high=100.0)
    ki1: float = param(0.0, "N·m/(rad·s)", "joint 1 integral gain (space-pod paper)", low=0.0, high=100.0)
    kd1: float = param(0.04, "N·m·s/rad", "joint 1 derivative gain (space-pod paper)", low=0.0, high=10.0)
    kp2: float = param(0.4, "N·m/rad", "joint 2 proportional gain (space-pod paper)", low=0.0, high=100.0)
    ki2: float = param(0.05, "N·m/(rad·s)", "joint 2 integral gain (space-pod paper)", low=0.0, high=100.0)
    kd2: float = param(0.025, "N·m·s/rad", "joint 2 derivative gain (space-pod paper)", low=0.0, high=10.0)
    kp3: float = param(0.5, "N·m/rad", "joint 3 proportional gain (space-pod paper)", low=0.0, high=100.0)
    ki3: float = param(0.01, "N·m/(rad·s)", "joint 3 integral gain (space-pod paper)", low=0.0, high=100.0)
    kd3: float = param(0.01, "N·m·s/rad", "joint 3 derivative gain (space-pod paper)", low=0.0, high=10.0)
    joint2_offset: float = param(
        -0.1, "N·m", "static torque added on joint 2 (space-pod paper)", low=-2.0, high=2.0
    )
    joint3_gain: float = param(
        0.83, "-", "open-loop gain on joint 3's desired angle (paper)", low=0.0, high=2.0
    )
    integral_limit: float = param(0.3, "N·m", "bound on each joint's integral torque", low=0.0, high=10.0)
    torque_limit1: float = param(1.72, "N·m", "joint 1 motor torque limit", low=0.001, high=100.0)
    torque_limit2: float = param(1.44, "N·m", "joint 2 motor torque limit", low=0.001, high=100.0)
    torque_limit3: float = param(1.44, "N·m", "joint 3 motor torque limit", low=0.001, high=100.0)

    def __post_init__(self) -> None:
        check(self)


class PhantomJointPID:
    """One PID per joint, ``τ = Kp e + Ki ∫e dt + Kd ė + offset``, clipped to the torque limits.

    The reference is ``(q1_des, q2_des, joint3_gain · q3_des)``; ``e`` is the reference minus
    the measured angle and ``ė`` the reference rate (zero unless given) minus the measured
    rate, so without a reference rate the D term acts on the measurement (no derivative kick
    on a step). Anti-windup: the integral is clamped so that ``|Ki ∫e| <= integral_limit``.
    The integral is the only state (:meth:`step_inplace` updates it).
    """

    def __init__(self, gains: PhantomPIDGains | None = None) -> None:
        self.gains = g = gains if gains is not None else PhantomPIDGains()
        self._kp = np.array((g.kp1, g.kp2, g.kp3))
        self._ki = np.array((g.ki1, g.ki2, g.ki3))
        self._kd = np.array((g.kd1, g.kd2, g.kd3))
        self._ref = np.array((1.0, 1.0, g.joint3_gain))
        self._offset = np.array((0.0, g.joint2_offset, 0.0))
        self._limit = np.array((g.torque_limit1, g.torque_limit2, g.torque_limit3))
        self._i_max = np.where(self._ki > 0, g.integral_limit / np.where(self._ki > 0, self._ki, 1.0), 0.0)
        self.integral = np.zeros(3)
        columns = (self._kp, self._ki, self._kd, self._ref, self._offset, self._limit, self._i_max)
        self.packed = np.column_stack(columns).ravel()
        """The gains and limits as :func:`~lagless.systems.space.phantom.kernels.pid_torques` reads them."""

    def reset(self) -> None:
        """Empty the integral."""
        self.integral = np.zeros(3)

    def preload_inplace(self, torque: npt.ArrayLike) -> None:
        """Set the integral so that its torque is ``torque`` (3,) [N·m] on the joints with an
        integral gain (within the integral limit), zero on the others."""
        t = np.array(vec3(torque, "torque [N·m]"))
        if np.isfinite(t).all():
            safe = np.where(self._ki > 0, self._ki, 1.0)
            self.integral = np.clip(np.where(self._ki > 0, t / safe, 0.0), -self._i_max, self._i_max)

    def reference(self, q_des: npt.ArrayLike) -> FloatArray:
        """The angles (3,) [rad] the joints are servoed to for desired angles ``q_des`` [rad]."""
        out: FloatArray = self._ref * np.array(vec3(q_des, "q_des [rad]"))
        return out

    def step_inplace(
        self,
        dt: float,
        q: npt.ArrayLike,
        qdot: npt.ArrayLike,
        q_des: npt.ArrayLike,
        qdot_des: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> FloatArray:
        """Joint torques (3,) [N·m] for measured ``q`` [rad], ``qdot`` [rad/s] and desired
        ``q_des`` [rad], ``qdot_des`` [rad/s] (each (3,)), integrating the error over ``dt`` [s].

        If any input is NaN or infinite, the integral is left as it is and only the static
        offset (clipped) is returned.
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt [s] must be a positive number, got {dt!r}")
        qa, wa = np.array(vec3(q, "q [rad]")), np.array(vec3(qdot, "qdot [rad/s]"))
        qd, wd = np.array(vec3(q_des, "q_des [rad]")), np.array(vec3(qdot_des, "qdot_des [rad/s]"))
        return np.array(pid_torques(self.packed, self.integral, dt, qa, wa, qd, wd))
