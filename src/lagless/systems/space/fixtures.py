"""Virtual fixtures on the haptic device's workspace (space paper, Sec. III-C.1).

In the catching experiment the PHANToM Omni carried virtual fixtures "immediately in front
of the base of the device and to either side" to keep the master from commanding the robot
into a singular position, and it was "constrained to a plane at the height necessary for
the gripper mounted on the robot to contact the pod". Each fixture here is a half-space
wall: a plane through ``point`` whose unit ``normal`` points into the allowed side. Outside
(past the plane), it pushes the handle back with a one-sided spring-damper along the
normal; inside, it does nothing. A two-sided constraint (the working-height plane) is two
fixtures at the same point with opposite normals.

Force of one fixture, with the penetration ``d = n·(p − x)`` [m] (> 0 past the plane)::

    f = max(0, k d − b (n·v)) n     if d > 0, else 0

The ``max(0, ·)`` makes the damper one-sided too: a handle leaving the wall fast is not
pulled back into it. The sum over the fixtures is scaled down to ``max_force`` (the
device's peak force), and a non-finite position or velocity gives zero force, never NaN.

Device frame (the one :class:`lagless.operators.device.HapticDevice` and the remote side's
``home + scale · device`` mapping use): x to the operator's right, y forward, away from the
operator towards the device's base, z up. :func:`catching_fixtures` builds the paper's set.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.jit import array3, kernel

__all__ = ["FixtureParams", "FixturePlane", "VirtualFixtures", "catching_fixtures", "fixture_force"]

FloatArray = npt.NDArray[np.float64]

# Inputs are clipped to these before the spring-damper law, so that no finite input
# overflows to inf or inf − inf (both far beyond any device: 1 km, 1 km/s).
_MAX_DEPTH = 1e3  # [m]
_MAX_SPEED = 1e3  # [m/s]


class FixturePlane(NamedTuple):
    """One half-space fixture.

    point: a point on the plane, device frame [m]
    normal: unit normal, pointing into the allowed side (normalised on construction)
    stiffness: spring constant past the plane [N/m]
    damping: damping along the normal past the plane [N·s/m]
    """

    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    stiffness: float
    damping: float


def _plane(spec: FixturePlane | Sequence[object], index: int) -> FixturePlane:
    try:
        point_raw, normal_raw, stiffness_raw, damping_raw = spec
        point = np.asarray(point_raw, dtype=float).reshape(3)
        normal = np.asarray(normal_raw, dtype=float).reshape(3)
        stiffness, damping = float(stiffness_raw), float(damping_raw)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(
            f"fixture {index} must be (point (3,) [m], normal (3,), stiffness [N/m], damping [N·s/m])"
        ) from None
    length = math.hypot(*normal.tolist())
    if not (np.all(np.isfinite(point)) and math.isfinite(length) and length > 1e-12):
        raise ConfigError(f"fixture {index}: point must be finite and normal finite and non-zero")
    if not (math.isfinite(stiffness) and 0.0 <= stiffness <= 1e6):
        raise ConfigError(f"fixture {index}: stiffness must be in [0, 1e6] N/m, got {stiffness!r}")
    if not (math.isfinite(damping) and 0.0 <= damping <= 1e4):
        raise ConfigError(f"fixture {index}: damping must be in [0, 1e4] N·s/m, got {damping!r}")
    unit = normal / length
    return FixturePlane(
        (float(point[0]), float(point[1]), float(point[2])),
        (float(unit[0]), float(unit[1]), float(unit[2])),
        stiffness,
        damping,
    )


class VirtualFixtures:
    """A set of half-space fixtures and the bounded force they render.

    planes: the fixtures, each a :class:`FixturePlane` or a tuple (point, normal, stiffness,
        damping) in the device frame [m, -, N/m, N·s/m]
    max_force: bound on the magnitude of the total force [N] (default: the Omni's peak, 3.3 N)
    """

    def __init__(self, planes: Sequence[FixturePlane | Sequence[object]], max_force: float = 3.3) -> None:
        if not (math.isfinite(max_force) and 0.0 < max_force <= 1e3):
            raise ConfigError(f"max_force must be in (0, 1000] N, got {max_force!r}")
        self.planes = tuple(_plane(p, i) for i, p in enumerate(planes))
        self.max_force = float(max_force)
        self._packed = np.array([(*f.normal, *f.point, f.stiffness, f.damping) for f in self.planes]).reshape(
            len(self.planes), 8
        )
        fixture_force(self._packed, self.max_force, np.zeros(3), np.zeros(3))  # loaded here, not in a loop

    def penetration(self, position: npt.ArrayLike) -> FloatArray:
        """How far ``position`` [m] lies past each fixture's plane [m] (0 on the allowed side)."""
        x = np.asarray(position, dtype=float).reshape(3)
        return np.array(
            [
                max(0.0, sum(n * (p - xi) for n, p, xi in zip(f.normal, f.point, x.tolist(), strict=True)))
                for f in self.planes
            ]
        )

    def inside(self, position: npt.ArrayLike, tolerance: float = 0.0) -> bool:
        """Whether ``position`` [m] is within ``tolerance`` [m] of the allowed region."""
        depth = self.penetration(position)
        return bool(np.all(depth <= tolerance))

    def force(self, position: npt.ArrayLike, velocity: npt.ArrayLike) -> FloatArray:
        """The fixtures' force on the handle [N] at ``position`` [m] moving at ``velocity``
        [m/s]; zero inside the allowed region and for a non-finite input, bounded by
        ``max_force``."""
        return np.array(self.force_floats(position, velocity))

    def force_floats(self, position: npt.ArrayLike, velocity: npt.ArrayLike) -> tuple[float, float, float]:
        """:meth:`force` as three plain floats [N] (for a caller that adds to it)."""
        return fixture_force(self._packed, self.max_force, array3(position), array3(velocity))


@kernel
def fixture_force(
    planes: FloatArray, limit: float, x: FloatArray, v: FloatArray
) -> tuple[float, float, float]:
    """The module docstring's force law at the handle's position ``x`` (3,) [m] and velocity
    ``v`` (3,) [m/s], summed over ``planes`` (N, 8) = (normal, point, stiffness, damping) per
    row, bounded by ``limit`` [N]; zero for a non-finite input."""
    x0, x1, x2, v0, v1, v2 = x[0], x[1], x[2], v[0], v[1], v[2]
    if not math.isfinite(x0 + x1 + x2 + v0 + v1 + v2):
        return 0.0, 0.0, 0.0
    fx = fy = fz = 0.0
    for i in range(planes.shape[0]):
        nx, ny, nz, px, py, pz, stiffness, damping = planes[i]
        depth = nx * (px - x0) + ny * (py - x1) + nz * (pz - x2)
        if depth <= 0.0:
            continue
        rate = nx * v0 + ny * v1 + nz * v2  # > 0: leaving the wall
        depth = min(depth, _MAX_DEPTH)
        rate = min(max(rate, -_MAX_SPEED), _MAX_SPEED)
        magnitude = min(max(stiffness * depth - damping * rate, 0.0), limit)
        fx += magnitude * nx
        fy += magnitude * ny
        fz += magnitude * nz
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm > limit:
        scale = limit / norm
        fx, fy, fz = fx * scale, fy * scale, fz * scale
    return fx, fy, fz


@dataclass(frozen=True)
class FixtureParams:
    """The catching experiment's fixtures on the Omni (Sec. III-C.1); device frame, see the
    module docstring.

    Defaults, and why: the Omni's workspace is ±8 × ±6 × ±3.5 cm around its origin
    (:data:`lagless.operators.device.DEVICE_PRESETS`); the walls sit 1 cm inside it on the
    sides (x = ±7 cm) and 1 cm inside it at the base (y = +5 cm), so the mechanical stops are
    never reached and, through a robot-per-device scale of 2, the robot stays within
    ±14 × 10 cm of its home, inside the stage's ±19 × ±13.3 cm. Stiffness 800 N/m is about
    two thirds of the Omni's highest stable stiffness (1260 N/m, same preset); damping
    2 N·s/m is a light damper the Omni renders stably at 1 kHz (an estimate: the paper
    gives no fixture gains). The working-height plane (z = 0, the device origin's height)
    uses the same gains. max_force 3.3 N: the Omni's peak force.
    """

    front: float = param(0.05, "m", "device y of the wall in front of the base", low=-1.0, high=1.0)
    side: float = param(0.07, "m", "half-width between the two side walls", low=0.001, high=1.0)
    height: float = param(0.0, "m", "device z of the working-height plane", low=-1.0, high=1.0)
    stiffness: float = param(800.0, "N/m", "stiffness of each wall", low=0.0, high=1e6)
    damping: float = param(2.0, "N·s/m", "damping of each wall", low=0.0, high=1e4)
    max_force: float = param(3.3, "N", "bound on the total fixture force", low=0.01, high=1e3)

    def __post_init__(self) -> None:
        check(self)


def catching_fixtures(params: FixtureParams | None = None) -> VirtualFixtures:
    """The fixtures of the catching experiment (Sec. III-C.1): a wall in front of the base,
    one to either side, and the working-height plane (two opposite half-spaces)."""
    p = FixtureParams() if params is None else params
    k, b = p.stiffness, p.damping
    return VirtualFixtures(
        [
            FixturePlane((0.0, p.front, 0.0), (0.0, -1.0, 0.0), k, b),  # in front of the base
            FixturePlane((p.side, 0.0, 0.0), (-1.0, 0.0, 0.0), k, b),  # right side
            FixturePlane((-p.side, 0.0, 0.0), (1.0, 0.0, 0.0), k, b),  # left side
            FixturePlane((0.0, 0.0, p.height), (0.0, 0.0, 1.0), k, b),  # not below the working height
            FixturePlane((0.0, 0.0, p.height), (0.0, 0.0, -1.0), k, b),  # not above it
        ],
        max_force=p.max_force,
    )
