"""The physical truth: a thin wrapper over a MuJoCo model and its data, with named accessors.

A :class:`World` holds one ``mujoco.MjModel`` and one ``mujoco.MjData`` and gives cheap,
named access to what the remote side's sensors and actuators (and the scenario's ground-truth
metrics) need: the tool's position and velocity, the wrench at its force/torque site, the
contacts, body poses, and the three axis actuators.

The robot is a Cartesian stage: a carriage body on three slide joints along the world x, y
and z axes, carrying a tool body whose origin is the tool centre. Every id and address is
resolved once, at construction; the accessors only slice MuJoCo's arrays.

Timing of what the accessors return, after :meth:`World.step` (one ``mj_step``):

* joint positions/velocities, :meth:`World.tool_position` and :meth:`World.tool_velocity`
  are the state *after* the step;
* :meth:`World.tool_wrench_raw`, :meth:`World.contact_force`, :meth:`World.contacts` and
  :meth:`World.body_pose` come from the dynamics evaluation at the *start* of the step (the
  forces that acted during it, with the actuator command then applied), as ``mj_step``
  leaves them. A force sensor that reads them is therefore one step (1 ms) behind the state.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, cast

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError

__all__ = ["Contact", "World"]

FloatArray = npt.NDArray[np.float64]

_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)


class Contact(NamedTuple):
    """One active contact, world frame.

    geom1, geom2: the geom names (a geom without a name is ``"geom<id>"``).
    position: the contact point (3,) [m].
    normal: the unit contact normal (3,), pointing from geom1 towards geom2 [-].
    distance: signed distance between the surfaces [m]; negative = penetration.
    force: the force geom1 exerts on geom2 (3,) [N]; geom2 exerts the opposite on geom1. Its
        normal component is along ``+normal`` and never negative (contacts only push).
    """

    geom1: str
    geom2: str
    position: FloatArray
    normal: FloatArray
    distance: float
    force: FloatArray


def _name_id(model: mujoco.MjModel, kind: mujoco.mjtObj, count: int, name: str, what: str) -> int:
    i = int(mujoco.mj_name2id(model, kind, name))
    if i < 0:
        names = [mujoco.mj_id2name(model, kind, j) for j in range(count)]
        known = ", ".join(repr(n) for n in names if n)
        raise ConfigError(f"the model has no {what} named {name!r}; its {what}s: {known}")
    return i


def list_contacts(model: mujoco.MjModel, data: mujoco.MjData, geom_names: Sequence[str]) -> list[Contact]:
    """Every active contact of ``data`` as a :class:`Contact`, geoms named by ``geom_names``."""
    out: list[Contact] = []
    c6 = np.zeros(6)
    for i in range(int(data.ncon)):
        c = data.contact[i]
        mujoco.mj_contactForce(model, data, i, c6)
        frame = np.asarray(c.frame, dtype=float).reshape(3, 3)
        out.append(
            Contact(
                geom1=geom_names[int(c.geom1)],
                geom2=geom_names[int(c.geom2)],
                position=np.array(c.pos, dtype=float),
                normal=frame[0].copy(),
                distance=float(c.dist),
                force=c6[:3] @ frame,
            )
        )
    return out


class World:
    """A MuJoCo model and data, with cached ids and named accessors.

    model: the compiled model; joints: the names of the x, y, z slide joints (in that order,
    on consecutive degrees of freedom); tool_body: the body whose origin is the tool centre;
    site / force_sensor / torque_sensor: the force/torque site and its MuJoCo ``force`` and
    ``torque`` sensors; actuators: the x, y, z axis motors (gear 1).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        joints: tuple[str, str, str] = ("x", "y", "z"),
        tool_body: str = "tool",
        site: str = "ft_site",
        force_sensor: str = "ft_force",
        torque_sensor: str = "ft_torque",
        actuators: tuple[str, str, str] = ("motor_x", "motor_y", "motor_z"),
    ) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.timestep = float(model.opt.timestep)
        m = model
        obj = mujoco.mjtObj
        jids = [_name_id(m, obj.mjOBJ_JOINT, m.njnt, j, "joint") for j in joints]
        for axis, jid in enumerate(jids):
            if int(m.jnt_type[jid]) != _SLIDE or not np.allclose(m.jnt_axis[jid], np.eye(3)[axis]):
                raise ConfigError(f"joint {joints[axis]!r} must slide along world axis {axis}")
        qadr = [int(m.jnt_qposadr[j]) for j in jids]
        dadr = [int(m.jnt_dofadr[j]) for j in jids]
        if qadr != list(range(qadr[0], qadr[0] + 3)) or dadr != list(range(dadr[0], dadr[0] + 3)):
            raise ConfigError(f"joints {joints} must be consecutive in qpos and qvel")
        self._q = slice(qadr[0], qadr[0] + 3)
        self._v = slice(dadr[0], dadr[0] + 3)
        self._tool = _name_id(m, obj.mjOBJ_BODY, m.nbody, tool_body, "body")
        self._site = _name_id(m, obj.mjOBJ_SITE, m.nsite, site, "site")
        fs = _name_id(m, obj.mjOBJ_SENSOR, m.nsensor, force_sensor, "sensor")
        ts = _name_id(m, obj.mjOBJ_SENSOR, m.nsensor, torque_sensor, "sensor")
        self._f = slice(int(m.sensor_adr[fs]), int(m.sensor_adr[fs]) + 3)
        self._t = slice(int(m.sensor_adr[ts]), int(m.sensor_adr[ts]) + 3)
        aids = [_name_id(m, obj.mjOBJ_ACTUATOR, m.nu, a, "actuator") for a in actuators]
        if aids != list(range(aids[0], aids[0] + 3)):
            raise ConfigError(f"actuators {actuators} must be consecutive")
        for a, jid in zip(aids, jids, strict=True):
            if int(m.actuator_trnid[a, 0]) != jid or float(m.actuator_gear[a, 0]) == 0.0:
                raise ConfigError(
                    f"actuator {mujoco.mj_id2name(m, obj.mjOBJ_ACTUATOR, a)!r} "
                    "must drive its axis's joint with a non-zero gear"
                )
        self._u = slice(aids[0], aids[0] + 3)
        self._gear = m.actuator_gear[self._u, 0].copy()
        gx, gy, gz = self._gear.tolist()
        self._gears = (float(gx), float(gy), float(gz))
        self._bodies = {mujoco.mj_id2name(m, obj.mjOBJ_BODY, i) or f"body{i}": i for i in range(m.nbody)}
        self._geom_names = [mujoco.mj_id2name(m, obj.mjOBJ_GEOM, i) or f"geom{i}" for i in range(m.ngeom)]
        # the bodies that move with the tool: it and its ancestors below the world body; the
        # three slide joints must be the only joints among them
        moving: list[int] = []
        b = self._tool
        while b > 0:
            moving.append(b)
            b = int(m.body_parentid[b])
        chain_joints = sorted(int(m.body_jntadr[b]) + k for b in moving for k in range(int(m.body_jntnum[b])))
        if chain_joints != sorted(jids):
            raise ConfigError(f"body {tool_body!r} must be moved by exactly the joints {joints}")
        self._tool_geom = np.isin(m.geom_bodyid, moving)
        self._contact6 = np.zeros(6)
        self.reset()
        # Slide joints only: the site's orientation never changes; cache world-from-site,
        # negated, because MuJoCo's force/torque sensors give what the parent body exerts on the
        # tool, and we report what the surroundings exert on it.
        self._neg_rot = -self.data.site_xmat[self._site].reshape(3, 3).copy()
        self._site_is_world = bool(np.array_equal(self._neg_rot, -np.eye(3)))
        self._neg_rot_rows = tuple(tuple(row) for row in self._neg_rot.tolist())
        # views of MjData's memory, taken once (an attribute access builds a new view each time)
        d = self.data
        self._qpos, self._qvel, self._ctrl, self._xfrc = d.qpos, d.qvel, d.ctrl, d.xfrc_applied
        self._joint_q = self._qpos[self._q]
        self._joint_v = self._qvel[self._v]
        self._force_sensor = d.sensordata[self._f]
        home = self.data.xpos[self._tool] - self.data.qpos[self._q]
        home.flags.writeable = False
        self.home: FloatArray = home
        """The tool's position with all joints at zero, world frame [m]."""

    # --- commands -------------------------------------------------------------------------
    def step(self) -> None:
        """Advance the physics by one timestep (one ``mj_step``)."""
        mujoco.mj_step(self.model, self.data)

    def reset(self) -> None:
        """Reset to time 0 with the joints at zero and at rest, the drives holding the tool.

        The actuator commands start at the force that holds the tool still against gravity
        (within the force limit), as a robot powers up holding its position, so the sensors
        read a tool at rest (its weight) until the first command replaces them.
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
        d.ctrl[self._u] = d.qfrc_bias[self._v] / self._gear
        mujoco.mj_forward(m, d)

    def apply_actuator_forces(self, force: npt.ArrayLike) -> None:
        """Set the x, y, z actuator forces [N] for the next steps.

        MuJoCo clamps them to the actuators' control and force ranges (the force limit). A
        non-finite entry is sent as 0 N (a drive refuses an invalid command); a wrong shape
        raises :class:`ConfigError`.
        """
        try:
            if type(force) is np.ndarray and force.shape == (3,):
                x, y, z = force.tolist()
            else:
                x, y, z = cast("Sequence[float]", force)
            fx, fy, fz = float(x), float(y), float(z)
        except (TypeError, ValueError):
            raise ConfigError(f"actuator forces must be 3 numbers [N], got {force!r}") from None
        if fx - fx != 0.0 or fy - fy != 0.0 or fz - fz != 0.0:  # nan or inf
            fx, fy, fz = (v if v - v == 0.0 else 0.0 for v in (fx, fy, fz))
        gx, gy, gz = self._gears
        self.data.ctrl[self._u] = (fx / gx, fy / gy, fz / gz)  # a motor's force is gear × ctrl

    def drive_forces(self) -> FloatArray:
        """The x, y, z drive forces commanded now (3,) [N] (what the drives report)."""
        forces: FloatArray = self.data.ctrl[self._u] * self._gear
        return forces

    # --- state ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def joint_positions(self) -> FloatArray:
        """Positions of the x, y, z slide joints (3,) [m] (a copy)."""
        q: FloatArray = self.data.qpos[self._q].copy()
        return q

    @property
    def joint_velocities(self) -> FloatArray:
        """Velocities of the x, y, z slide joints (3,) [m/s] (a copy)."""
        v: FloatArray = self.data.qvel[self._v].copy()
        return v

    def tool_position(self) -> FloatArray:
        """Ground-truth tool centre (3,), world frame [m]: home + joint positions."""
        p: FloatArray = self.home + self._joint_q
        return p

    def tool_velocity(self) -> FloatArray:
        """Ground-truth tool velocity (3,), world frame [m/s]."""
        v: FloatArray = self._joint_v.copy()
        return v

    # --- forces ---------------------------------------------------------------------------
    def tool_force_raw(self) -> FloatArray:
        """The force part of :meth:`tool_wrench_raw` (3,) [N], without the torque."""
        if self._site_is_world:
            negated: FloatArray = np.negative(self._force_sensor)
            return negated
        s0, s1, s2 = self._force_sensor.tolist()  # the rotation in plain floats (every tick)
        (a, b, c), (d, e, f), (g, h, i) = self._neg_rot_rows
        return np.array((a * s0 + b * s1 + c * s2, d * s0 + e * s1 + f * s2, g * s0 + h * s1 + i * s2))

    def tool_wrench_raw(self) -> tuple[FloatArray, FloatArray]:
        """Force (3,) [N] and torque about the site (3,) [N·m] on the tool, world frame.

        From MuJoCo's ``force`` and ``torque`` sensors at the tool's site, negated and rotated
        into the world frame: the wrench that the tool's surroundings, other than the carriage
        it is mounted on, exert on it, plus its d'Alembert inertia. With ``m`` the mass of the
        tool body (everything beyond the sensor) and ``a`` its acceleration::

            force = (contact forces on the tool) + m * gravity - m * a

        so at rest in free space it reads the tool's weight, ``(0, 0, -m g)``; pressed into the
        wall at rest it reads the wall's push plus the weight. The torque is the moment of the
        same forces about the site (e.g. of friction at the contact point). Evaluated at the
        start of the last step (see the module docstring).
        """
        s = self.data.sensordata
        t: FloatArray = np.negative(s[self._t]) if self._site_is_world else self._neg_rot @ s[self._t]
        return self.tool_force_raw(), t

    def contact_force(self) -> FloatArray:
        """Ground-truth total contact force on the tool (3,), world frame [N].

        The sum over every contact involving a geom that moves with the tool, from
        ``mj_contactForce`` rotated out of the contact frame, signed as the force *on* the tool.
        """
        d = self.data
        ncon = int(d.ncon)
        if ncon == 0:
            return np.zeros(3)
        if d.nl == 0 and d.ne == 0 and d.nf == 0:
            # Fast path: with no joint-limit, equality or friction-loss rows, every
            # constraint force is a contact force, and the tool's three world-aligned slide
            # joints carry it as the generalised constraint force. Equal to the per-contact
            # sum below (tested against it).
            fast: FloatArray = d.qfrc_constraint[self._v].copy()
            return fast
        return self.contact_force_by_contact()

    def contact_force_by_contact(self) -> FloatArray:
        """:meth:`contact_force` summed contact by contact (the plain reference) [N]."""
        d = self.data
        total = np.zeros(3)
        ncon = int(d.ncon)
        con = d.contact
        g1, g2, frames = con.geom1, con.geom2, con.frame
        tool_geom = self._tool_geom
        c6 = self._contact6
        for i in range(ncon):
            on1, on2 = tool_geom[g1[i]], tool_geom[g2[i]]
            if on1 == on2:  # neither geom (or both) on the tool
                continue
            mujoco.mj_contactForce(self.model, d, i, c6)
            f = c6[:3] @ frames[i].reshape(3, 3)  # force on geom2, world frame
            total += -f if on1 else f
        return total

    def contacts(self) -> list[Contact]:
        """Every active contact (see :class:`Contact`), as of the start of the last step."""
        return list_contacts(self.model, self.data, self._geom_names)

    def body_pose(self, name: str) -> tuple[FloatArray, FloatArray]:
        """Position (3,) [m] and orientation quaternion (w, x, y, z) of a body, world frame."""
        try:
            i = self._bodies[name]
        except KeyError:
            known = ", ".join(repr(n) for n in self._bodies)
            raise ConfigError(f"unknown body {name!r}; the bodies are: {known}") from None
        return self.data.xpos[i].copy(), self.data.xquat[i].copy()

    @property
    def body_names(self) -> list[str]:
        """The body names, in model order (the world body first)."""
        return list(self._bodies)
