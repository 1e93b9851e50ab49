"""The curved-surface scene: a compliant planar arm whose stick touches a rigid cylinder.

``scenes/curved_surface.xml`` holds the scene (its header lists the chain of joints);
:func:`build_curved_world` loads it with ``mujoco.MjSpec``, sets what
:class:`CurvedSurfaceParams` gives, and compiles it into an :class:`ArmWorld`.

Geometry (world frame, defaults): the shoulder axis at :data:`BASE` = (0, 0, 0.1), links of
:data:`LINK1` = 0.35 m (shoulder to elbow) and :data:`LINK2` = 0.30 m (elbow to the stick's
tip), a 3 mm tip sphere, and a vertical cylinder of radius 0.12 m about (0.64, 0), 0.2 m
tall, on a table whose top is z = 0. With the elbow on the arm's left (``q2 < 0``) the tip
reaches the cylinder's near side over surface normals of ±60° (:data:`ARC_HALF_ANGLE`)
around the direction facing the base (angles counter-clockwise seen from above, see
:meth:`ArmWorld.arc_point`), the stick meeting the surface at most 73° from its normal, so the
links stay clear of it.

The arm is not rigid: a backlash of ±``backlash`` after the shoulder motor and torsional
springs after both motors put the true tip away from where the rigid model
(:class:`lagless.systems.planar.arm_control.ArmKinematics`) puts it from the motor encoders,
as with the PR2 arm (> 10 mm). Pushing 3 N along the normal with the defaults, the error is
31, 17, 11, 6, 6, 11, 27, 34 and 39 mm at -60°, -40°, -30°, -20°, -10°, 0°, 20°, 40° and
60°: above 10 mm except where the push passes close to both the shoulder and the elbow axis
(-30° to 0°).

The contact stiffness and damping are SI, converted by
:func:`lagless.systems.direct.world.contact_solref` with the tip's effective mass as MuJoCo's diagonal
approximation sees it (``1 / body_invweight0`` of the tip body): the static stiffness is then
exact, pressing with a force F sinks the tip F / ``contact_stiffness`` into the surface.

:class:`ArmWorld` itself (the simulation's accessors, and when what they return is measured)
is in :mod:`lagless.systems.planar.arm_world`; it is importable from here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.systems.planar.arm_world import ArmWorld
from lagless.world.contact import CONTACT_IMPEDANCE, contact_solref

__all__ = [
    "ARC_HALF_ANGLE",
    "BASE",
    "LINK1",
    "LINK2",
    "STICK_ANGLE",
    "TIP_RADIUS",
    "ArmWorld",
    "CurvedSurfaceParams",
    "build_curved_world",
]

BASE = (0.0, 0.0, 0.1)
"""The shoulder axis, on the working plane z = 0.1, world frame [m] (set in the scene file)."""
LINK1 = 0.35
"""Shoulder to elbow [m] (set in the scene file)."""
LINK2 = 0.30
"""Elbow to the stick's tip [m] (set in the scene file)."""
TIP_RADIUS = 0.003
"""Radius of the sphere at the stick's end [m] (set in the scene file)."""
STICK_ANGLE = math.radians(25.0)
"""Angle of the stick to the elbow-tip line, counter-clockwise seen from above [rad]."""
ARC_HALF_ANGLE = math.radians(60.0)
"""The tip reaches surface normals within this angle of the direction facing the base [rad]."""

_MARGIN = 0.01  # reach margin [m]: the tip at least this far inside the workspace's edges
_MAX_STICK_ANGLE = math.radians(80.0)  # largest stick angle to the surface normal on the arc
_MIN_PLAY = 1e-6  # a "zero" backlash: the play joint held between stops this close [rad]


