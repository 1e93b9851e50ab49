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
(:class:`lagless.control.ArmKinematics`) puts it from the motor encoders, as with the PR2 arm
(> 10 mm). Pushing 3 N along the normal with the defaults, the error is 31, 17, 11, 6, 6,
11, 27, 34 and 39 mm at -60°, -40°, -30°, -20°, -10°, 0°, 20°, 40° and 60°: above 10 mm
except where the push passes close to both the shoulder and the elbow axis (-30° to 0°).

The contact stiffness and damping are SI, converted by
:func:`lagless.world.wall.contact_solref` with the tip's effective mass as MuJoCo's diagonal
approximation sees it (``1 / body_invweight0`` of the tip body): the static stiffness is then
exact, pressing with a force F sinks the tip F / ``contact_stiffness`` into the surface.

Timing of what :class:`ArmWorld` returns after :meth:`ArmWorld.step` is as for
:class:`lagless.world.World`: positions and velocities are the state after the step; the tip
force, the contacts and the geoms' poses (what a ray cast sees) are from the start of it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from typing import cast

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.control.arm import ArmKinematics
from lagless.errors import ConfigError
from lagless.world.wall import CONTACT_IMPEDANCE, contact_solref
from lagless.world.world import Contact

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

FloatArray = npt.NDArray[np.float64]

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

_JOINTS = ("shoulder", "shoulder_play", "shoulder_flex", "elbow", "elbow_flex")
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

    surface_radius: float = param(0.12, "m", "radius of the cylindrical surface", low=0.03, high=0.22)
    surface_x: float = param(0.64, "m", "x of the cylinder's axis, world frame", low=-1.0, high=1.0)
    surface_y: float = param(0.0, "m", "y of the cylinder's axis, world frame", low=-1.0, high=1.0)
    friction: float = param(0.3, "-", "Coulomb friction coefficient, tip on surface", low=0.0, high=2.0)
    contact_stiffness: float = param(20000.0, "N/m", "surface contact stiffness", low=100.0, high=1e6)
    contact_damping: float = param(50.0, "N·s/m", "surface contact damping", low=0.0, high=1e4)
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
    xml = resources.files("lagless.world").joinpath("scenes/curved_surface.xml").read_text(encoding="utf-8")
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


def _pair(v: npt.ArrayLike, what: str) -> tuple[float, float]:
    try:
        if type(v) is np.ndarray and v.shape == (2,):
            a, b = v.tolist()
        else:
            a, b = cast("Sequence[float]", v)
        return float(a), float(b)
    except (TypeError, ValueError):
        raise ConfigError(f"{what} must be 2 numbers, got {v!r}") from None


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = int(mujoco.mj_name2id(model, kind, name))
    if i < 0:
        raise ConfigError(f"the model has no {kind.name[6:].lower()} named {name!r}")
    return i


