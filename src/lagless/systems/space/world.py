"""The air-bearing pod test-bed of the space-moving-objects paper (Fig. 4), built from SI parameters.

``scenes/air_bearing_pod.xml`` holds the scene: a pod on air bearings, free in the horizontal
plane (slide x, slide y, hinge z; Sec. III-C.3), and the remote robot, a 3-DOF Cartesian-stage
stand-in for the PHANToM Premium 1.5A, carrying one end effector: the gecko gripper (a flat
face plate with a latch, for catching) or a foam pad (for pushing), Sec. III-C.4.
:func:`build_pod_world` sets what :class:`PodWorldParams` gives and compiles it into a
:class:`PodWorld`, a :class:`lagless.world.World` (the robot's accessors) with the pod, the
the disturbances and the gripper's latch on top. The robot's position servo runs on the
robot site (:mod:`lagless.systems.space.servo`), from the encoders, like any drive's.

What acts on the pod, each physics step (``PodWorld.step``):

* the floor tilt, a constant world-frame force ``m a`` (``a = (a_x, a_y)`` of Sec. III-C.3,
  given in the paper in cm/s² and converted once, in :data:`PAPER_TILT_ACCEL`), applied
  through ``xfrc_applied`` at the centre of mass (not as a gravity component: gravity also
  acts on the robot);
* the air tube's tether force, unmodelled (Sec. IV-C): band-limited noise, a first-order
  low-pass (Ornstein-Uhlenbeck) process per world axis with a given stationary standard
  deviation and correlation time, drawn from the generator handed in, applied at an
  attachment point off the centre (so it also turns the pod a little);
* the air bearings' viscous drag, as joint damping of the pod's three joints (MuJoCo
  integrates it implicitly);
* the end effector's contact (soft, stiffness and damping in SI via
  :func:`lagless.systems.direct.world.contact_solref`) and, once latched, the gripper's weld.

The gripper's catch (Sec. III-C.4, IV-A) is judged by the test-bed's referee
(:class:`lagless.systems.space.referee.CatchReferee`) after every step; a catch closes the
latch (:meth:`PodWorld.engage_latch`), a MuJoCo weld equality activated at runtime with the
relative pose at that instant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from typing import NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.clock import TICK
from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.jit import kernel
from lagless.systems.space.referee import FACE_ANGLE, CatchReferee, Impact, wrap_angle
from lagless.world.contact import CONTACT_IMPEDANCE, contact_solref
from lagless.world.world import World

__all__ = [
    "CATCH_FACES",
    "EFFECTORS",
    "PAPER_TILT_ACCEL",
    "PlanarPose",
    "PlanarVelocity",
    "PodWorld",
    "PodWorldParams",
    "build_pod_world",
    "pod_forces",
]

FloatArray = npt.NDArray[np.float64]

_CM = 0.01  # [m] per [cm]: the paper gives the floor tilt in cm/s² (Sec. III-C.3)
PAPER_TILT_ACCEL = (-0.035 * _CM, 0.06 * _CM)
"""The floor tilt's acceleration of the pod (a_x, a_y), world frame [m/s²] (Sec. III-C.3:
-0.035 and 0.06 cm/s², converted here, once).

Applied as the force ``+m a``, as the text says ("the acceleration was modeled as"). Eq. (1),
read literally, subtracts the rotated ``a`` from the body-frame acceleration, which would make
the pod accelerate by ``-a``; the sign convention of the paper's model is ambiguous there.
"""

EFFECTORS = ("gripper", "pad")
CATCH_FACES = ("any", "+x", "+y", "-x", "-y")
_POD_HALF_HEIGHT = 0.05  # half the hull's height [m] (set in the scene file)
_DEFAULT_HALF_SIDE = 0.055  # half the hull's side in the scene file [m]
_FACE_POINTS = 4  # contact points of a face-on contact: the effector face's corners
_GEOM_OF = {"gripper": "gripper_plate", "pad": "pad"}
_VISUAL_OF = {"gripper": ("truss",), "pad": ()}


class PlanarPose(NamedTuple):
    """A pose in the floor's plane, world frame: x, y [m] and yaw about +z [rad]."""

    x: float
    y: float
    yaw: float


class PlanarVelocity(NamedTuple):
    """A planar velocity, world frame: vx, vy [m/s] and the yaw rate wz [rad/s]."""

    vx: float
    vy: float
    wz: float


