"""A camera's pixel rays cast into a MuJoCo scene, re-casting each frame only what can have
changed.

Each pixel's ray meets the nearest geom along it (``mujoco.mj_multiRay``). The geoms of
bodies welded to the world never move, so :class:`PixelRays` casts every ray against them
once (the *background*) and, each frame, casts only the rays of the pixels that a moving
geom may cover, against the moving geoms only, keeping the nearer of the two hits. The
result is the same as casting every ray against the whole scene (``all_rays=True``, the
plain method, which the tests compare against).

Which pixels a moving geom may cover: the geom is bounded by spheres (a capsule by spheres
along its axis, each piece between two of them lying in the hull of the two; a sphere by
itself; any other geom by its bounding sphere). A perspective projection maps the hull of two
spheres into the hull of their images, and a sphere's image lies in the pixel rectangle that
the extreme corners of its camera-frame bounding box give (``u = fx·x/z + cx`` is monotone
in ``x`` and ``z`` over the box). A pixel is re-cast when its centre, where its ray passes,
lies within one pixel of such a rectangle. A sphere reaching behind the camera's image plane
has no such rectangle: then every pixel is re-cast.

A camera node in a process of its own casts into a :class:`PosedScene`: its own copy of the
model, posed each frame by the :data:`POSES` arrays that the simulation sends it.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.sensors.camera import StereoCameraModel

__all__ = ["POSES", "PixelRays", "PosedScene", "RayHits"]

POSES = ("geom_xpos", "geom_xmat", "xipos", "ximat")
"""What a ray cast reads of the scene's state: the geoms' frames, and the bodies' inertial
frames (MuJoCo culls rays by each body's bounding box, kept in that frame)."""


class PosedScene:
    """A scene posed by the poses it is sent (a copy of the model, its own data)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)

    def pose(self, poses: tuple[np.ndarray, ...], names: tuple[str, ...] = POSES) -> None:
        for name, value in zip(names, poses, strict=True):
            getattr(self.data, name)[:] = value


FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int32]

_CAPSULE_PIECES = 4  # pieces a capsule's axis is cut into for its pixel rectangles
_STATIC_GROUPS = np.array((1, 0, 0, 0, 0, 0), dtype=np.uint8)  # the cast model's group 0
_MOVING_GROUPS = np.array((0, 1, 0, 0, 0, 0), dtype=np.uint8)  # and group 1
_NEAR = 1e-6  # [m] spheres nearer than this to the camera's plane re-cast every pixel


class RayHits(NamedTuple):
    """One cast of every pixel's ray, row by row (v, then u), ``N = height · width``."""

    geom: IntArray  # (N,) id of the geom hit, -1: none
    dist: FloatArray  # (N,) range to the hit along the unit ray [m], -1: none
    normal: FloatArray  # (N, 3) unit surface normal at the hit, world frame [-]


class PixelRays:
    """Casts every pixel's ray of ``camera`` into the scene of ``model`` posed by ``data``.

    max_range: hits farther than this [m] are not looked for (``mj_multiRay``'s cutoff)
    all_rays: cast every ray against the whole scene each frame (the plain method)

    The moving geoms are those of bodies not welded to the world, and mocap bodies; the
    static scene is taken as it is at construction.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        camera: StereoCameraModel,
        max_range: float,
        *,
        all_rays: bool = False,
    ) -> None:
        self._model = model
        self._data = data
        self.camera = camera
        self.max_range = max_range
        self.all_rays = all_rays
        self._width, self._height = camera.width, camera.height
        self._n = camera.width * camera.height
        rays = np.ascontiguousarray(camera.pixel_rays(), dtype=np.float64)
        rays.flags.writeable = False
        self.rays = rays
        self._origin = np.array(camera.position, dtype=np.float64)
        self._rotation = camera.rotation
        body = model.geom_bodyid
        moving = (model.body_weldid[body] != 0) | (model.body_mocapid[body] >= 0)
        # A copy of the model whose geom groups say static (0) or moving (1), so that
        # mj_multiRay's group filter casts against one kind only.
        self._cast_model = copy.copy(model)
        self._cast_model.geom_group[:] = moving.astype(np.int32)
        self._spheres, self._pieces = _bounding_spheres(model, np.flatnonzero(moving))
        self._background = self._cast_background()
        for array in self._background:
            array.flags.writeable = False

    @property
    def background(self) -> RayHits:
        """Every pixel's nearest hit among the static geoms (read-only arrays)."""
        return self._background

    def cast(self) -> RayHits:
        """Every pixel's nearest hit in the scene as ``data`` poses it now."""
        pixels, near = self.cast_changes()
        bg = self._background
        geom, dist, normal = bg.geom.copy(), bg.dist.copy(), bg.normal.copy()
        geom[pixels], dist[pixels], normal[pixels] = near
        return RayHits(geom, dist, normal)

    def cast_changes(self) -> tuple[npt.NDArray[np.intp], RayHits]:
        """The pixels whose hit may differ from the :attr:`background` now (flat indices) and
        their nearest hits in the scene; every pixel with ``all_rays``."""
        if self.all_rays:
            return np.arange(self._n, dtype=np.intp), self._cast(self._model, self.rays, None)
        pixels = self.moving_pixels()
        bg = self._background
        geom, dist, normal = bg.geom[pixels], bg.dist[pixels], bg.normal[pixels]
        if pixels.size:
            near = self._cast(self._cast_model, self.rays[pixels], _MOVING_GROUPS)
            nearer = (near.geom >= 0) & ((geom < 0) | (near.dist < dist))
            geom[nearer] = near.geom[nearer]
            dist[nearer] = near.dist[nearer]
            normal[nearer] = near.normal[nearer]
        return pixels, RayHits(geom, dist, normal)

    def moving_pixels(self) -> npt.NDArray[np.intp]:
        """The flat indices of the pixels a moving geom may cover now (see the module docstring)."""
        geoms, local, radius = self._spheres
        if geoms.size == 0:
            return np.empty(0, dtype=np.intp)
        d = self._data
        xmat = d.geom_xmat[geoms].reshape(-1, 3, 3)
        centres = d.geom_xpos[geoms] + np.einsum("sij,sj->si", xmat, local)
        x, y, z = ((centres - self._origin) @ self._rotation).T
        if np.any(z - radius < _NEAR):
            return np.arange(self._n, dtype=np.intp)
        c = self.camera
        near_z, far_z = z - radius, z + radius
        u_lo = c.fx * np.minimum((x - radius) / near_z, (x - radius) / far_z) + c.cx
        u_hi = c.fx * np.maximum((x + radius) / near_z, (x + radius) / far_z) + c.cx
        v_lo = c.fy * np.minimum((y - radius) / near_z, (y - radius) / far_z) + c.cy
        v_hi = c.fy * np.maximum((y + radius) / near_z, (y + radius) / far_z) + c.cy
        a, b = self._pieces
        u0 = np.maximum(np.ceil(np.minimum(u_lo[a], u_lo[b])) - 1, 0).astype(int)
        u1 = np.minimum(np.floor(np.maximum(u_hi[a], u_hi[b])) + 1, self._width - 1).astype(int)
        v0 = np.maximum(np.ceil(np.minimum(v_lo[a], v_lo[b])) - 1, 0).astype(int)
        v1 = np.minimum(np.floor(np.maximum(v_hi[a], v_hi[b])) + 1, self._height - 1).astype(int)
        mask = np.zeros((self._height, self._width), dtype=bool)
        for i0, i1, j0, j1 in zip(v0.tolist(), v1.tolist(), u0.tolist(), u1.tolist(), strict=True):
            if i0 <= i1 and j0 <= j1:
                mask[i0 : i1 + 1, j0 : j1 + 1] = True
        return np.flatnonzero(mask)

    def _cast_background(self) -> RayHits:
        """Every ray against the static geoms, posed in a scene of their own (they never move)."""
        scene = mujoco.MjData(self._model)
        mujoco.mj_kinematics(self._model, scene)
        return self._cast(self._cast_model, self.rays, _STATIC_GROUPS, scene)

    def _cast(
        self,
        model: mujoco.MjModel,
        rays: FloatArray,
        groups: npt.NDArray[np.uint8] | None,
        data: mujoco.MjData | None = None,
    ) -> RayHits:
        n = len(rays)
        geom = np.empty(n, dtype=np.int32)
        dist = np.empty(n)
        normal = np.zeros(3 * n)  # MuJoCo leaves a miss's normal as it was
        mujoco.mj_multiRay(
            model,
            self._data if data is None else data,
            self._origin,
            np.ascontiguousarray(rays).reshape(-1),
            groups,
            1,
            -1,
            geom,
            dist,
            normal,
            n,
            self.max_range,
        )
        return RayHits(geom, dist, normal.reshape(n, 3))


def _bounding_spheres(
    model: mujoco.MjModel, geoms: npt.NDArray[np.intp]
) -> tuple[
    tuple[npt.NDArray[np.intp], FloatArray, FloatArray], tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]
]:
    """Spheres bounding the geoms (each: its geom, its centre in the geom's frame [m] and its
    radius [m]) and the pieces whose pixel rectangles are cast (each: two sphere indices, the
    same one twice for a lone sphere)."""
    owner: list[int] = []
    centres: list[tuple[float, float, float]] = []
    radii: list[float] = []
    first: list[int] = []
    second: list[int] = []
    for g in geoms.tolist():
        kind = int(model.geom_type[g])
        size = model.geom_size[g]
        start = len(owner)
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            half, radius = float(size[1]), float(size[0])
            for t in np.linspace(-1.0, 1.0, _CAPSULE_PIECES + 1).tolist():
                owner.append(g)
                centres.append((0.0, 0.0, t * half))
                radii.append(radius)
            first.extend(range(start, start + _CAPSULE_PIECES))
            second.extend(range(start + 1, start + _CAPSULE_PIECES + 1))
            continue
        radius = float(size[0]) if kind == mujoco.mjtGeom.mjGEOM_SPHERE else float(model.geom_rbound[g])
        if not radius > 0.0:  # a plane: unbounded
            radius = np.inf
        owner.append(g)
        centres.append((0.0, 0.0, 0.0))
        radii.append(radius)
        first.append(start)
        second.append(start)
    spheres = (np.array(owner, dtype=np.intp), np.array(centres).reshape(-1, 3), np.array(radii))
    return spheres, (np.array(first, dtype=np.intp), np.array(second, dtype=np.intp))
