"""The curved-surface scene's simulation: :class:`ArmWorld`, the compliant planar arm's model
and data with cached ids and named accessors.

:func:`lagless.systems.planar.world.build_curved_world` builds one from
:class:`~lagless.systems.planar.world.CurvedSurfaceParams` (the scene and its geometry are described
in :mod:`lagless.systems.planar.world`). Its joints, base to tip, are the actuated ``shoulder``, the
passive ``shoulder_play`` (the backlash) and ``shoulder_flex`` (a torsional spring), the
actuated ``elbow`` and the passive ``elbow_flex``, all hinges about z (the scene file's header
lists the chain); the robot knows only the two motors' angles.

Timing of what :class:`ArmWorld` returns after :meth:`ArmWorld.step` is as for
:class:`lagless.world.World`: positions and velocities are the state after the step; the tip
force, the contacts and the geoms' poses (what a ray cast sees) are from the start of it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, cast

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError
from lagless.systems.planar.arm_control import ArmKinematics
from lagless.world.world import Contact, list_contacts

if TYPE_CHECKING:
    from lagless.systems.planar.world import CurvedSurfaceParams

__all__ = ["ArmWorld", "MotorEncoders"]

FloatArray = npt.NDArray[np.float64]

_JOINTS = ("shoulder", "shoulder_play", "shoulder_flex", "elbow", "elbow_flex")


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


class MotorEncoders:
    """The arm's two motor encoders: the robot's own reading of its joints.

    world: the arm world
    """

    def __init__(self, world: ArmWorld) -> None:
        self._world = world

    def read(self) -> tuple[FloatArray, FloatArray]:
        """The shoulder and elbow motors' angles (2,) [rad] and velocities (2,) [rad/s]."""
        return self._world.joint_positions(), self._world.joint_velocities()


class ArmWorld:
    """The curved-surface scene's model and data, with cached ids and named accessors.

    model: a compiled curved-surface scene (from
    :func:`~lagless.systems.planar.world.build_curved_world`); params: the parameters it was built
    with (for the start configuration; None: the defaults, ``CurvedSurfaceParams()``). The
    robot's own knowledge is :meth:`joint_positions` / :meth:`joint_velocities` (the two
    motors' encoders) and :meth:`tip_force_raw` (the force/torque sensor at the tip);
    everything else is ground truth, for metrics and tests.
    """

    def __init__(self, model: mujoco.MjModel, params: CurvedSurfaceParams | None = None) -> None:
        if params is None:  # imported here: lagless.systems.planar.world imports this module
            from lagless.systems.planar.world import CurvedSurfaceParams

            params = CurvedSurfaceParams()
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
        return list_contacts(self.model, self.data, self._geom_names)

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
        return self.surface_center + k * np.array((c * fx - s * fy, s * fx + c * fy), dtype=np.float64)

    def surface_distance(self, point: npt.ArrayLike) -> float:
        """Distance of ``point`` (x, y[, z]) world [m] from the surface [m]; negative inside."""
        p = np.asarray(point, dtype=float)
        return math.hypot(float(p[0] - self.surface_center[0]), float(p[1] - self.surface_center[1])) - (
            self.surface_radius
        )