@dataclass(frozen=True)
class PodWorldParams:
    """The pod test-bed's physical parameters (see the module docstring for what acts how).

    The defaults, and why:

    * pod_mass, pod_inertia: the paper's 1.3 kg and 0.0026 kg·m² (Sec. III-C.3).
      pod_length, pod_width: a square hull of 0.11 m, the side of the uniform square prism
      with that mass and inertia (sqrt(6 I / m) = 0.1095 m); 0.1 m tall (the steel tube with
      its acrylic plates on the wood base, Sec. III-C.5), its centre 0.06 m above the floor.
    * tilt_accel_x, tilt_accel_y: the paper's a_x, a_y (Sec. III-C.3), see
      :data:`PAPER_TILT_ACCEL`.
    * tether_force_std 5 mN with a 0.5 s correlation time (a random acceleration of 3.8 mm/s²,
      about six times the modelled tilt, drifting over seconds), attached 1 cm behind the
      centre (it turns the pod by a few degrees over a 3 s trial; at 3 cm the turn reached
      20°, more than the paper's occasional over-rotation): small but not nothing; the paper
      blames the air tubing and the floor for the prediction errors that remain (Sec. IV-C)
      but gives no size. drag 5 mN·s/m, angular_drag
      1e-5 N·m·s/rad: time constants m / c and I / c of 260 s, tiny, as air bearings are.
    * robot_mass 75 g: the apparent mass at the tip that the maker gives for the PHANToM
      Premium 1.5 (not in the paper); gripper_mass 0.1 kg (the truss, outriggers and boom) and
      pad_mass 10 g are estimates. force_limit 8.5 N: the Premium 1.5's peak force.
    * kp_*, ki_*, kd_*: the Cartesian gains of Sec. III-C.4, read as SI (N/m, N/(m·s),
      N·s/m). In those units they give the same damping ratio on x and y for any moving mass
      (kd / sqrt(kp) = 1/sqrt(10) = 2/sqrt(40)), 0.38 to 0.55 with this robot's 85-175 g,
      and they agree with the joint gains of Sec. III-C.2 (0.55 N·m/rad at a ~0.2 m link is
      ~14 N/m); read in cm or mm they would be 100 or 1000 times stiffer, beyond what an 8.5 N
      device holds. The z integrator holds the robot's weight. control_period 2 ticks: the
      paper's 500 Hz control loop (Sec. III-C).
    * pad_stiffness 2000 N/m: a 1 cm thick, 6 x 5 cm soft polyurethane foam (E A / t with
      E ≈ 7 kPa); pad_damping 4 N·s/m gives a face-on restitution of about 0.35, a lossy foam.
      gripper_stiffness 5000 N/m: the truss and plate give a little; gripper_damping 8 N·s/m,
      restitution about 0.6: a hit that does not latch bounces off (Sec. IV-A). Both are
      face-on static values; the restitutions are measured with this robot and its servo.
    * catch_speed_max 0.6 m/s: the paper's catches succeeded for pods at 35 to 50 cm/s
      (Sec. IV-A, Table I), so the gripper must take at least 0.5 m/s; catch_speed_min 5 cm/s:
      a pod that barely drifts in does not collapse the truss (the paper gives no number).
      catch_angle 10°: the outriggers compensate "minor misalignment" (Sec. III-C.4), while an
      over-rotated pod was a hit (Sec. IV-A). catch_face any: acrylic catching plates were on
      each side of the pod (Sec. III-C.5). catch_offset 3 cm: the 8 cm plate lies wholly on the
      11 cm face within 1.5 cm of its middle; the outriggers' passive alignment is taken to
      add as much again (an estimate: the paper gives no number).
    * effector_yaw π/2: the effector faces +y, into the test-bed; a scenario turns it to meet
      the pod (the Premium's end effector was not actuated, but set by hand, Sec. III-C.4).
    """

    effector: str = param("gripper", "-", "end effector on the robot", choices=EFFECTORS)
    effector_yaw: float = param(
        math.pi / 2, "rad", "direction of the effector face's outward normal, from +x", low=-7.0, high=7.0
    )
    # the pod, Sec. III-C.3 and III-C.5
    pod_mass: float = param(1.3, "kg", "mass of the pod (Sec. III-C.3)", low=0.05, high=50.0)
    pod_inertia: float = param(
        0.0026, "kg·m²", "pod's moment of inertia about its vertical axis (Sec. III-C.3)", low=1e-5, high=1.0
    )
    pod_length: float = param(0.11, "m", "side of the pod's hull along its body x", low=0.03, high=0.4)
    pod_width: float = param(0.11, "m", "side of the pod's hull along its body y", low=0.03, high=0.4)
    tilt_accel_x: float = param(
        PAPER_TILT_ACCEL[0], "m/s^2", "floor tilt's acceleration along x (Sec. III-C.3)", low=-1.0, high=1.0
    )
    tilt_accel_y: float = param(
        PAPER_TILT_ACCEL[1], "m/s^2", "floor tilt's acceleration along y (Sec. III-C.3)", low=-1.0, high=1.0
    )
    tether_force_std: float = param(
        0.005, "N", "stationary std of the tether's force noise, per axis", low=0.0, high=5.0
    )
    tether_time_constant: float = param(
        0.5, "s", "correlation time of the tether's force noise", low=0.002, high=100.0
    )
    tether_arm: float = param(
        0.01, "m", "distance of the tether's attachment behind the pod's centre", low=0.0, high=0.2
    )
    drag: float = param(0.005, "N·s/m", "viscous drag of the air bearings", low=0.0, high=100.0)
    angular_drag: float = param(
        1e-5, "N·m·s/rad", "viscous drag of the air bearings on the pod's rotation", low=0.0, high=1.0
    )
    # the robot, Sec. III-C.4
    robot_mass: float = param(
        0.075, "kg", "apparent moving mass of the robot at its tip, without effector", low=0.01, high=20.0
    )
    gripper_mass: float = param(0.1, "kg", "mass of the gecko gripper", low=0.001, high=5.0)
    pad_mass: float = param(0.01, "kg", "mass of the foam pad", low=0.001, high=5.0)
    force_limit: float = param(8.5, "N", "actuator force limit per axis (PHANToM peak)", low=0.1, high=1e3)
    kp_x: float = param(10.0, "N/m", "position gain, x (Sec. III-C.4)", low=0.0, high=1e5)
    ki_x: float = param(0.0, "N/(m·s)", "integral gain, x (Sec. III-C.4)", low=0.0, high=1e5)
    kd_x: float = param(1.0, "N·s/m", "derivative gain, x (Sec. III-C.4)", low=0.0, high=1e4)
    kp_y: float = param(40.0, "N/m", "position gain, y (Sec. III-C.4)", low=0.0, high=1e5)
    ki_y: float = param(0.0, "N/(m·s)", "integral gain, y (Sec. III-C.4)", low=0.0, high=1e5)
    kd_y: float = param(2.0, "N·s/m", "derivative gain, y (Sec. III-C.4)", low=0.0, high=1e4)
    kp_z: float = param(50.0, "N/m", "position gain, z (Sec. III-C.4)", low=0.0, high=1e5)
    ki_z: float = param(10.0, "N/(m·s)", "integral gain, z (Sec. III-C.4)", low=0.0, high=1e5)
    kd_z: float = param(2.0, "N·s/m", "derivative gain, z (Sec. III-C.4)", low=0.0, high=1e4)
    control_period: int = param(
        2, "ticks", "period of the robot's servo loop (500 Hz, Sec. III-C)", low=1, high=100
    )
    # the end effectors' contacts
    # stiffness and damping at most what the effector's mass allows at a 1 ms step (checked
    # at build: about 1.78e5 N/m and 178 N·s/m with the gripper, 9.05e4 and 90.5 with the pad)
    gripper_stiffness: float = param(
        5000.0, "N/m", "contact stiffness of the gripper plate", low=10.0, high=1.7e5
    )
    gripper_damping: float = param(8.0, "N·s/m", "contact damping of the gripper plate", low=0.0, high=170.0)
    gripper_friction: float = param(0.3, "-", "friction coefficient, pod on gripper plate", low=0.0, high=2.0)
    pad_stiffness: float = param(2000.0, "N/m", "contact stiffness of the foam pad", low=10.0, high=9e4)
    pad_damping: float = param(4.0, "N·s/m", "contact damping of the foam pad", low=0.0, high=90.0)
    pad_friction: float = param(0.6, "-", "friction coefficient, pod on foam pad", low=0.0, high=2.0)
    # the gripper's catch envelope, Sec. III-C.4 and IV-A
    catch_speed_min: float = param(
        0.05, "m/s", "slowest relative normal speed that collapses the truss", low=0.0, high=10.0
    )
    catch_speed_max: float = param(
        0.6, "m/s", "fastest relative normal speed the gripper still catches", low=0.0, high=10.0
    )
    catch_angle: float = param(
        math.radians(10.0),
        "rad",
        "largest face-to-plate misalignment the gripper catches",
        low=0.0,
        high=0.785,
    )
    catch_face: str = param("any", "-", "the pod face(s) the gripper can catch", choices=CATCH_FACES)
    catch_offset: float = param(
        0.03, "m", "largest offset along the face of the gripper's centre from the pod's", low=0.0, high=1.0
    )

    def __post_init__(self) -> None:
        check(self)
        if not self.catch_speed_min < self.catch_speed_max:
            raise ConfigError(
                f"catch_speed_min [m/s] must be below catch_speed_max ({self.catch_speed_max:g}), "
                f"got {self.catch_speed_min!r}"
            )

    @property
    def gains(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The servo's (kp, ki, kd) per axis x, y, z (each (3,)) [N/m], [N/(m·s)], [N·s/m]."""
        return (
            np.array((self.kp_x, self.kp_y, self.kp_z)),
            np.array((self.ki_x, self.ki_y, self.ki_z)),
            np.array((self.kd_x, self.kd_y, self.kd_z)),
        )


def _three(v: npt.ArrayLike, what: str, n: int = 3) -> FloatArray:
    if n == 3 and isinstance(v, tuple) and len(v) == 3:  # the servo target's common case, fast
        a, b, c = v
        if type(a) is float and type(b) is float and type(c) is float:
            return np.array(v)
    try:
        a = np.array(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{what} must be {n} numbers, got {v!r}") from None
    if a.shape != (n,):
        raise ConfigError(f"{what} must be {n} numbers, got {v!r}")
    return a


class PodWorld(World):
    """The pod test-bed: the robot's :class:`World` accessors, plus the pod and the latch.

    Built by :func:`build_pod_world`. The robot's tool is the end effector: its position is
    the centre of the effector's contact face; its drives take Cartesian forces
    (:meth:`~lagless.world.World.apply_actuator_forces`, from the robot site's servo).
    :meth:`step` applies the pod's disturbances, advances the physics by one tick and judges
    new contacts. State is read after the step, forces and contacts from its start, as for
    :class:`World`.
    """

    def __init__(self, model: mujoco.MjModel, params: PodWorldParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        self._ready = False  # World.__init__ calls reset() before this class is set up
        obj = mujoco.mjtObj
        pod = int(mujoco.mj_name2id(model, obj.mjOBJ_BODY, "pod"))
        self._pod = pod
        jnt = int(model.body_jntadr[pod])
        self._pq = slice(int(model.jnt_qposadr[jnt]), int(model.jnt_qposadr[jnt]) + 3)
        self._pv = slice(int(model.jnt_dofadr[jnt]), int(model.jnt_dofadr[jnt]) + 3)
        self._pod_origin = model.body_pos[pod, :2].copy()  # the pod body's position at qpos = 0
        self._pod_geom = int(mujoco.mj_name2id(model, obj.mjOBJ_GEOM, "pod_hull"))
        self._eff_geom = int(mujoco.mj_name2id(model, obj.mjOBJ_GEOM, _GEOM_OF[params.effector]))
        self._fiducial = int(mujoco.mj_name2id(model, obj.mjOBJ_SITE, "fiducial"))
        self._latch = int(mujoco.mj_name2id(model, obj.mjOBJ_EQUALITY, "latch"))  # -1 for the pad
        super().__init__(model, tool_body=params.effector)
        m = self.model
        psi = params.effector_yaw
        self._normal = np.array((math.cos(psi), math.sin(psi)))  # the effector face's outward normal
        tool = int(mujoco.mj_name2id(m, obj.mjOBJ_BODY, params.effector))
        self._tool_quat = self.data.xquat[tool].copy()  # slide joints only: constant
        self._tool_rot = self.data.xmat[tool].reshape(3, 3).copy()
        self._pod_z = float(m.body_pos[pod, 2])
        self._tilt = params.pod_mass * np.array((params.tilt_accel_x, params.tilt_accel_y))
        self._tilt_f = (float(self._tilt[0]), float(self._tilt[1]))
        self._phi = math.exp(-self.timestep / params.tether_time_constant)
        self._kick = params.tether_force_std * math.sqrt(1.0 - self._phi**2)
        self._noise_block = np.zeros((0, 2))
        self._noise_next = 0
        self._pre_time = 0.0
        self._pre_qpos = np.zeros(m.nq)
        self._pre_qvel = np.zeros(m.nv)
        self.referee = CatchReferee(params, self._latch >= 0)
        """Judges the pod's contacts with the effector, after every step."""
        self._ready = True
        self.reset()
        self._load_kernels()

    def _load_kernels(self) -> None:
        """Call this world's kernel once on scratch copies (nothing of the world changes), so
        it is compiled or loaded here, not on the first tick (nor in a forked process)."""
        pod_forces(
            self._xfrc.copy(), self._pod, self._qpos, 0, 0.0, 0.0, 0.0, 0.0, np.zeros(2), 0.0, 0.0, 0.0
        )

    # --- commands -------------------------------------------------------------------------
    def reset(
        self, pod_pose: Sequence[float] | None = None, pod_velocity: Sequence[float] | None = None
    ) -> None:
        """Reset to time 0: the robot at home and at rest, holding its weight; the latch open.

        pod_pose: (x, y, yaw) of the pod, world frame [m, m, rad]; default: at rest, face-on
        to the effector, 0.1 m in front of it (:meth:`facing_pose`). pod_velocity: its
        (vx, vy, wz) [m/s, m/s, rad/s], to launch it; default at rest. The drives hold the
        robot's weight (as a robot powers up holding its position). The tether force starts
        at a draw from its stationary distribution.
        """
        super().reset()
        if not self._ready:
            return
        pose = self.facing_pose(0.1) if pod_pose is None else _three(pod_pose, "pod_pose [m, m, rad]")
        vel = np.zeros(3) if pod_velocity is None else _three(pod_velocity, "pod_velocity [m/s, m/s, rad/s]")
        if not (np.isfinite(pose).all() and np.isfinite(vel).all()):
            raise ConfigError(f"pod_pose and pod_velocity must be finite, got {pod_pose!r}, {pod_velocity!r}")
        m, d = self.model, self.data
        d.qpos[self._pq] = (pose[0] - self._pod_origin[0], pose[1] - self._pod_origin[1], pose[2])
        d.qvel[self._pv] = vel
        if self._latch >= 0:
            d.eq_active[self._latch] = 0
        self.referee.reset()
        self._tether = np.zeros(2)  # the tether's force (fx, fy) [N]
        if self._kick > 0.0:
            self._tether = self.params.tether_force_std * self._rng.standard_normal(2)
        mujoco.mj_forward(m, d)

    def push(self, velocity: Sequence[float]) -> None:
        """Launch the pod: set its velocity (vx, vy, wz) [m/s, m/s, rad/s], world frame, at once.

        Simplification: the hand's push (Sec. IV-A) is an impulse, over before the next step.
        A wrong shape or a non-finite value raises :class:`ConfigError`.
        """
        v = _three(velocity, "pod velocity [m/s, m/s, rad/s]")
        if not np.isfinite(v).all():
            raise ConfigError(f"pod velocity must be finite, got {velocity!r}")
        self.data.qvel[self._pv] = v

    def release(self) -> None:
        """Open the gripper's latch (the adhesive turned off); the pod is free again."""
        if self._latch >= 0:
            self.data.eq_active[self._latch] = 0
        self.referee.caught = False

    def step(self) -> None:
        """One tick: the pod's forces, ``mj_step``, the referee's judgement of a new contact."""
        d = self.data
        self._apply_pod_forces()
        self._pre_time = float(d.time)
        self._pre_qpos[:] = self._qpos
        self._pre_qvel[:] = self._qvel
        mujoco.mj_step(self.model, d)
        self.referee.judge(self)

    # --- the pod --------------------------------------------------------------------------
    def pod_pose(self) -> PlanarPose:
        """Ground truth: the pod's centre of mass and yaw, world frame [m, m, rad].

        The yaw is the hinge angle, continuous (not wrapped).
        """
        q = self.data.qpos[self._pq]
        return PlanarPose(float(q[0] + self._pod_origin[0]), float(q[1] + self._pod_origin[1]), float(q[2]))

    def pod_velocity(self) -> PlanarVelocity:
        """Ground truth: the pod's centre-of-mass velocity and yaw rate, world frame [m/s, rad/s]."""
        v = self.data.qvel[self._pv]
        return PlanarVelocity(float(v[0]), float(v[1]), float(v[2]))

    def fiducial_pose(self) -> PlanarPose:
        """The fiducial marker's pose on top of the pod, as an overhead tracker sees it.

        x, y of the marker's centre [m] and its yaw wrapped to [-π, π) [rad], from the site's
        frame as of the start of the last step (like :meth:`World.body_pose`).
        """
        d = self.data
        p = d.site_xpos[self._fiducial]
        r = d.site_xmat[self._fiducial]
        return PlanarPose(float(p[0]), float(p[1]), math.atan2(float(r[3]), float(r[0])))

    def pod_wrench(self) -> tuple[float, float, float]:
        """The tilt and tether force (fx, fy) [N] and torque wz [N·m] applied in the last step."""
        f = self.data.xfrc_applied[self._pod]
        return float(f[0]), float(f[1]), float(f[5])

    def facing_pose(self, gap: float, offset: float = 0.0, yaw_error: float = 0.0) -> PlanarPose:
        """The pod pose with its catching face towards the effector face, ``gap`` in front of it.

        gap: distance along the effector's normal from the effector face to the pod's nearest
        point [m]; offset: shift of the pod's centre along the effector face (to the normal's
        left) [m]; yaw_error: a turn of the pod from face-on [rad]. The catching face is
        ``catch_face``, or ``+x`` when any face catches.
        """
        p = self.params
        face = "+x" if p.catch_face == "any" else p.catch_face
        along, across = (p.pod_length, p.pod_width) if face in ("+x", "-x") else (p.pod_width, p.pod_length)
        reach = (along * abs(math.cos(yaw_error)) + across * abs(math.sin(yaw_error))) / 2
        n = self._normal
        centre = self.home[:2] + n * (gap + reach) + np.array((-n[1], n[0])) * offset
        yaw = p.effector_yaw + math.pi - FACE_ANGLE[face] + yaw_error
        return PlanarPose(float(centre[0]), float(centre[1]), wrap_angle(yaw))

    # --- the catch ------------------------------------------------------------------------
    @property
    def caught(self) -> bool:
        """Whether the gripper's latch holds the pod."""
        return self.referee.caught

    @property
    def catch_time(self) -> float | None:
        """Simulated time of the (last) catch [s], None until the pod is caught."""
        return self.referee.catch_time

    @property
    def hit_count(self) -> int:
        """Contacts of the effector with the pod that began and did not latch, since reset."""
        return self.referee.hits

    @property
    def impacts(self) -> list[Impact]:
        """Every contact start since reset, as judged (a copy)."""
        return list(self.referee.impacts)

    @property
    def pre_step_time(self) -> float:
        """The simulated time at the start of the last step [s]."""
        return self._pre_time

    def pre_step_motion(self) -> tuple[PlanarPose, PlanarVelocity, tuple[float, float]]:
        """The pod's pose and velocity and the tool's (vx, vy) [m/s], world frame, at the
        start of the last step (just before its contact forces acted)."""
        q = self._pre_qpos[self._pq]
        v = self._pre_qvel[self._pv]
        tool_v = self._pre_qvel[self._v]
        pose = PlanarPose(float(q[0]) + self._pod_origin[0], float(q[1]) + self._pod_origin[1], float(q[2]))
        return (
            pose,
            PlanarVelocity(float(v[0]), float(v[1]), float(v[2])),
            (float(tool_v[0]), float(tool_v[1])),
        )

    def effector_contact(self) -> FloatArray | None:
        """The mean point of the pod's contacts with the effector [m], world frame, or None
        when they do not touch."""
        d = self.data
        ncon = int(d.ncon)
        if not ncon:
            return None
        g1 = d.contact.geom1[:ncon]
        g2 = d.contact.geom2[:ncon]
        pod, eff = self._pod_geom, self._eff_geom
        mask = ((g1 == pod) & (g2 == eff)) | ((g1 == eff) & (g2 == pod))
        if not mask.any():
            return None
        point: FloatArray = d.contact.pos[:ncon][mask].mean(axis=0)
        return point

    # --- internals ------------------------------------------------------------------------
    def _apply_pod_forces(self) -> None:
        # Simplification: the floor's unevenness is the constant tilt alone, the tether a random
        # force at a fixed attachment point, the bearings' friction viscous (joint damping).
        w0 = w1 = 0.0
        if self._kick > 0.0:
            w0, w1 = self._normal_pair().tolist()
        fx, fy = self._tilt_f
        pod_forces(
            self._xfrc,
            self._pod,
            self._qpos,
            self._pq.start + 2,
            fx,
            fy,
            self._phi,
            self._kick,
            self._tether,
            w0,
            w1,
            self.params.tether_arm,
        )

    def _normal_pair(self) -> FloatArray:
        if self._noise_next >= len(self._noise_block):
            self._noise_block = self._rng.standard_normal((1000, 2))
            self._noise_next = 0
        w: FloatArray = self._noise_block[self._noise_next]
        self._noise_next += 1
        return w

    def engage_latch(self) -> None:
        """Weld the pod to the gripper in their present relative pose (the latch closes)."""
        m, d = self.model, self.data
        q = d.qpos[self._pq]
        pod_pos = np.array((q[0] + self._pod_origin[0], q[1] + self._pod_origin[1], self._pod_z))
        tool_pos = self.tool_position()
        pod_quat = np.array((math.cos(q[2] / 2), 0.0, 0.0, math.sin(q[2] / 2)))
        inv_tool = np.zeros(4)
        mujoco.mju_negQuat(inv_tool, self._tool_quat)
        rel_quat = np.zeros(4)
        mujoco.mju_mulQuat(rel_quat, inv_tool, pod_quat)
        data = m.eq_data[self._latch]
        data[0:3] = 0.0  # anchor at the pod's origin
        data[3:6] = self._tool_rot.T @ (pod_pos - tool_pos)  # the pod's position in the gripper's frame
        data[6:10] = rel_quat
        data[10] = 1.0  # torque scale
        d.eq_active[self._latch] = 1


def build_pod_world(
    params: PodWorldParams = PodWorldParams(), rng: np.random.Generator | None = None
) -> PodWorld:
    """The pod test-bed with ``params`` set, compiled, as a :class:`PodWorld`.

    rng: the source of the tether's force noise; None gives a generator seeded with 0, so a
    run without one is still deterministic. The effector geom has priority over the pod's
    hull, so its stiffness, damping and friction are the ones of their contact.
    """
    if rng is None:
        rng = np.random.default_rng(0)
    scene = resources.files("lagless.systems.space").joinpath("scenes/air_bearing_pod.xml")
    xml = scene.read_text(encoding="utf-8")
    spec = mujoco.MjSpec.from_string(xml)
    spec.option.timestep = TICK
    other = "pad" if params.effector == "gripper" else "gripper"
    if params.effector == "pad":
        spec.delete(spec.equality("latch"))  # the pad has no latch (before its body goes)
    spec.delete(spec.body(other))
    for name in _VISUAL_OF[other]:
        spec.delete(spec.geom(name))
    # the pod: mass and inertia (Sec. III-C.3); roll and pitch inertia set equal to the yaw
    # inertia (simplification: the pod has no roll or pitch freedom, they never act)
    pod = spec.body("pod")
    pod.mass = params.pod_mass
    pod.inertia = [params.pod_inertia] * 3
    hx, hy = params.pod_length / 2, params.pod_width / 2
    spec.geom("pod_hull").size = [hx, hy, _POD_HALF_HEIGHT]
    # the visual parts stay inside the hull's outline (an overhead camera sees only the hull)
    spec.geom("pod_base").size = [hx - 0.003, hy - 0.003, 0.004]
    spread = min(hx, hy) / _DEFAULT_HALF_SIDE
    for name in ("bearing_1", "bearing_2", "bearing_3"):
        bearing = spec.geom(name)
        bearing.pos = [bearing.pos[0] * spread, bearing.pos[1] * spread, bearing.pos[2]]
        bearing.size = [min(0.015, 0.25 * min(hx, hy)), 0.004, 0.0]
    marker = min(0.025, 0.8 * min(hx, hy))
    spec.geom("fiducial_marker").size = [marker, marker, 0.0005]
    for name, damping in (("pod_x", params.drag), ("pod_y", params.drag), ("pod_yaw", params.angular_drag)):
        joint = spec.joint(name)
        # a number, or (newer MuJoCo) a list whose first entry is the linear coefficient
        n = int(np.size(np.asarray(joint.damping)))
        joint.damping = damping if n == 1 else [damping] + [0.0] * (n - 1)
    # the robot. Simplification: the PHANToM's joint-space dynamics (Abbott's model, Sec.
    # III-C.2) are lumped into a constant apparent mass on three world-aligned slides, without
    # its configuration-dependent inertia or backdrive friction, and its wrist is fixed (the
    # effector's orientation is a parameter, as the Premium's end effector was not actuated).
    spec.body("carriage").mass = params.robot_mass
    spec.body(params.effector).mass = params.gripper_mass if params.effector == "gripper" else params.pad_mass
    half = params.effector_yaw / 2
    spec.body("effector").quat = [math.cos(half), 0.0, 0.0, math.sin(half)]
    for name in ("motor_x", "motor_y", "motor_z"):
        act = spec.actuator(name)
        act.ctrlrange = [-params.force_limit, params.force_limit]
        act.forcerange = [-params.force_limit, params.force_limit]
    # The contact: the mass its normal row sees in MuJoCo's diagonal approximation (the sum of
    # the two bodies' translational inverse weights, read from a first compile).
    model = spec.compile()
    iw = model.body_invweight0[:, 0]
    effective_mass = 1.0 / float(iw[model.body(params.effector).id] + iw[model.body("pod").id])
    if params.effector == "gripper":
        k, b, mu = params.gripper_stiffness, params.gripper_damping, params.gripper_friction
    else:
        k, b, mu = params.pad_stiffness, params.pad_damping, params.pad_friction
    # A flat face on the pod's flat side touches at the four corners of the effector's face:
    # four soft contacts in parallel. Held still, each carries its own spring and damper, so
    # each point gets a quarter: the face-on contact has the SI stiffness and damping set. In a
    # fast impact MuJoCo's solver couples the four rows: the contact then acts as if the mass
    # were (1 + 3 d) / (1 - d) times the effective mass, 1.44 for d = 0.1 (one point: 1.11).
    # An edge contact (a turned pod, two points) has half the stiffness, as a smaller contact
    # area has.
    share = 1.0 / _FACE_POINTS
    _check_stable(params.effector, k * share, b * share, effective_mass)
    solref, solimp = contact_solref(k * share, b * share, effective_mass, CONTACT_IMPEDANCE)
    geom = spec.geom(_GEOM_OF[params.effector])
    geom.solref = list(solref)
    geom.solimp = list(solimp)
    geom.friction = [mu, 0.005, 0.0001]
    return PodWorld(spec.compile(), params, rng)


def _check_stable(name: str, stiffness: float, damping: float, effective_mass: float) -> None:
    scale = effective_mass / (1.0 - CONTACT_IMPEDANCE)
    if stiffness > scale / TICK**2 or damping > scale / TICK:
        raise ConfigError(
            f"{name}_stiffness / {name}_damping too high for a {effective_mass:g} kg contact at a "
            f"{TICK:g} s step (at most {scale / TICK**2:.4g} N/m and {scale / TICK:.4g} N·s/m)"
        )


@kernel
def pod_forces(
    xfrc: FloatArray,
    pod: int,
    qpos: FloatArray,
    yaw_at: int,
    tilt_x: float,
    tilt_y: float,
    phi: float,
    kick: float,
    tether: FloatArray,
    w0: float,
    w1: float,
    arm: float,
) -> None:
    """The pod's applied wrench this tick into ``xfrc`` (MuJoCo's xfrc_applied) row ``pod``:
    the tilt force (tilt_x, tilt_y) [N] plus, with ``kick`` > 0, the tether's force, a
    first-order Gauss-Markov process ``f' = phi f + kick w`` (w: two standard normal draws;
    ``tether`` (2,) [N] updated in place) at ``arm`` [m] behind the centre along the body's
    -x (the yaw at qpos[yaw_at]), with its moment about z [N·m]."""
    fx, fy, torque = tilt_x, tilt_y, 0.0
    if kick > 0.0:
        tx = phi * tether[0] + kick * w0
        ty = phi * tether[1] + kick * w1
        tether[0], tether[1] = tx, ty
        yaw = qpos[yaw_at]
        rx, ry = -arm * math.cos(yaw), -arm * math.sin(yaw)
        torque = rx * ty - ry * tx
        fx, fy = fx + tx, fy + ty
    xfrc[pod, 0], xfrc[pod, 1], xfrc[pod, 2] = fx, fy, 0.0
    xfrc[pod, 3], xfrc[pod, 4], xfrc[pod, 5] = 0.0, 0.0, torque
