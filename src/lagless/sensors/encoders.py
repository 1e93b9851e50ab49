"""Joint encoders of the Cartesian stage: the tool's position and velocity, quantised.

Each slide joint has a linear encoder of a given resolution: its position reading is the
joint position rounded to the nearest count. The tool's position follows from the stage's
kinematics (home + joint positions), and its velocity is the finite difference of quantised
positions over the last physics step, as a drive computes it from counts at 1 kHz.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError
from lagless.world.world import World

__all__ = ["Encoders", "IdealEncoders"]

FloatArray = npt.NDArray[np.float64]


class Encoders:
    """Quantised tool position and velocity from the three joint encoders.

    world: the world to read; resolution: one encoder count [m] (1e-9 to 1e-2).

    The velocity is ``(Q(q) - Q(q_prev)) / h``: ``Q`` rounds to whole counts, ``h`` is the
    physics timestep and ``q_prev`` the joint positions before the last step, recovered from
    the semi-implicit Euler update ``q = q_prev + h v``. It is therefore the finite difference
    over exactly the last step however often :meth:`read` is called, needs no state, and is 0
    after a reset. It is a multiple of ``resolution / h`` (0.01 m/s for 10 µm at 1 ms).
    """

    def __init__(self, world: World, resolution: float = 1e-5) -> None:
        if not (math.isfinite(resolution) and 1e-9 <= resolution <= 1e-2):
            raise ConfigError(f"resolution [m] must be in [1e-09, 0.01], got {resolution!r}")
        self._world = world
        self.resolution = float(resolution)
        self._inv_res = 1.0 / self.resolution
        self._h = world.timestep
        self._count_velocity = self.resolution / self._h  # [m/s] per count per step
        self._home: list[float] = world.home.tolist()

    def counts(self) -> FloatArray:
        """The encoder counts of the x, y, z joints (3,) [-] (whole numbers, as floats)."""
        return np.rint(self._world.joint_positions * self._inv_res)

    def read(self) -> tuple[FloatArray, FloatArray]:
        """Tool position (3,) [m], world frame (home + quantised joint positions), and
        velocity (3,) [m/s] (finite difference of quantised positions over the last step)."""
        w = self._world
        qx, qy, qz = w.joint_positions.tolist()
        vx, vy, vz = w.joint_velocities.tolist()
        inv = self._inv_res
        h = self._h
        # whole counts now and before the step (round() rounds half to even, like np.rint)
        nx, ny, nz = round(qx * inv), round(qy * inv), round(qz * inv)
        bx = round((qx - h * vx) * inv)
        by = round((qy - h * vy) * inv)
        bz = round((qz - h * vz) * inv)
        r = self.resolution
        cv = self._count_velocity
        hx, hy, hz = self._home
        position = np.array((hx + nx * r, hy + ny * r, hz + nz * r))
        velocity = np.array(((nx - bx) * cv, (ny - by) * cv, (nz - bz) * cv))
        return position, velocity


class IdealEncoders:
    """Exact tool position and velocity (simplification: encoders of no resolution, for a
    robot whose encoders the model does not describe).

    world: the world to read
    """

    def __init__(self, world: World) -> None:
        self._world = world
        self._home: list[float] = world.home.tolist()

    def read(self) -> tuple[FloatArray, FloatArray]:
        """Tool position (3,) [m], world frame (home + joint positions), and velocity (3,)
        [m/s] (the joint velocities)."""
        w = self._world
        qx, qy, qz = w.joint_positions.tolist()
        vx, vy, vz = w.joint_velocities.tolist()
        hx, hy, hz = self._home
        return np.array((hx + qx, hy + qy, hz + qz)), np.array((vx, vy, vz))
