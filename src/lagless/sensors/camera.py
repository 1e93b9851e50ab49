"""Pinhole stereo camera geometry: projection, deprojection and disparity.

Camera frame: x to the right of the image, y down, z forward along the optical axis.
A pixel (u, v) has its centre at integer coordinates; u grows with x, v with y. A
rectified stereo pair with baseline B [m] and focal length f [px] sees a point at depth
Z [m] with disparity ``d = f·B / Z`` [px].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lagless.errors import ConfigError

__all__ = ["StereoCameraModel", "look_at"]


def look_at(position: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """The world-from-camera rotation (3, 3) of a camera at ``position`` looking at ``target``.

    Columns are the camera's x (right), y (down) and z (forward) axes in the world frame;
    ``up`` (default world +z) fixes the roll.
    """
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=float)
    z = np.asarray(target, dtype=float) - np.asarray(position, dtype=float)
    norm = np.linalg.norm(z)
    if not norm > 0:
        raise ConfigError("a camera cannot look at its own position")
    z = z / norm
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ConfigError("the camera's view direction must not be parallel to 'up'")
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack((x, y, z))


@dataclass(frozen=True)
class StereoCameraModel:
    """Intrinsics and pose of a rectified stereo camera (the left camera's frame).

    width, height: image size [px]
    fx, fy: focal lengths [px]; cx, cy: principal point [px]
    baseline: distance between the two cameras [m]
    position: optical centre in the world frame [m]
    rotation: world-from-camera rotation (3, 3), columns = camera x, y, z axes in world
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    baseline: float
    position: tuple[float, float, float]
    rotation: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1:
            raise ConfigError(f"image size must be at least 1x1 px, got {self.width}x{self.height}")
        if not (self.fx > 0 and self.fy > 0 and self.baseline > 0):
            raise ConfigError("focal lengths [px] and baseline [m] must be > 0")
        r = np.asarray(self.rotation, dtype=float)
        if r.shape != (3, 3) or not np.allclose(r.T @ r, np.eye(3), atol=1e-9):
            raise ConfigError("rotation must be a 3x3 rotation matrix")
        object.__setattr__(self, "rotation", r)

    def pixel_rays(self) -> np.ndarray:
        """Unit ray directions (H·W, 3) in the world frame, row by row (v, then u)."""
        u, v = np.meshgrid(np.arange(self.width, dtype=float), np.arange(self.height, dtype=float))
        rays = np.stack(((u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)), axis=-1)
        rays = rays.reshape(-1, 3) @ self.rotation.T
        unit: np.ndarray = rays / np.linalg.norm(rays, axis=1, keepdims=True)
        return unit

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) [m] in the camera frame (N, 3) [m]."""
        local: np.ndarray = (np.asarray(points, dtype=float) - np.asarray(self.position)) @ self.rotation
        return local

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) [px] and depths (N,) [m] of world points (N, 3).

        A point behind the camera has a negative depth; its pixel is meaningless.
        """
        c = self.to_camera(np.atleast_2d(points))
        z = c[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.column_stack((self.fx * c[:, 0] / z + self.cx, self.fy * c[:, 1] / z + self.cy))
        return uv, z

    def deproject(self, u: np.ndarray, v: np.ndarray, disparity: np.ndarray) -> np.ndarray:
        """World points (N, 3) [m] of pixels (u, v) [px] with disparities [px] (> 0)."""
        d = np.asarray(disparity, dtype=float)
        z = self.fx * self.baseline / d
        x = (np.asarray(u, dtype=float) - self.cx) / self.fx * z
        y = (np.asarray(v, dtype=float) - self.cy) / self.fy * z
        world: np.ndarray = np.column_stack((x, y, z)) @ self.rotation.T + np.asarray(self.position)
        return world

    def disparity_of_depth(self, depth: np.ndarray) -> np.ndarray:
        """Disparity [px] of points at ``depth`` [m] along the optical axis."""
        return self.fx * self.baseline / np.asarray(depth, dtype=np.float64)