def _arc_ok(distance: npt.ArrayLike, radius: float) -> npt.NDArray[np.bool_]:
    """Whether a surface whose axis is ``distance`` [m] from the base is workable: the tip
    reaches its near side over ±ARC_HALF_ANGLE with the stick at most _MAX_STICK_ANGLE from
    the normal (the geometry is the same for any bearing of the axis)."""
    dist = np.atleast_1d(np.asarray(distance, dtype=float))[:, None]
    phi = np.linspace(-ARC_HALF_ANGLE, ARC_HALF_ANGLE, 25)[None, :]
    rho = radius + TIP_RADIUS
    nx, ny = -np.cos(phi), np.sin(phi)  # outward normal; the axis on +x
    px, py = dist + rho * nx, rho * ny
    r = np.hypot(px, py)
    reach = (r >= abs(LINK1 - LINK2) + _MARGIN) & (r <= LINK1 + LINK2 - _MARGIN)
    with np.errstate(invalid="ignore", divide="ignore"):
        q1 = np.arctan2(py, px) + np.arccos(np.clip((r * r + LINK1**2 - LINK2**2) / (2 * r * LINK1), -1, 1))
    ex, ey = LINK1 * np.cos(q1), LINK1 * np.sin(q1)
    stick = np.arctan2(py - ey, px - ex) + STICK_ANGLE
    cos_angle = -(np.cos(stick) * nx + np.sin(stick) * ny)  # tip-to-wrist . outward normal
    ok: npt.NDArray[np.bool_] = (reach & (cos_angle >= math.cos(_MAX_STICK_ANGLE))).all(axis=1)
    return ok


@dataclass(frozen=True)
class CurvedSurfaceParams:
    """The curved-surface scene's physical parameters (see the module docstring)."""

    # The ranges are what the arm reaches with the other parameters at their defaults; the
    # axis's distance from the base is checked against the radius together (one line).
    surface_radius: float = param(0.12, "m", "radius of the cylindrical surface", low=0.03, high=0.16)
    surface_x: float = param(0.64, "m", "x of the cylinder's axis, world frame", low=0.61, high=0.68)
    surface_y: float = param(0.0, "m", "y of the cylinder's axis, world frame", low=-0.23, high=0.23)
    friction: float = param(0.3, "-", "Coulomb friction coefficient, tip on surface", low=0.0, high=2.0)
    contact_stiffness: float = param(
        20000.0,
        "N/m",
        "surface contact stiffness (at most what the tip's mass allows at 1 ms)",
        low=100.0,
        high=4.5e5,
    )
    contact_damping: float = param(50.0, "N·s/m", "surface contact damping (likewise)", low=0.0, high=450.0)
    backlash: float = param(
        0.0087, "rad", "half the free play after the shoulder motor (0.0087 rad = 0.5°)", low=0.0, high=0.05
    )
    shoulder_stiffness: float = param(
        80.0, "N·m/rad", "torsional stiffness after the shoulder motor", low=1.0, high=1000.0
    )
    elbow_stiffness: float = param(
        12.0, "N·m/rad", "torsional stiffness after the elbow motor", low=1.0, high=1000.0
    )
    shoulder_flex_damping: float = param(
        2.0, "N·m·s/rad", "damping of the shoulder's torsional spring", low=0.0, high=50.0
    )
    elbow_flex_damping: float = param(
        0.5, "N·m·s/rad", "damping of the elbow's torsional spring", low=0.0, high=50.0
    )
    shoulder_torque_limit: float = param(20.0, "N·m", "shoulder motor torque limit", low=0.1, high=500.0)
    elbow_torque_limit: float = param(10.0, "N·m", "elbow motor torque limit", low=0.1, high=500.0)
    start_clearance: float = param(
        0.05, "m", "gap between tip and surface at reset, facing the base", low=0.005, high=0.2
    )
    timestep: float = param(0.001, "s", "physics step; must equal the 1 ms tick", low=0.001, high=0.001)

    def __post_init__(self) -> None:
        check(self)
        dist = math.hypot(self.surface_x, self.surface_y)
        if not bool(_arc_ok(dist, self.surface_radius)[0]):
            grid = np.arange(0.0, 1.5, 0.001)
            good = grid[_arc_ok(grid, self.surface_radius)]
            valid = f"{good.min():.3f} .. {good.max():.3f} m" if good.size else "at no distance"
            raise ConfigError(
                f"the surface's axis (surface_x, surface_y) must lie {valid} from the arm's base for "
                f"surface_radius={self.surface_radius:g} m, so that the tip reaches its near side over "
                f"±60°; got {dist:.4g} m"
            )
        if dist - self.surface_radius - TIP_RADIUS - self.start_clearance < abs(LINK1 - LINK2) + _MARGIN:
            high = dist - self.surface_radius - TIP_RADIUS - abs(LINK1 - LINK2) - _MARGIN
            raise ConfigError(
                f"start_clearance [m] must be in [0.005, {high:.4g}] for this surface (the start "
                f"must be in reach), got {self.start_clearance!r}"
            )


