"""The pod test-bed robot's position servo (Sec. III-C.4), on the robot site.

The robot is position-controlled in world coordinates: a Cartesian PID per axis,
``kp e + ki ∫e dt + kd (v_target - v)`` with ``e`` the target minus the measured position,
clipped to the drives' force limit, run every ``control_period`` ticks (500 Hz) from the
encoders' reading, the force held in between (zero-order hold). The integrator has an
anti-windup bound (its term alone never exceeds the force limit) and starts where the
drives hold the robot's weight at power-up (:meth:`PodServo.reset`).

The remote side (:class:`lagless.systems.space.remote.PodRemoteSide`) owns it: it sets the
target from the operator's commands and sends the servo's force to the drives.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lagless.clock import TICK
from lagless.control import CartesianController, CartesianGains
from lagless.errors import ConfigError
from lagless.jit import kernel
from lagless.systems.space.world import PodWorldParams

__all__ = ["PodServo", "cartesian_servo", "nominal_impedance"]

FloatArray = npt.NDArray[np.float64]


def _three(v: npt.ArrayLike, what: str) -> FloatArray:
    if isinstance(v, tuple) and len(v) == 3:  # the common case, fast
        return np.array(v, dtype=float)
    a = np.asarray(v, dtype=float)
    if a.shape != (3,):
        raise ConfigError(f"{what} must be 3 numbers, got {v!r}")
    return a


class PodServo:
    """The robot's Cartesian PID (see the module notes).

    params: the test-bed's parameters (the gains, the force limit, the servo period);
    home: the robot's home [m], world frame (the first target); holding: the drive forces
    [N] at power-up (the robot's weight, held), where the integrator starts
    """

    def __init__(self, params: PodWorldParams, home: npt.ArrayLike, holding: npt.ArrayLike) -> None:
        kp, ki, kd = params.gains
        self._gains = np.array([*kp, *ki, *kd], dtype=float)
        self._ki = ki
        self.limit = params.force_limit
        self.period = params.control_period
        self._dt = params.control_period * TICK
        self.force = np.zeros(3)
        """The servo's last force [N] (held between its runs)."""
        self.reset(home, holding)

    def reset(self, home: npt.ArrayLike, holding: npt.ArrayLike) -> None:
        """Target ``home`` [m] at rest; the integrator holds ``holding`` [N] (the drives'
        forces at power-up), the others at zero; the force is ``holding``."""
        hold = _three(holding, "holding [N]")
        self._target = _three(home, "home [m]").copy()
        self._target_velocity = np.zeros(3)
        self._integral = np.divide(hold, self._ki, out=np.zeros(3), where=self._ki > 0.0)
        self.force = hold.copy()

    @property
    def target(self) -> FloatArray:
        """The current position target (3,) [m], world frame (a copy)."""
        return self._target.copy()

    def set_target(self, position: npt.ArrayLike, velocity: npt.ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """The target: the effector's position (3,) [m] and velocity (3,) [m/s], world frame.

        A wrong shape raises :class:`ConfigError`; a non-finite entry keeps that axis's previous
        target (a drive refuses an invalid command).
        """
        p = _three(position, "target position [m]")
        v = _three(velocity, "target velocity [m/s]")
        for held, new in ((self._target, p), (self._target_velocity, v)):
            if math.isfinite(sum(new.tolist())):  # the common case: take it whole
                held[:] = new
            else:
                np.copyto(held, new, where=np.isfinite(new))

    def step(self, tick: int, position: FloatArray, velocity: FloatArray) -> bool:
        """On the servo's ticks (``tick`` a multiple of the period), compute :attr:`force`
        from the measured ``position`` [m] and ``velocity`` [m/s]; returns whether it ran."""
        if tick % self.period:
            return False
        cartesian_servo(
            self._gains,
            self._target,
            self._target_velocity,
            position,
            velocity,
            self._integral,
            self._dt,
            self.limit,
            self.force,
        )
        return True


def nominal_impedance(params: PodWorldParams) -> CartesianController:
    """The robot as a Cartesian impedance, for a safety layer's hold: the servo's x gains
    (the softest axis), its force limit, and the nominal moving mass (the robot's tip and
    its effector) whose weight the z integrator holds."""
    kp, _, kd = params.gains
    effector = params.gripper_mass if params.effector == "gripper" else params.pad_mass
    gains = CartesianGains(
        stiffness=float(kp[0]),
        damping=float(kd[0]),
        mass=params.robot_mass + effector,
        force_limit=params.force_limit,
    )
    return CartesianController(gains)


@kernel
def cartesian_servo(
    gains: FloatArray,
    target: FloatArray,
    target_velocity: FloatArray,
    position: FloatArray,
    velocity: FloatArray,
    integral: FloatArray,
    dt: float,
    limit: float,
    force: FloatArray,
) -> None:
    """The Cartesian PID per axis ``kp e + ki ∫e dt + kd (v_target - v)``, ``e = target -
    position`` [m], clipped to ``limit`` [N] and written to ``force`` (3,); ``gains`` (9,) =
    kp (3), ki (3), kd (3); ``integral`` (3,) updated in place, with anti-windup: the
    integral term alone never exceeds the limit."""
    for k in range(3):
        kp, ki, kd = gains[k], gains[3 + k], gains[6 + k]
        e = target[k] - position[k]
        bound = limit / ki if ki > 0.0 else 0.0
        integral[k] = min(max(integral[k] + e * dt, -bound), bound)
        f = kp * e + ki * integral[k] + kd * (target_velocity[k] - velocity[k])
        force[k] = min(max(f, -limit), limit)
