"""Cartesian impedance (PD) control of the tool, with gravity compensation and force limits.

The robot is a Cartesian stage, so the task-space force is the actuator force: per axis,
``F = K (x_target - x) + B (v_target - v)``, plus the robot's own weight on the z axis (its
nominal mass, a robot parameter, times g), clipped to ``±force_limit``. The computation is
plain float arithmetic on three axes: it costs a few microseconds and never returns NaN.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from lagless.config import check_range
from lagless.errors import ConfigError

__all__ = ["CartesianController", "CartesianGains"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class CartesianGains:
    """Gains and limits of the Cartesian controller.

    stiffness: position gain per axis [N/m]
    damping: velocity gain per axis [N·s/m]
    mass: the robot's own nominal moving mass, for gravity compensation [kg] (a robot
        parameter, not read from the world)
    force_limit: per-axis bound on the output, applied before it is sent to the actuators [N]
    gravity: gravitational acceleration, acting along -z [m/s^2]
    """

    stiffness: float = 1500.0
    damping: float = 40.0
    mass: float = 0.5
    force_limit: float = 20.0
    gravity: float = 9.81

    def __post_init__(self) -> None:
        check_range("stiffness [N/m]", self.stiffness, 0.0, 1e7)
        check_range("damping [N·s/m]", self.damping, 0.0, 1e5)
        check_range("mass [kg]", self.mass, 0.0, 1e3)
        check_range("force_limit [N]", self.force_limit, 0.0, 1e5, low_open=True)
        check_range("gravity [m/s^2]", self.gravity, 0.0, 100.0)


def _xyz(v: npt.ArrayLike, what: str) -> tuple[float, float, float]:
    try:
        if type(v) is np.ndarray and v.shape == (3,):
            x, y, z = v.tolist()  # the fast path: plain floats at once
        else:
            x, y, z = cast("Sequence[float]", v)
        return float(x), float(y), float(z)
    except (TypeError, ValueError):
        raise ConfigError(f"{what} must be 3 numbers, got {v!r}") from None


class CartesianController:
    """Impedance control of the tool: a spring-damper to the target, plus gravity compensation.

    Stateless: :meth:`force` depends only on its arguments and the gains.
    """

    def __init__(self, gains: CartesianGains) -> None:
        self.gains = gains
        self._k = gains.stiffness
        self._b = gains.damping
        self._lim = gains.force_limit
        weight = gains.mass * gains.gravity
        self._weight = min(max(weight, -self._lim), self._lim)
        self._hold = weight

    @property
    def gravity_compensation(self) -> FloatArray:
        """The force that holds the robot's nominal weight (3,) [N], before clipping."""
        return np.array((0.0, 0.0, self._hold))

    def force(
        self,
        target_pos: npt.ArrayLike,
        target_vel: npt.ArrayLike,
        pos: npt.ArrayLike,
        vel: npt.ArrayLike,
    ) -> FloatArray:
        """Actuator force (3,) [N] for the target and measured position [m] and velocity [m/s].

        ``K (target_pos - pos) + B (target_vel - vel)`` plus the nominal weight on z, each axis
        clipped to ``±force_limit``. If any input is NaN or infinite (or the PD term overflows),
        the PD term is dropped on every axis and only the (clipped) gravity compensation is
        returned. A wrong shape raises :class:`ConfigError`.
        """
        tx, ty, tz = _xyz(target_pos, "target_pos [m]")
        ux, uy, uz = _xyz(target_vel, "target_vel [m/s]")
        px, py, pz = _xyz(pos, "pos [m]")
        vx, vy, vz = _xyz(vel, "vel [m/s]")
        k = self._k
        b = self._b
        fx = k * (tx - px) + b * (ux - vx)
        fy = k * (ty - py) + b * (uy - vy)
        fz = k * (tz - pz) + b * (uz - vz)
        s = fx + fy + fz
        if s - s != 0.0:  # NaN or infinity somewhere (Python floats: no warnings)
            return np.array((0.0, 0.0, self._weight))
        fz += self._hold
        lim = self._lim
        fx = lim if fx > lim else (-lim if fx < -lim else fx)
        fy = lim if fy > lim else (-lim if fy < -lim else fy)
        fz = lim if fz > lim else (-lim if fz < -lim else fz)
        return np.array((fx, fy, fz))
