"""A stereo camera's disparity image, ray cast in the world with realistic defects.

:class:`StereoCamera` casts one ray per pixel from the left camera's optical centre with
``mujoco.mj_multiRay``, through every geom (so the arm hides what lies behind it), and
turns each hit's depth ``Z`` [m] into the disparity a block matcher reports::

    d = round((fx·B / Z + noise) / step) · step        [px]

with Gaussian ``noise`` (``noise_std``) and sub-pixel quantisation ``step`` (1/16 px, as
common block matchers give). A pixel is invalid (NaN) where its ray hits nothing or beyond
``max_range``, and where matching fails on a surface seen edge-on: the probability of a
dropout grows linearly with the incidence angle between the ray and the hit surface's normal,
from 0 at ``dropout_start`` to 1 at ``dropout_full``. The normals come from MuJoCo's ray
cast. Only the left camera's view is cast (the right camera's own occlusions are ignored).

:func:`default_camera_model` puts the camera where a robot head would be, above, behind and
to the right of the arm's shoulder: at (-0.05, -0.33, 0.56) m, 0.8 m from the surface's near
side, looking 33° down. 160 x 120 px with fx = fy = 740 px (a 12.3° x 9.3° field of view,
about 0.17 m x 0.13 m at 0.8 m): one pixel is 1.08 mm at 0.8 m, so a 40 x 20 px region is
43 x 22 mm there (the paper's PR2 camera: 30 x 15 mm). The baseline is 0.09 m, so the
near side has a disparity of about 83 px and one 1/16 px step is about 0.6 mm of depth.
Along the surface's arc at the working height (angles as in
:meth:`lagless.systems.planar.arm_world.ArmWorld.arc_point`), the arc from -60° to +50° is in view, 0.79 to
0.89 m away; the rays meet it 36° to 45° from its normal between 0° and +50° (the camera's
side), 60° at -20°, 77° at -40° and 85° at -50°: the data thin out from -20° on and are gone
beyond -50°, as in the paper, where the camera gave nothing past one end of the arc.

The scenario captures at the named rate ``"stereo"`` (67 ticks, 14.9 Hz, like the PR2's
15 Hz disparity images). The geoms are seen where the world's last ``mj_step`` (or
``mj_forward``) put them: the pose at the start of the last step, 1 ms old. The static scene
(table, base, surface) is cast once; each frame re-casts only the pixels the arm may cover
(:class:`lagless.sensors.raycast.PixelRays`, ``ray_cast="moving"``), with the same image as
casting all 19,200 rays (``ray_cast="all"``): about 0.8 ms a frame instead of 3.4 ms here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.sensors.camera import StereoCameraModel, look_at
from lagless.sensors.raycast import PixelRays, RayHits
from lagless.systems.planar.world import CurvedSurfaceParams

__all__ = ["StereoCamera", "StereoParams", "default_camera_model"]

FloatArray = npt.NDArray[np.float64]


class _Scene(Protocol):
    model: mujoco.MjModel
    data: mujoco.MjData


@dataclass(frozen=True)
class StereoParams:
    """The stereo camera: image size and optics (for :func:`default_camera_model`), pose, and
    the defects of its disparity images (for :class:`StereoCamera`)."""

    width: int = param(160, "px", "image width", low=8, high=1280)
    height: int = param(120, "px", "image height", low=8, high=960)
    focal_length: float = param(740.0, "px", "focal length fx = fy", low=50.0, high=5000.0)
    baseline: float = param(0.09, "m", "distance between the two cameras", low=0.01, high=0.5)
    head_x: float = param(-0.05, "m", "x of the left camera's optical centre", low=-2.0, high=2.0)
    head_y: float = param(-0.33, "m", "y of the left camera's optical centre", low=-2.0, high=2.0)
    head_z: float = param(0.56, "m", "z of the left camera's optical centre", low=0.1, high=3.0)
    aim_angle: float = param(
        0.1745,
        "rad",
        "surface normal looked at, counter-clockwise from the one facing the base",
        low=-1.5,
        high=1.5,
    )
    aim_height: float = param(0.125, "m", "z of the point looked at on the surface", low=0.0, high=1.0)
    noise_std: float = param(0.1, "px", "standard deviation of the disparity noise", low=0.0, high=10.0)
    subpixel: float = param(0.0625, "px", "disparity quantisation step (0: none)", low=0.0, high=1.0)
    max_range: float = param(1.5, "m", "farthest range matched; beyond it: invalid", low=0.1, high=20.0)
    dropout_start: float = param(
        1.0472, "rad", "incidence angle where dropouts begin (1.0472 rad = 60°)", low=0.0, high=1.5708
    )
    dropout_full: float = param(
        1.4835, "rad", "incidence angle where all pixels drop out (1.4835 rad = 85°)", low=0.0, high=1.5708
    )
    latency: int = param(
        1,
        "frames",
        "frame periods from an exposure to its plane search reaching the estimator "
        "(1: in a process of its own, 0: at once, in the same process)",
        low=0,
        high=1,
    )
    ray_cast: str = param(
        "moving",
        "-",
        "rays cast per frame: moving (the static scene once, then only where moving geoms may be; "
        "the same image) or all",
        choices=("moving", "all"),
    )

    def __post_init__(self) -> None:
        check(self)
        if not self.dropout_start < self.dropout_full:
            raise ConfigError(
                f"dropout_start [rad] must be below dropout_full ({self.dropout_full:g}), "
                f"got {self.dropout_start!r}"
            )


def default_camera_model(
    params: StereoParams = StereoParams(), surface: CurvedSurfaceParams | None = None
) -> StereoCameraModel:
    """The head camera of the curved-surface scene (``surface``, default
    :class:`CurvedSurfaceParams`): at ``head_*``, looking at the surface point whose normal is
    ``aim_angle`` from the one facing the base, at ``aim_height``."""
    surface = CurvedSurfaceParams() if surface is None else surface
    centre = np.array((surface.surface_x, surface.surface_y))
    facing = -centre / np.linalg.norm(centre)  # from the axis towards the base (the origin)
    c, s = math.cos(params.aim_angle), math.sin(params.aim_angle)
    toward = np.array((c * facing[0] - s * facing[1], s * facing[0] + c * facing[1]))
    xy = centre + surface.surface_radius * toward
    target = np.array((xy[0], xy[1], params.aim_height))
    position = np.array((params.head_x, params.head_y, params.head_z))
    f = params.focal_length
    return StereoCameraModel(
        width=params.width,
        height=params.height,
        fx=f,
        fy=f,
        cx=(params.width - 1) / 2,
        cy=(params.height - 1) / 2,
        baseline=params.baseline,
        position=(float(position[0]), float(position[1]), float(position[2])),
        rotation=look_at(position, target),
    )


class _Pixels(NamedTuple):
    """What a frame needs of some pixels (flat arrays, one entry per pixel)."""

    geom: npt.NDArray[np.int32]  # geom hit within range, -1: none
    depth: FloatArray  # exact depth Z of the hit [m], NaN: none
    incidence: FloatArray  # angle between the ray and the hit surface's normal [rad], NaN: none
    drop: FloatArray  # probability that matching fails there (1 where nothing was hit) [-]


class StereoCamera:
    """Disparity images of the world, ray cast with ``mj_multiRay``.

    world: anything with MuJoCo ``model`` and ``data`` (an
    :class:`lagless.systems.planar.arm_world.ArmWorld`); model: the camera's geometry; rng:
    the source of noise and dropouts (each frame draws the same amount from it, so a seeded
    run is reproducible); params: the image defects (its size, optics and pose fields are
    :func:`default_camera_model`'s, unused here).
    """

    def __init__(
        self,
        world: _Scene,
        model: StereoCameraModel,
        rng: np.random.Generator,
        params: StereoParams = StereoParams(),
    ) -> None:
        self.camera = model
        self.params = params
        self._rng = rng
        self._shape = (model.height, model.width)
        self._n = model.height * model.width
        self._rays = PixelRays(
            world.model, world.data, model, params.max_range, all_rays=params.ray_cast == "all"
        )
        self._axial = self._rays.rays @ model.rotation[:, 2]  # depth per unit of range, each pixel [-]
        self._fb = model.fx * model.baseline
        self._a0 = params.dropout_start
        self._slope = 1.0 / (params.dropout_full - params.dropout_start)
        everywhere = np.arange(self._n)
        self._static = self._pixels(everywhere, self._rays.background)  # of the static scene
        self._geom, self._depth, self._incidence, _ = self._static

    def _pixels(self, pixels: npt.NDArray[np.intp], hits: RayHits) -> _Pixels:
        """Geom, depth, incidence and dropout probability of ``pixels`` from their ``hits``."""
        p = self.params
        hit = (hits.geom >= 0) & (hits.dist > 0.0) & (hits.dist <= p.max_range)
        depth = np.where(hit, hits.dist * self._axial[pixels], np.nan)
        cos_inc = -np.einsum("ij,ij->i", hits.normal, self._rays.rays[pixels])
        incidence = np.where(hit, np.arccos(np.clip(cos_inc, -1.0, 1.0)), np.nan)
        drop = np.where(hit, np.clip((incidence - self._a0) * self._slope, 0.0, 1.0), 1.0)
        return _Pixels(np.where(hit, hits.geom, -1).astype(np.int32), depth, incidence, drop)

    def capture(self) -> FloatArray:
        """A disparity image (height, width) [px]: NaN where invalid, never infinite."""
        p = self.params
        n = self._n
        pixels, hits = self._rays.cast_changes()
        static = self._static
        geom, depth = static.geom.copy(), static.depth.copy()
        incidence, drop = static.incidence.copy(), static.drop.copy()
        if pixels.size:
            geom[pixels], depth[pixels], incidence[pixels], drop[pixels] = self._pixels(pixels, hits)
        u = self._rng.random(n)
        noise = self._rng.standard_normal(n)
        with np.errstate(divide="ignore", invalid="ignore"):
            disparity = self._fb / depth + p.noise_std * noise  # NaN where nothing was hit
            if p.subpixel > 0.0:
                disparity = np.round(disparity / p.subpixel) * p.subpixel
            disparity[(u < drop) | ~(disparity > 0.0) | ~np.isfinite(disparity)] = np.nan
        self._geom, self._depth, self._incidence = geom, depth, incidence
        return disparity.reshape(self._shape)

    # --- ground truth of the last capture, for metrics and tests ----------------------------
    def hit_geoms(self) -> npt.NDArray[np.int32]:
        """The geom id each pixel's ray hit in the last capture (height, width); -1: none."""
        return self._geom.reshape(self._shape).copy()

    def true_depth(self) -> FloatArray:
        """The exact depth Z of each pixel's hit in the last capture (height, width) [m]; NaN: none."""
        return self._depth.reshape(self._shape).copy()

    def incidence(self) -> FloatArray:
        """Angle between each pixel's ray and the hit surface's normal (height, width) [rad]."""
        return self._incidence.reshape(self._shape).copy()
