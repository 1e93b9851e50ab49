"""Nominal kinematics of the planar two-link arm, and its Cartesian force controller.

The robot knows its arm only through a rigid model: two links turning about z at the base
and at the elbow, lengths ``link1`` (shoulder to elbow) and ``link2`` (elbow to the stick's
tip, stick included), joint angles ``q = (q1, q2)`` measured by the motors' encoders
(``q1`` from the world x axis, ``q2`` relative to the first link)::

    tip(q) = base + link1 (cos q1, sin q1) + link2 (cos(q1 + q2), sin(q1 + q2))

The real arm's backlash and compliance are not in this model, so under load its tip is
elsewhere (see :mod:`lagless.systems.planar.world`). :class:`ArmForceController` maps a wanted tip
force to joint torques with the transposed Jacobian of this model. All the arithmetic is on
plain floats: a call costs a few microseconds and never returns NaN.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import cast

import numpy as np
import numpy.typing as npt

from lagless.config import check_range
from lagless.errors import ConfigError

__all__ = ["ArmForceController", "ArmKinematics"]

FloatArray = npt.NDArray[np.float64]


def _pair(v: npt.ArrayLike, what: str) -> tuple[float, float]:
    try:
        if type(v) is np.ndarray and v.shape == (2,):
            a, b = v.tolist()  # the fast path: plain floats at once
        else:
            a, b = cast("Sequence[float]", v)
        return float(a), float(b)
    except (TypeError, ValueError):
        raise ConfigError(f"{what} must be 2 numbers, got {v!r}") from None


class ArmKinematics:
    """Rigid forward kinematics, Jacobian and inverse of the planar two-link arm.

    link1: shoulder to elbow [m]; link2: elbow to tip, the stick included [m]; base: the
    shoulder axis in the plane, (x, y) or (x, y, z) world [m] (a z is the working plane's
    height, :attr:`height`, 0 without one).
    """

    def __init__(self, link1: float, link2: float, base: Sequence[float] = (0.0, 0.0)) -> None:
        check_range("link1 [m]", link1, 0.0, 10.0, low_open=True)
        check_range("link2 [m]", link2, 0.0, 10.0, low_open=True)
        b = [float(x) for x in base]
        if len(b) not in (2, 3) or not all(math.isfinite(x) for x in b):
            raise ConfigError(f"base [m] must be 2 or 3 finite numbers, got {base!r}")
        self.link1 = float(link1)
        self.link2 = float(link2)
        self.base: tuple[float, float] = (b[0], b[1])
        self.height = b[2] if len(b) == 3 else 0.0
        """The height of the arm's working plane [m], world frame."""

    @property
    def reach(self) -> tuple[float, float]:
        """The nearest and farthest tip distance from the base [m]."""
        return abs(self.link1 - self.link2), self.link1 + self.link2

    def tip(self, q: npt.ArrayLike) -> FloatArray:
        """The tip position (2,) world [m] at joint angles ``q`` (2,) [rad]."""
        q1, q2 = _pair(q, "q [rad]")
        a = q1 + q2
        bx, by = self.base
        return np.array(
            (
                bx + self.link1 * math.cos(q1) + self.link2 * math.cos(a),
                by + self.link1 * math.sin(q1) + self.link2 * math.sin(a),
            )
        )

    def jacobian(self, q: npt.ArrayLike) -> FloatArray:
        """``d tip / d q`` (2, 2) [m/rad] at ``q`` (2,) [rad]: tip velocity = J @ joint velocity."""
        q1, q2 = _pair(q, "q [rad]")
        a = q1 + q2
        s1, c1 = self.link1 * math.sin(q1), self.link1 * math.cos(q1)
        s2, c2 = self.link2 * math.sin(a), self.link2 * math.cos(a)
        return np.array(((-s1 - s2, -s2), (c1 + c2, c2)))

    def tip_motion(self, q: npt.ArrayLike, qdot: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The tip position (2,) world [m] and velocity ``J(q) qdot`` (2,) [m/s] at joint
        angles ``q`` (2,) [rad] and velocities ``qdot`` (2,) [rad/s], in one pass."""
        q1, q2 = _pair(q, "q [rad]")
        w1, w2 = _pair(qdot, "qdot [rad/s]")
        a = q1 + q2
        s1, c1 = self.link1 * math.sin(q1), self.link1 * math.cos(q1)
        s2, c2 = self.link2 * math.sin(a), self.link2 * math.cos(a)
        wa = w1 + w2
        bx, by = self.base
        return np.array((bx + c1 + c2, by + s1 + s2)), np.array((-s1 * w1 - s2 * wa, c1 * w1 + c2 * wa))

    def inverse(self, point: npt.ArrayLike, elbow: int = -1) -> FloatArray:
        """Joint angles (2,) [rad] that put the tip at ``point`` (2,) world [m].

        elbow: the sign of ``q2`` to pick (-1: the elbow on the left of the base-tip line,
        seen from above; +1: on its right). A point out of reach raises :class:`ConfigError`.
        """
        if elbow not in (-1, 1):
            raise ConfigError(f"elbow must be -1 or +1, got {elbow!r}")
        px, py = _pair(point, "point [m]")
        dx, dy = px - self.base[0], py - self.base[1]
        r2 = dx * dx + dy * dy
        near, far = self.reach
        if not (near * near <= r2 <= far * far):
            raise ConfigError(
                f"point {(px, py)} is {math.sqrt(r2):.4g} m from the base, out of the arm's reach "
                f"[{near:g}, {far:g}] m"
            )
        l1, l2 = self.link1, self.link2
        c2 = min(1.0, max(-1.0, (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)))
        q2 = elbow * math.acos(c2)
        q1 = math.atan2(dy, dx) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        return np.array((q1, q2))


class ArmForceController:
    """Joint torques that make the arm push on its surroundings with a wanted tip force.

    kinematics: the nominal arm model; torque_limit: the bound on each joint's torque [N·m],
    one number for both joints or (shoulder, elbow).

    Stateless: :meth:`torques` depends only on its arguments.
    """

    def __init__(self, kinematics: ArmKinematics, torque_limit: npt.ArrayLike) -> None:
        try:
            lims = np.broadcast_to(np.asarray(torque_limit, dtype=float), (2,)).tolist()
        except (TypeError, ValueError):
            raise ConfigError(f"torque_limit [N·m] must be 1 or 2 numbers, got {torque_limit!r}") from None
        for name, lim in zip(("shoulder", "elbow"), lims, strict=True):
            check_range(f"{name} torque_limit [N·m]", lim, 0.0, 1e5, low_open=True)
        self.kinematics = kinematics
        self.torque_limit: tuple[float, float] = (float(lims[0]), float(lims[1]))

    def torques(self, q: npt.ArrayLike, force_xy: npt.ArrayLike) -> FloatArray:
        """``Jᵀ(q) F`` (2,) [N·m]: the torques by which the tip pushes with ``force_xy`` [N].

        ``q`` (2,) are the encoder angles [rad]; ``force_xy`` (2,) the force the tip is to
        exert on what it touches, world frame (at rest, the surroundings then push back with
        ``-force_xy``). If a torque exceeds its limit, both are scaled down by the same factor,
        which keeps the direction of the resulting tip force. A NaN or infinite input gives
        zero torques; a wrong shape raises :class:`ConfigError`.
        """
        q1, q2 = _pair(q, "q [rad]")
        fx, fy = _pair(force_xy, "force_xy [N]")
        if q1 - q1 != 0.0 or q2 - q2 != 0.0:  # NaN or infinite angles (Python floats: no warnings)
            return np.zeros(2)
        k = self.kinematics
        a = q1 + q2
        s2, c2 = k.link2 * math.sin(a), k.link2 * math.cos(a)
        s1, c1 = k.link1 * math.sin(q1) + s2, k.link1 * math.cos(q1) + c2
        t1 = -s1 * fx + c1 * fy
        t2 = -s2 * fx + c2 * fy
        if t1 - t1 != 0.0 or t2 - t2 != 0.0:  # a NaN or infinite force, or an overflow
            return np.zeros(2)
        lim1, lim2 = self.torque_limit
        scale = max(abs(t1) / lim1, abs(t2) / lim2)
        if scale > 1.0:
            t1 /= scale
            t2 /= scale
        return np.array((t1, t2))
