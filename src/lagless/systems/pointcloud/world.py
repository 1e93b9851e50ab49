"""The book-and-plank scene of the point-cloud MMT paper (Fig. 11), built from SI parameters.

``scenes/book_and_plank.xml`` holds the scene: a Cartesian robot (the wall scene's stage,
with a rod, a camera arm and a ToF camera mount) above a hardcover book lying flat on a hard
base (object 1) and a plank sloping down away from the book's far edge on foam blocks
(object 2). :func:`build_book_plank_world` sets what :class:`BookPlankParams` gives and
compiles it into a :class:`lagless.world.World`.

Each object's contact is a MuJoCo soft contact whose static stiffness and damping are given
in SI (:func:`lagless.systems.direct.world.contact_solref`): the compliance of the book on its hard
base and of the plank on its foam is lumped into the contact of its top (the geometry itself
is rigid). The defaults sit near what the paper measured (Table II: k = 1410 and 870 N/m,
µ = 0.108 and 0.214).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.clock import TICK
from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.world.contact import CONTACT_IMPEDANCE, contact_solref
from lagless.world.world import World

__all__ = [
    "BOOK_TOP",
    "OBJECTS",
    "BookPlankParams",
    "book_edge",
    "build_book_plank_world",
    "place_tool",
    "surface_height",
]

BOOK_TOP = 0.06
"""Height of the book's top face above the table [m]."""
_BOOK_HALF = (0.1, 0.13)  # half length (x) and half width (y) of the book [m]
_PLANK_HALF = (0.1, 0.13, 0.015)  # half length, width and thickness of the plank [m]
_FOAM_HALF = 0.02  # half length (x) of a foam block [m]
OBJECTS = ("book", "plank")


@dataclass(frozen=True)
class BookPlankParams:
    """The book-and-plank scene's physical parameters (see ``lagless params xu_exploration``)."""

    book_stiffness: float = param(
        1400.0, "N/m", "contact stiffness of the book on its hard base", low=10.0, high=1e5
    )
    plank_stiffness: float = param(
        870.0, "N/m", "contact stiffness of the plank on its foam", low=10.0, high=1e5
    )
    # damping at most what the 0.5 kg tool allows at a 1 ms step (566 N·s/m; checked at build)
    book_damping: float = param(10.0, "N·s/m", "contact damping of the book", low=0.0, high=500.0)
    plank_damping: float = param(10.0, "N·s/m", "contact damping of the plank", low=0.0, high=500.0)
    book_friction: float = param(0.11, "-", "friction coefficient of tool on book", low=0.0, high=2.0)
    plank_friction: float = param(0.21, "-", "friction coefficient of tool on plank", low=0.0, high=2.0)
    plank_slope: float = param(
        0.1396,
        "rad",
        "downward slope of the plank away from the book (8°; at 0.15 its far foam is 1 mm tall)",
        low=0.0,
        high=0.15,
    )
    tool_radius: float = param(0.01, "m", "radius of the tool sphere", low=0.002, high=0.03)
    tool_mass: float = param(0.5, "kg", "moving mass of the stage and tool", low=0.01, high=20.0)
    tip_mass: float = param(
        0.02, "kg", "the part of tool_mass beyond the force/torque sensor", low=0.001, high=20.0
    )
    force_limit: float = param(20.0, "N", "actuator force limit per axis", low=0.1, high=1e3)

    def __post_init__(self) -> None:
        check(self)
        if not self.tip_mass < self.tool_mass:
            raise ConfigError(
                f"tip_mass [kg] must be below tool_mass ({self.tool_mass:g}), got {self.tip_mass!r}"
            )


