"""From a ToF depth map to a point cloud in the world frame (Sec. III-D, point-cloud paper).

Three steps: pixel → camera (pinhole model, eq. (2)), camera → robot tool (R1, t1) and
tool → world (R2, t2), eq. (3).

Camera frame, as in :mod:`lagless.sensors.camera`: x to the right of the image, y down,
z forward along the optical axis; a pixel (u, v) is (column, row) with its centre at
integer coordinates. The depth d of a pixel is its z coordinate [m] (``zc = d``, eq. (2)).

Simplification (convention): eq. (2) of the paper reads ``xc = (ox − v)·zc/fx,
yc = (u − oy)·zc/fy`` with u the row and v the column, which makes x point to the left,
i.e. a mirrored (left-handed) frame for its camera mounting. We use the right-handed
convention of the rest of lagless, ``xc = (u − cx)·zc/fx, yc = (v − cy)·zc/fy`` with u the
column; a camera with a mirrored read-out is handled by flipping the image (or by R1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from lagless.errors import ConfigError

__all__ = [
    "RigidTransform",
    "ToFIntrinsics",
    "TransformLike",
    "camera_to_world",
    "deproject",
    "deproject_pixels",
    "project",
    "valid_mask",
]


@dataclass(frozen=True)
class ToFIntrinsics:
    """Pinhole intrinsics and valid range of a ToF depth camera.

    width, height: image size [px]
    fx, fy: focal lengths [px]; cx, cy: principal point [px] (column, row)
    min_range, max_range: depths outside [min_range, max_range] [m] are invalid
        (defaults: the 0.1-5 m work range of the paper's Argos 3D-P100)
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    min_range: float = 0.1
    max_range: float = 5.0

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ConfigError(f"ToF image {name} must be an integer >= 1 [px], got {value!r}")
        for name in ("fx", "fy", "cx", "cy", "min_range", "max_range"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.number):
                raise ConfigError(f"ToF intrinsic {name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ConfigError(f"ToF intrinsic {name} must be finite, got {value!r}")
        if not (self.fx > 0 and self.fy > 0):
            raise ConfigError(f"ToF focal lengths must be > 0 [px], got fx={self.fx}, fy={self.fy}")
        if not 0 < self.min_range < self.max_range:
            raise ConfigError(
                f"ToF valid range must satisfy 0 < min_range < max_range [m], "
                f"got {self.min_range}..{self.max_range}"
            )

    @property
    def shape(self) -> tuple[int, int]:
        """The depth map's array shape (height, width)."""
        return (int(self.height), int(self.width))


def valid_mask(depth: np.ndarray, intrinsics: ToFIntrinsics) -> np.ndarray:
    """Pixels of ``depth`` [m] that are finite and inside the camera's valid range (bool, same shape)."""
    d = np.asarray(depth, dtype=float)
    with np.errstate(invalid="ignore"):
        mask: np.ndarray = np.isfinite(d) & (d >= intrinsics.min_range) & (d <= intrinsics.max_range)
    return mask


def deproject_pixels(u: ArrayLike, v: ArrayLike, depth: ArrayLike, intrinsics: ToFIntrinsics) -> np.ndarray:
    """Camera-frame points (N, 3) [m] of pixels at column u, row v [px] with depth [m]; eq. (2)."""
    z = np.asarray(depth, dtype=float).reshape(-1)
    uu = np.asarray(u, dtype=float).reshape(-1)
    vv = np.asarray(v, dtype=float).reshape(-1)
    if not uu.shape == vv.shape == z.shape:
        raise ConfigError(f"u, v and depth must have the same size, got {uu.size}, {vv.size}, {z.size}")
    # eq. (2), point-cloud paper (right-handed convention, see module docstring)
    x = (uu - intrinsics.cx) * z / intrinsics.fx
    y = (vv - intrinsics.cy) * z / intrinsics.fy
    return np.column_stack((x, y, z))


def deproject(depth: np.ndarray, intrinsics: ToFIntrinsics) -> np.ndarray:
    """Camera-frame points (N, 3) [m] of the valid pixels of a depth map (H, W) [m], row by row.

    Invalid pixels (NaN, 0, or outside the valid range) give no point.
    """
    d = np.asarray(depth, dtype=float)
    if d.shape != intrinsics.shape:
        raise ConfigError(f"depth map must have shape {intrinsics.shape} (height, width), got {d.shape}")
    rows, cols = np.nonzero(valid_mask(d, intrinsics))
    return deproject_pixels(cols, rows, d[rows, cols], intrinsics)


def project(points: ArrayLike, intrinsics: ToFIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (N, 2) [px] as (column u, row v) and depths (N,) [m] of camera-frame points.

    The inverse of eq. (2); a point with z <= 0 has a meaningless pixel (inf or NaN).
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    if p.ndim != 2 or p.shape[1] != 3:
        raise ConfigError(f"points must have shape (N, 3), got {p.shape}")
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.column_stack(
            (intrinsics.fx * p[:, 0] / z + intrinsics.cx, intrinsics.fy * p[:, 1] / z + intrinsics.cy)
        )
    return uv, z.copy()


class _RigidTransformFields(NamedTuple):
    rotation: np.ndarray
    translation: np.ndarray


class RigidTransform(_RigidTransformFields):
    """A rigid transform p' = R·p + t: rotation (3, 3) and translation (3,) [m].

    ``a_in_b`` maps coordinates in frame a to frame b. Built through the constructor it
    is validated (finite, orthonormal rotation with det +1) and its arrays are read-only.
    ``b_in_c.compose(a_in_b)`` is ``a_in_c``.
    """

    __slots__ = ()

    #: tolerance of the orthonormality check |RᵀR − I| (compositions add ~1e-16 each)
    ORTHONORMAL_TOL = 1e-6

    def __new__(cls, rotation: ArrayLike, translation: ArrayLike) -> RigidTransform:
        r = np.array(rotation, dtype=float)
        t = np.array(translation, dtype=float)
        if r.shape != (3, 3):
            raise ConfigError(f"rotation must have shape (3, 3), got {r.shape}")
        if t.shape != (3,):
            raise ConfigError(f"translation must have shape (3,) [m], got {t.shape}")
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(t))):
            raise ConfigError("rotation and translation must be finite")
        if not np.allclose(r.T @ r, np.eye(3), rtol=0, atol=cls.ORTHONORMAL_TOL) or np.linalg.det(r) < 0:
            raise ConfigError("rotation must be orthonormal with determinant +1 (a proper rotation)")
        r.setflags(write=False)
        t.setflags(write=False)
        return super().__new__(cls, r, t)

    @classmethod
    def identity(cls) -> RigidTransform:
        """The identity transform."""
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def from_matrix(cls, matrix: ArrayLike) -> RigidTransform:
        """The transform of a 4x4 homogeneous matrix [[R, t], [0, 0, 0, 1]]."""
        m = np.asarray(matrix, dtype=float)
        if m.shape != (4, 4):
            raise ConfigError(f"a homogeneous transform must have shape (4, 4), got {m.shape}")
        if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0]):
            raise ConfigError("the last row of a homogeneous transform must be [0, 0, 0, 1]")
        return cls(m[:3, :3], m[:3, 3])

    def as_matrix(self) -> np.ndarray:
        """The 4x4 homogeneous matrix."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    def apply(self, points: ArrayLike) -> np.ndarray:
        """R·p + t of points (N, 3) or one point (3,) [m]; same shape out."""
        p = np.asarray(points, dtype=float)
        if p.shape[-1:] != (3,) or p.ndim > 2:
            raise ConfigError(f"points must have shape (N, 3) or (3,), got {p.shape}")
        out: np.ndarray = p @ self.rotation.T + self.translation
        return out

    def compose(self, other: RigidTransform) -> RigidTransform:
        """The transform that applies ``other`` first, then ``self``."""
        return RigidTransform(
            self.rotation @ other.rotation, self.rotation @ other.translation + self.translation
        )

    def inverse(self) -> RigidTransform:
        """The inverse transform: p = Rᵀ·(p' − t)."""
        rt = self.rotation.T
        return RigidTransform(rt, -(rt @ self.translation))


#: a RigidTransform, a 4x4 homogeneous matrix, or a (rotation, translation) pair
TransformLike = RigidTransform | np.ndarray | tuple[ArrayLike, ArrayLike]


def _as_transform(value: TransformLike, name: str) -> RigidTransform:
    if isinstance(value, RigidTransform):
        return value
    if isinstance(value, np.ndarray) and value.shape == (4, 4):
        return RigidTransform.from_matrix(value)
    if isinstance(value, tuple) and len(value) == 2:
        return RigidTransform(value[0], value[1])
    raise ConfigError(f"{name} must be a RigidTransform, a 4x4 matrix or a (rotation, translation) pair")


def camera_to_world(
    points: ArrayLike, camera_in_tool: TransformLike, tool_in_world: TransformLike
) -> np.ndarray:
    """World-frame points (N, 3) [m] of camera-frame points (N, 3) [m]; eq. (3).

    camera_in_tool: (R1, t1), the camera's pose on the robot tool
    tool_in_world: (R2, t2), the tool's pose in the world (from the robot's kinematics)
    """
    r1t1 = _as_transform(camera_in_tool, "camera_in_tool")
    r2t2 = _as_transform(tool_in_world, "tool_in_world")
    # eq. (3), point-cloud paper: p_w = R2·(R1·p_c + t1) + t2
    return r2t2.apply(r1t1.apply(points))
