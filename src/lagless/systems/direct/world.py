"""The wall scene, built from SI parameters.

``scenes/wall.xml`` holds the scene; :func:`build_wall_world` loads it with ``mujoco.MjSpec``,
sets what :class:`WallParams` gives, and compiles it. The wall's contact stiffness and damping
are given in SI and converted to MuJoCo's soft-contact parameters by
:func:`~lagless.world.contact.contact_solref`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import mujoco

from lagless.clock import TICK
from lagless.config import check_range
from lagless.errors import ConfigError
from lagless.world.contact import CONTACT_IMPEDANCE, contact_solref
from lagless.world.world import World

__all__ = [
    "JOINT_RANGE",
    "WALL_HALF_THICKNESS",
    "WallParams",
    "build_wall_world",
]


JOINT_RANGE = 0.15
"""Travel of each slide joint either side of home [m] (set in the scene file)."""

WALL_HALF_THICKNESS = 0.02
"""Half the wall's thickness along x [m]."""

_WALL_Y = (-0.3, 0.3)  # wall span along y [m]
_WALL_Z = (0.0, 0.6)  # wall span along z [m]


@dataclass(frozen=True)
class WallParams:
    """The wall scene's physical parameters.

    stiffness: wall contact stiffness [N/m]
    damping: wall contact damping [N·s/m]
    friction: Coulomb friction coefficient between tool and wall [-]
    wall_distance: x of the wall face, world frame, measured from the tool's home position [m];
        the tool touches it when its centre is ``tool_radius`` short of it
    tool_radius: radius of the tool sphere [m]
    tool_mass: moving mass of the robot's Cartesian stage and tool [kg] (all in the tool
        sphere, beyond the force/torque sensor; the drives add ``armature`` on top)
    force_limit: actuator force limit per axis [N]
    timestep: physics step [s]; must equal the 1 ms tick
    """

    stiffness: float = 3000.0
    damping: float = 5.0
    friction: float = 0.3
    wall_distance: float = 0.05
    tool_radius: float = 0.01
    tool_mass: float = 0.5
    force_limit: float = 20.0
    timestep: float = 0.001

    def __post_init__(self) -> None:
        check_range("stiffness [N/m]", self.stiffness, 0.0, 1e6, low_open=True)
        check_range("damping [N·s/m]", self.damping, 0.0, 1e4)
        check_range("friction [-]", self.friction, 0.0, 10.0)
        check_range("tool_radius [m]", self.tool_radius, 0.0, 0.05, low_open=True)
        check_range("tool_mass [kg]", self.tool_mass, 1e-3, 100.0)
        check_range("force_limit [N]", self.force_limit, 0.0, 1e4, low_open=True)
        # the sphere must start clear of the wall and be able to reach it
        reach = self.tool_radius + JOINT_RANGE
        wd = self.wall_distance
        if not (math.isfinite(wd) and self.tool_radius < wd < reach):
            raise ConfigError(
                f"wall_distance [m] must be in ({self.tool_radius:g}, {reach:g}) (clear of the "
                f"tool at home, within the joints' reach), got {self.wall_distance!r}"
            )
        if not (math.isfinite(self.timestep) and abs(self.timestep - TICK) <= 1e-12):
            raise ConfigError(f"timestep [s] must equal the tick, {TICK:g} s, got {self.timestep!r}")


def build_wall_world(params: WallParams = WallParams()) -> World:
    """The wall scene with ``params`` set, compiled, as a :class:`World`.

    The wall geom has priority over the tool's, so its friction, condim and contact
    parameters are the ones used for the tool-wall contact.
    """
    xml = resources.files("lagless.systems.direct").joinpath("scenes/wall.xml").read_text(encoding="utf-8")
    spec = mujoco.MjSpec.from_string(xml)
    spec.option.timestep = params.timestep
    home = spec.body("carriage").pos
    face_x = float(home[0]) + params.wall_distance
    wall = spec.geom("wall")
    wall.pos = [face_x + WALL_HALF_THICKNESS, sum(_WALL_Y) / 2, sum(_WALL_Z) / 2]
    wall.size = [WALL_HALF_THICKNESS, (_WALL_Y[1] - _WALL_Y[0]) / 2, (_WALL_Z[1] - _WALL_Z[0]) / 2]
    wall.friction = [params.friction, 0.005, 0.0001]
    wall.priority = 1
    wall.condim = 3
    tool = spec.geom("tool")
    tool.size = [params.tool_radius, 0.0, 0.0]
    tool.mass = params.tool_mass
    for name in ("motor_x", "motor_y", "motor_z"):
        act = spec.actuator(name)
        act.ctrlrange = [-params.force_limit, params.force_limit]
        act.forcerange = [-params.force_limit, params.force_limit]
    # The mass the wall's normal row sees is what MuJoCo's diagonal approximation uses for the
    # regulariser: read it from a first compile, then set the contact parameters.
    model = spec.compile()
    tool_id = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "tool"))
    effective_mass = 1.0 / float(model.body_invweight0[tool_id, 0])
    _check_stable(params, effective_mass)
    solref, solimp = contact_solref(params.stiffness, params.damping, effective_mass, CONTACT_IMPEDANCE)
    wall.solref = list(solref)
    wall.solimp = list(solimp)
    return World(spec.compile())


def _check_stable(params: WallParams, effective_mass: float) -> None:
    """Refuse a wall too stiff or too damped for the tool's mass at this timestep."""
    # a1 + b_ref v + k_ref r = ..., integrated with step h, needs k_ref h^2 and b_ref h well
    # below 1 for an accurate contact; allow at most 1.
    h = params.timestep
    scale = effective_mass / (1.0 - CONTACT_IMPEDANCE)
    k_max = scale / h**2
    b_max = scale / h
    if params.stiffness > k_max:
        raise ConfigError(
            f"stiffness [N/m] must be in (0, {k_max:.4g}] for a {effective_mass:g} kg tool at a "
            f"{h:g} s step, got {params.stiffness!r}"
        )
    if params.damping > b_max:
        raise ConfigError(
            f"damping [N·s/m] must be in [0, {b_max:.4g}] for a {effective_mass:g} kg tool at a "
            f"{h:g} s step, got {params.damping!r}"
        )
