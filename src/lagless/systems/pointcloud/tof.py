"""A time-of-flight (ToF) depth camera on the robot, ray cast in the world with ToF defects.

The point-cloud MMT paper's Argos 3D-P100 gives 160 x 120 depth maps (10 cm to 5 m) at up
to 160 fps, run at 50 fps; it rides on the slave robot more than 20 cm from the tool, so it
sees the surface the tool is about to touch. :class:`ToFCamera` is that camera: it sits at
a site of the robot (``tof_mount`` in the book-and-plank scene: behind and to the side of
the tool, so that the tool's rod hides little of the path ahead), looks along a fixed axis,
moves with the robot without turning (the robot is a Cartesian stage), and casts one ray per pixel with
``mujoco.mj_multiRay`` through every geom, the robot's own included, so the rod and the tool
hide what lies behind them. Each hit's depth ``Z`` along the optical axis [m] then gets:

* noise: Gaussian, ``σ = (noise_std + noise_quadratic · Z²) / cos(incidence)`` (a ToF
  camera's range noise grows with distance and with weaker, oblique returns);
* invalid pixels (NaN): no hit, a depth outside ``[min_range, max_range]``, an incidence
  beyond ``grazing_limit``, and random dropouts (``dropout`` of the pixels);
* flying pixels: where a pixel's depth differs from a 4-neighbour's by more than
  ``edge_jump``, the pixel mixes the two returns with probability ``flying``: its depth is
  drawn uniformly between the two (what a ToF pixel straddling an edge reports).

Simplifications: no multipath, no intensity-dependent noise beyond the incidence term, no
motion blur; the camera's pose is exact (calibration is perfect).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.sensors.camera import look_at

__all__ = ["ToFCamera", "ToFParams"]

FloatArray = npt.NDArray[np.float64]


class _Scene(Protocol):
    model: mujoco.MjModel
    data: mujoco.MjData


@dataclass(frozen=True)
class ToFParams:
    """The ToF camera: image, optics, pose on the robot, and the defects of its depth maps."""

    width: int = param(160, "px", "image width", low=8, high=1280)
    height: int = param(120, "px", "image height", low=8, high=960)
    horizontal_fov: float = param(1.5708, "rad", "horizontal field of view (90°)", low=0.1, high=2.6)
    look_x: float = param(
        0.15, "-", "optical axis, world x component (normalised with y and z)", low=-1.0, high=1.0
    )
    look_y: float = param(0.15, "-", "optical axis, world y component", low=-1.0, high=1.0)
    look_z: float = param(-0.26, "-", "optical axis, world z component", low=-1.0, high=1.0)
    mount_site: str = param("tof_mount", "-", "the robot's site the camera's optical centre sits at")
    min_range: float = param(0.1, "m", "nearest valid depth", low=0.01, high=10.0)
    max_range: float = param(5.0, "m", "farthest valid depth", low=0.1, high=50.0)
    noise_std: float = param(0.0015, "m", "range noise at zero distance, face-on (std)", low=0.0, high=0.1)
    noise_quadratic: float = param(0.01, "1/m", "range noise growth with distance squared", low=0.0, high=1.0)
    grazing_limit: float = param(
        1.4, "rad", "incidence beyond which pixels are invalid (80°)", low=0.1, high=1.5708
    )
    dropout: float = param(0.002, "-", "fraction of pixels randomly invalid", low=0.0, high=1.0)
    edge_jump: float = param(
        0.02, "m", "depth step between neighbours that makes an edge", low=0.001, high=1.0
    )
    flying: float = param(0.5, "-", "probability that an edge pixel is a flying pixel", low=0.0, high=1.0)

    def __post_init__(self) -> None:
        check(self)
        if not self.min_range < self.max_range:
            raise ConfigError(
                f"min_range [m] must be below max_range ({self.max_range:g}), got {self.min_range!r}"
            )

    @property
    def focal_length(self) -> float:
        """fx = fy [px] of the horizontal field of view."""
        return self.width / 2 / math.tan(self.horizontal_fov / 2)

    @property
    def principal_point(self) -> tuple[float, float]:
        """(cx, cy) [px], the image centre."""
        return (self.width - 1) / 2, (self.height - 1) / 2


class ToFCamera:
    """Depth maps of the world from a camera riding on the robot, one ray cast a frame.

    world: anything with MuJoCo ``model`` and ``data`` (a :class:`lagless.world.World`);
    params: the camera; rng: the source of noise, dropouts and flying pixels (each frame
    draws the same amount from it, so a seeded run is reproducible).
    """

    def __init__(self, world: _Scene, params: ToFParams, rng: np.random.Generator) -> None:
        self._m = world.model
        self._d = world.data
        self.params = params
        self._rng = rng
        site = int(mujoco.mj_name2id(self._m, mujoco.mjtObj.mjOBJ_SITE, params.mount_site))
        if site < 0:
            raise ConfigError(f"the scene has no site named {params.mount_site!r} to mount the camera at")
        self._site = site
        forward = np.array((params.look_x, params.look_y, params.look_z))
        if not np.linalg.norm(forward) > 1e-6:
            raise ConfigError("the camera's optical axis (look_x, look_y, look_z) must not be zero")
        self.rotation = look_at(np.zeros(3), forward)
        f = params.focal_length
        cx, cy = params.principal_point
        u, v = np.meshgrid(np.arange(params.width, dtype=float), np.arange(params.height, dtype=float))
        local = np.stack(((u - cx) / f, (v - cy) / f, np.ones_like(u)), axis=-1).reshape(-1, 3)
        rays = local @ self.rotation.T
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        self._rays = np.ascontiguousarray(rays)
        self._axial = self._rays @ self.rotation[:, 2]  # depth per unit of range [-]
        n = params.width * params.height
        self._n = n
        self._shape = (params.height, params.width)
        self._geom = np.full(n, -1, dtype=np.int32)
        self._dist = np.zeros(n)
        self._normal = np.zeros(3 * n)
        self._vec = self._rays.reshape(-1)
        self._true: FloatArray = np.full(self._shape, np.nan)

    @property
    def position(self) -> FloatArray:
        """The optical centre now, world frame (3,) [m] (where the last step left the robot)."""
        return np.array(self._d.site_xpos[self._site])

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        """(fx, fy, cx, cy) [px] of the pinhole model (x right, y down, z forward)."""
        f = self.params.focal_length
        cx, cy = self.params.principal_point
        return f, f, cx, cy

    def capture(self) -> FloatArray:
        """A depth map (height, width): depth Z along the optical axis [m], NaN where invalid."""
        p = self.params
        n = self._n
        origin = np.array(self._d.site_xpos[self._site])
        mujoco.mj_multiRay(
            self._m,
            self._d,
            origin,
            self._vec,
            None,
            1,
            -1,
            self._geom,
            self._dist,
            self._normal,
            n,
            p.max_range,
        )
        hit = (self._geom >= 0) & (self._dist > 0.0)
        depth = np.where(hit, self._dist * self._axial, np.nan)
        cos_inc = np.clip(-np.einsum("ij,ij->i", self._normal.reshape(n, 3), self._rays), 0.0, 1.0)
        self._true = depth.reshape(self._shape).copy()
        noise = self._rng.standard_normal(n)
        drop = self._rng.random(n) < p.dropout
        fly_draw = self._rng.random(n)
        mix = self._rng.random(n)
        with np.errstate(divide="ignore", invalid="ignore"):
            sigma = (p.noise_std + p.noise_quadratic * depth**2) / np.maximum(cos_inc, 1e-3)
            measured = depth + sigma * noise
        measured = self._flying(measured.reshape(self._shape), fly_draw, mix).reshape(-1)
        grazing = cos_inc < math.cos(p.grazing_limit)
        with np.errstate(invalid="ignore"):
            valid = hit & ~drop & ~grazing & (measured >= p.min_range) & (measured <= p.max_range)
        out: FloatArray = np.where(valid, measured, np.nan).reshape(self._shape)
        return out

    def _flying(self, depth: FloatArray, draw: FloatArray, mix: FloatArray) -> FloatArray:
        """Flying pixels at depth edges: an edge pixel (a step above ``edge_jump`` to its
        farthest-off 4-neighbour) reports, with probability ``flying``, a depth drawn between
        its own and that neighbour's."""
        p = self.params
        padded = np.pad(depth, 1, mode="edge")
        step = np.zeros_like(depth)
        other = depth.copy()
        for neighbour in (padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:]):
            with np.errstate(invalid="ignore"):
                gap = np.abs(neighbour - depth)
                larger = gap > step  # NaN compares False: no edge to nothing
            step = np.where(larger, gap, step)
            other = np.where(larger, neighbour, other)
        edge = (step > p.edge_jump) & (draw.reshape(depth.shape) < p.flying)
        t = mix.reshape(depth.shape)
        return np.where(edge, depth + t * (other - depth), depth)

    def true_depth(self) -> FloatArray:
        """Ground truth: the exact depth of each pixel's hit in the last capture [m]; NaN: none."""
        return self._true.copy()

    def hit_geoms(self) -> npt.NDArray[np.int32]:
        """Ground truth: the geom each pixel's ray hit in the last capture; -1: none."""
        return self._geom.reshape(self._shape).copy()

    def pixel_rays(self) -> FloatArray:
        """Unit ray directions (H·W, 3) in the world frame, row by row (the camera never turns)."""
        return self._rays.copy()