def build_curved_world(params: CurvedSurfaceParams = CurvedSurfaceParams()) -> ArmWorld:
    """The curved-surface scene with ``params`` set, compiled, as an :class:`ArmWorld`.

    The surface has priority over the tip, so its friction, condim and contact parameters are
    the ones used. A zero ``backlash`` holds the play joint between stops 1e-6 rad apart.
    """
    scene = resources.files("lagless.systems.planar").joinpath("scenes/curved_surface.xml")
    xml = scene.read_text(encoding="utf-8")
    spec = mujoco.MjSpec.from_string(xml)
    spec.option.timestep = params.timestep
    surface = spec.geom("surface")
    surface.pos = [params.surface_x, params.surface_y, float(surface.pos[2])]
    surface.size = [params.surface_radius, float(surface.size[1]), 0.0]
    surface.friction = [params.friction, 0.005, 0.0001]
    play = max(params.backlash, _MIN_PLAY)
    spec.joint("shoulder_play").range = [-play, play]
    for name, stiffness, damping in (
        ("shoulder_flex", params.shoulder_stiffness, params.shoulder_flex_damping),
        ("elbow_flex", params.elbow_stiffness, params.elbow_flex_damping),
    ):
        joint = spec.joint(name)
        joint.stiffness = _coefficients(joint.stiffness, stiffness)
        joint.damping = _coefficients(joint.damping, damping)
    for name, lim in (("shoulder", params.shoulder_torque_limit), ("elbow", params.elbow_torque_limit)):
        act = spec.actuator(name)
        act.ctrlrange = [-lim, lim]
        act.forcerange = [-lim, lim]
    model = spec.compile()
    tip = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "tip"))
    mass = 1.0 / float(model.body_invweight0[tip, 0])
    h, scale = params.timestep, mass / (1.0 - CONTACT_IMPEDANCE)
    # the contact's reference dynamics a + b_ref v + k_ref r = ... with k_ref h^2, b_ref h <= 1
    for name, value, high in (
        ("contact_stiffness [N/m]", params.contact_stiffness, scale / h**2),
        ("contact_damping [N·s/m]", params.contact_damping, scale / h),
    ):
        if value > high:
            raise ConfigError(
                f"{name} must be at most {high:.4g} for the tip's {mass:.3g} kg effective mass at a "
                f"{h:g} s step, got {value!r}"
            )
    solref, solimp = contact_solref(params.contact_stiffness, params.contact_damping, mass, CONTACT_IMPEDANCE)
    surface.solref = list(solref)
    surface.solimp = list(solimp)
    return ArmWorld(spec.compile(), params)


def _coefficients(current: object, linear: float) -> float | list[float]:
    """A joint's spring or damping coefficient as this MuJoCo's spec wants it: a number, or
    (newer versions) a list whose first entry is the linear coefficient, the rest zero."""
    n = int(np.size(np.asarray(current)))
    return linear if n == 1 else [linear] + [0.0] * (n - 1)