class ArmWorld:
    """The curved-surface scene's model and data, with cached ids and named accessors.

    model: a compiled curved-surface scene (from :func:`build_curved_world`); params: the
    parameters it was built with (for the start configuration). The robot's own knowledge is
    :meth:`joint_positions` / :meth:`joint_velocities` (the two motors' encoders) and
    :meth:`tip_force_raw` (the force/torque sensor at the tip); everything else is ground
    truth, for metrics and tests.
    """

    def __init__(self, model: mujoco.MjModel, params: CurvedSurfaceParams = CurvedSurfaceParams()) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.params = params
        self.timestep = float(model.opt.timestep)
        m, obj = model, mujoco.mjtObj
        jids = [_id(m, obj.mjOBJ_JOINT, j) for j in _JOINTS]
        qadr = [int(m.jnt_qposadr[j]) for j in jids]
        dadr = [int(m.jnt_dofadr[j]) for j in jids]
        hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
        if any(int(m.jnt_type[j]) != hinge or not np.allclose(m.jnt_axis[j], (0, 0, 1)) for j in jids):
            raise ConfigError(f"joints {_JOINTS} must all be hinges about z")
        if qadr != list(range(qadr[0], qadr[0] + 5)) or dadr != list(range(dadr[0], dadr[0] + 5)):
            raise ConfigError(f"joints {_JOINTS} must be consecutive in qpos and qvel")
        self._q = slice(qadr[0], qadr[0] + 5)
        self._v = slice(dadr[0], dadr[0] + 5)
        self._qa = (qadr[0], qadr[3])  # the actuated joints
        self._va = (dadr[0], dadr[3])
        self._tip_geom = _id(m, obj.mjOBJ_GEOM, "tip")
        self.tip_radius = float(m.geom_size[self._tip_geom, 0])
        """The radius of the tip sphere [m]."""
        self._site = _id(m, obj.mjOBJ_SITE, "tip")
        f = _id(m, obj.mjOBJ_SENSOR, "tip_force")
        self._f = slice(int(m.sensor_adr[f]), int(m.sensor_adr[f]) + 3)
        aids = [_id(m, obj.mjOBJ_ACTUATOR, a) for a in ("shoulder", "elbow")]
        if [int(m.actuator_trnid[a, 0]) for a in aids] != [jids[0], jids[3]] or aids[1] != aids[0] + 1:
            raise ConfigError("actuators 'shoulder' and 'elbow' must drive those joints, in that order")
        self._u = slice(aids[0], aids[0] + 2)
        self._lim = (float(m.actuator_ctrlrange[aids[0], 1]), float(m.actuator_ctrlrange[aids[1], 1]))
        surface = _id(m, obj.mjOBJ_GEOM, "surface")
        self.surface_center: FloatArray = m.geom_pos[surface, :2].copy()
        """The cylinder's axis, (x, y) world [m]."""
        self.surface_radius = float(m.geom_size[surface, 0])
        """The cylinder's radius [m]."""
        elbow, tip = (m.body_pos[_id(m, obj.mjOBJ_BODY, b)] for b in ("elbow_rotor", "tip"))
        if not (np.allclose(elbow[1:], 0.0) and np.allclose(tip[1:], 0.0)):
            raise ConfigError("the elbow and the tip must lie on their parent bodies' x axes")
        self._base = tuple(float(x) for x in m.body_pos[_id(m, obj.mjOBJ_BODY, "shoulder_rotor")])
        self._l1, self._l2 = float(elbow[0]), float(tip[0])
        self.kinematics = ArmKinematics(self._l1, self._l2, self._base)
        """The rigid model of the arm (the truth with the passive joints at zero)."""
        self._geom_names = [mujoco.mj_id2name(m, obj.mjOBJ_GEOM, i) or f"geom{i}" for i in range(m.ngeom)]
        c, r = self.surface_center, self.surface_radius
        facing = (np.asarray(self._base[:2]) - c) / np.linalg.norm(np.asarray(self._base[:2]) - c)
        self._into = -facing  # the inward normal where the surface faces the base
        start = c + (r + self.tip_radius + params.start_clearance) * facing
        self.start_q: FloatArray = self.kinematics.inverse(start, elbow=-1)
        """The motor angles at :meth:`reset`: the tip ``start_clearance`` from the surface [rad]."""
        self._c6 = np.zeros(6)
        self.reset()

    # --- commands -------------------------------------------------------------------------
    def step(self) -> None:
        """Advance the physics by one timestep (one ``mj_step``)."""
        mujoco.mj_step(self.model, self.data)

    def reset(self, q: npt.ArrayLike | None = None) -> None:
        """Time 0, the motors at ``q`` (2,) [rad] (default :attr:`start_q`), the passive joints
        undeflected, everything at rest and no torque commanded."""
        mujoco.mj_resetData(self.model, self.data)
        self.set_joint_positions(self.start_q if q is None else q)

    def set_joint_positions(self, q: npt.ArrayLike) -> None:
        """Put the motors at ``q`` (2,) [rad], the passive joints at zero, all at rest (for tests)."""
        q1, q2 = _pair(q, "q [rad]")
        d = self.data
        d.qpos[self._q] = 0.0
        d.qvel[self._v] = 0.0
        d.qpos[self._qa[0]] = q1
        d.qpos[self._qa[1]] = q2
        mujoco.mj_forward(self.model, d)

    def apply_joint_torques(self, tau: npt.ArrayLike) -> None:
        """Set the shoulder and elbow motor torques (2,) [N·m] for the next steps.

        Each is clipped to its limit; a non-finite one is sent as 0 (a drive refuses an invalid
        command); a wrong shape raises :class:`ConfigError`.
        """
        t1, t2 = _pair(tau, "joint torques [N·m]")
        l1, l2 = self._lim
        t1 = 0.0 if t1 - t1 != 0.0 else (l1 if t1 > l1 else (-l1 if t1 < -l1 else t1))
        t2 = 0.0 if t2 - t2 != 0.0 else (l2 if t2 > l2 else (-l2 if t2 < -l2 else t2))
        self.data.ctrl[self._u] = (t1, t2)

    # --- state ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def torque_limits(self) -> FloatArray:
        """The shoulder and elbow motors' torque limits (2,) [N·m]."""
        return np.array(self._lim)

    def joint_positions(self) -> FloatArray:
        """The motor encoders: shoulder and elbow angles (2,) [rad]."""
        d = self.data.qpos
        return np.array((d[self._qa[0]], d[self._qa[1]]))

    def joint_velocities(self) -> FloatArray:
        """The motor velocities, shoulder and elbow (2,) [rad/s]."""
        d = self.data.qvel
        return np.array((d[self._va[0]], d[self._va[1]]))

    def passive_deflections(self) -> FloatArray:
        """Ground truth: shoulder play, shoulder spring and elbow spring angles (3,) [rad]."""
        _, b, c, _, e = self.data.qpos[self._q].tolist()
        return np.array((b, c, e))

    def tip_position(self) -> FloatArray:
        """Ground-truth centre of the tip sphere (3,), world frame [m]."""
        a, b, c, d, e = self.data.qpos[self._q].tolist()
        t1 = a + b + c
        t2 = t1 + d + e
        bx, by, bz = self._base
        return np.array(
            (
                bx + self._l1 * math.cos(t1) + self._l2 * math.cos(t2),
                by + self._l1 * math.sin(t1) + self._l2 * math.sin(t2),
                bz,
            )
        )

    def tip_velocity(self) -> FloatArray:
        """Ground-truth velocity of the tip (3,), world frame [m/s]."""
        a, b, c, d, e = self.data.qpos[self._q].tolist()
        va, vb, vc, vd, ve = self.data.qvel[self._v].tolist()
        t1, w1 = a + b + c, va + vb + vc
        t2, w2 = t1 + d + e, w1 + vd + ve
        x1, y1 = self._l1 * math.cos(t1) * w1, self._l1 * math.sin(t1) * w1
        x2, y2 = self._l2 * math.cos(t2) * w2, self._l2 * math.sin(t2) * w2
        return np.array((-y1 - y2, x1 + x2, 0.0))

    # --- forces ---------------------------------------------------------------------------
    def tip_force_raw(self) -> FloatArray:
        """The planar force on the tip from its surroundings (3,), world frame [N], z = 0.

        From MuJoCo's ``force`` sensor at the tip site (what the stick exerts on the tip
        sphere), negated and rotated into the world frame: the contact force plus the sphere's
        d'Alembert inertia (5 g). Pressing into the surface reads a force pointing out of it.
        The vertical part (the sphere's weight, carried by the joints) is not reported.
        Evaluated at the start of the last step.
        """
        sx, sy, _ = self.data.sensordata[self._f].tolist()
        rot = self.data.site_xmat[self._site]
        c, s = float(rot[0]), float(rot[3])  # the site turns about z only
        return np.array((s * sy - c * sx, -s * sx - c * sy, 0.0))

    def contact_force(self) -> FloatArray:
        """Ground-truth total contact force on the tip (3,), world frame [N]."""
        d = self.data
        total = np.zeros(3)
        con = d.contact
        for i in range(int(d.ncon)):
            g1, g2 = int(con.geom1[i]), int(con.geom2[i])
            if self._tip_geom not in (g1, g2):
                continue
            mujoco.mj_contactForce(self.model, d, i, self._c6)
            f = self._c6[:3] @ con.frame[i].reshape(3, 3)  # on geom2, world frame
            total += f if g2 == self._tip_geom else -f
        return total

    def contacts(self) -> list[Contact]:
        """Every active contact (see :class:`lagless.world.Contact`), as of the start of the last step."""
        d = self.data
        out: list[Contact] = []
        c6 = np.zeros(6)
        for i in range(int(d.ncon)):
            c = d.contact[i]
            mujoco.mj_contactForce(self.model, d, i, c6)
            frame = np.asarray(c.frame, dtype=float).reshape(3, 3)
            names = self._geom_names
            out.append(
                Contact(
                    geom1=names[int(c.geom1)],
                    geom2=names[int(c.geom2)],
                    position=np.array(c.pos, dtype=float),
                    normal=frame[0].copy(),
                    distance=float(c.dist),
                    force=c6[:3] @ frame,
                )
            )
        return out

    # --- the surface's ground truth -------------------------------------------------------
    def surface_normal_at(self, point: npt.ArrayLike) -> FloatArray:
        """The inward unit normal (2,) of the surface at the point nearest to ``point``.

        ``point``: (x, y) or (x, y, z), world [m]. On the cylinder's axis, where every point is
        nearest, the normal where the surface faces the base.
        """
        p = np.asarray(point, dtype=float)
        dx, dy = float(self.surface_center[0] - p[0]), float(self.surface_center[1] - p[1])
        n = math.hypot(dx, dy)
        if not n > 0.0:
            into: FloatArray = self._into.copy()
            return into
        return np.array((dx / n, dy / n))

    def arc_point(self, angle: float, offset: float = 0.0) -> FloatArray:
        """The point (2,) world [m] ``offset`` [m] outside the surface where its outward normal
        is ``angle`` [rad] counter-clockwise (seen from above) from the normal facing the base.

        ``arc_point(a, TIP_RADIUS)`` is where the tip's centre is when it touches there.
        """
        c, s = math.cos(angle), math.sin(angle)
        fx, fy = -float(self._into[0]), -float(self._into[1])
        k = self.surface_radius + offset
        return self.surface_center + k * np.array((c * fx - s * fy, s * fx + c * fy))

    def surface_distance(self, point: npt.ArrayLike) -> float:
        """Distance of ``point`` (x, y[, z]) world [m] from the surface [m]; negative inside."""
        p = np.asarray(point, dtype=float)
        return math.hypot(float(p[0] - self.surface_center[0]), float(p[1] - self.surface_center[1])) - (
            self.surface_radius
        )