def build_book_plank_world(params: BookPlankParams = BookPlankParams()) -> World:
    """The book-and-plank scene with ``params`` set, compiled, as a :class:`World`."""
    scene = resources.files("lagless.systems.pointcloud").joinpath("scenes/book_and_plank.xml")
    xml = scene.read_text(encoding="utf-8")
    spec = mujoco.MjSpec.from_string(xml)
    spec.option.timestep = TICK
    frame = spec.body("plank_frame")
    frame.pos = [_BOOK_HALF[0], 0.0, BOOK_TOP]
    half = math.sin(params.plank_slope / 2), math.cos(params.plank_slope / 2)
    frame.quat = [half[1], 0.0, half[0], 0.0]  # about +y: +x turns down by the slope
    plank = spec.geom("plank")
    plank.size = list(_PLANK_HALF)
    plank.pos = [_PLANK_HALF[0], 0.0, -_PLANK_HALF[2]]
    slope = math.tan(params.plank_slope)
    for name, fraction in (("foam_near", 0.15), ("foam_far", 0.85)):
        x = _BOOK_HALF[0] + fraction * 2 * _PLANK_HALF[0] * math.cos(params.plank_slope)
        # top at the plank's underside over the block's far side, so it never pokes through
        top = (
            BOOK_TOP
            - (x + _FOAM_HALF - _BOOK_HALF[0]) * slope
            - 2 * _PLANK_HALF[2] / math.cos(params.plank_slope)
        )
        foam = spec.geom(name)
        foam.pos = [x, 0.0, top / 2]
        foam.size = [_FOAM_HALF, _PLANK_HALF[1] - 0.01, top / 2]
    tool = spec.geom("tool")
    tool.size = [params.tool_radius, 0.0, 0.0]
    tool.mass = params.tip_mass  # beyond the sensor: its inertia is what the sensor also reads
    spec.geom("rod").mass = params.tool_mass - params.tip_mass  # the rest, before the sensor
    for name in ("motor_x", "motor_y", "motor_z"):
        act = spec.actuator(name)
        act.ctrlrange = [-params.force_limit, params.force_limit]
        act.forcerange = [-params.force_limit, params.force_limit]
    model = spec.compile()
    tool_id = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "tool"))
    effective_mass = 1.0 / float(model.body_invweight0[tool_id, 0])
    for name, k, b, mu in (
        ("book", params.book_stiffness, params.book_damping, params.book_friction),
        ("plank", params.plank_stiffness, params.plank_damping, params.plank_friction),
    ):
        _check_stable(name, k, b, effective_mass)
        solref, solimp = contact_solref(k, b, effective_mass, CONTACT_IMPEDANCE)
        geom = spec.geom(name)
        geom.solref = list(solref)
        geom.solimp = list(solimp)
        geom.friction = [mu, 0.005, 0.0001]
    return World(spec.compile())


def surface_height(x: npt.ArrayLike, params: BookPlankParams = BookPlankParams()) -> npt.NDArray[np.float64]:
    """Ground truth: the height of the top surface (book, then plank) at world x [m], for y
    over the objects (for metrics and tests)."""
    x = np.asarray(x, dtype=float)
    edge = _BOOK_HALF[0]
    return np.where(x <= edge, BOOK_TOP, BOOK_TOP - (x - edge) * math.tan(params.plank_slope))


def book_edge() -> float:
    """World x of the book's far edge, where the plank begins [m]."""
    return _BOOK_HALF[0]


def _check_stable(name: str, stiffness: float, damping: float, effective_mass: float) -> None:
    scale = effective_mass / (1.0 - CONTACT_IMPEDANCE)
    if stiffness > scale / TICK**2 or damping > scale / TICK:
        raise ConfigError(
            f"{name}_stiffness / {name}_damping too high for a {effective_mass:g} kg tool at a "
            f"{TICK:g} s step (at most {scale / TICK**2:.4g} N/m and {scale / TICK:.4g} N·s/m)"
        )


def place_tool(world: World, position: np.ndarray) -> None:
    """Put the robot's tool at rest at ``position`` [m], world frame (where the device origin
    maps), the drives holding it there, as after a homing move (simplification: the run
    starts there). A position out of the joints' reach is a :class:`ConfigError`."""
    world.reset()
    model, data = world.model, world.data
    for axis, name in enumerate(("x", "y", "z")):
        joint = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name))
        data.qpos[int(model.jnt_qposadr[joint])] = float(position[axis] - world.home[axis])
    mujoco.mj_forward(model, data)
    if not np.allclose(world.tool_position(), position, atol=1e-12):
        raise ConfigError(f"the tool cannot start at {position.tolist()} m (outside the joints' reach)")
