"""Cleaning a ToF depth map of what is not the environment: the robot's own tool and rod,
and the flying pixels at depth edges (our additions ahead of the point-cloud paper's
prefilter, Sec. III-C; inpainting then fills what they remove).

* :func:`without_robot`: the remote side knows its own geometry. The tool is a sphere at the
  measured tool position and its rod a vertical segment above it; a pixel whose reported
  point lies within a margin of either is the robot's, and so are ``dilation`` pixels around
  them (the flying pixels on the robot's outline). Only the pixels of the image box the
  robot can cover are tested.
* :func:`without_edges`: a pixel that differs from a 4-neighbour by more than a jump is a
  flying pixel candidate: it lies between an edge's two sides, where no surface is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

__all__ = ["Pinhole", "RobotShape", "robot_box", "without_edges", "without_robot"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RobotShape:
    """What the camera can see of the robot: the tool sphere's radius [m], the rod's radius
    and length above the tool centre [m], the margin grown around both [m] and the pixels
    removed around what they cover [px]."""

    tool_radius: float
    rod_radius: float
    rod_length: float
    margin: float
    dilation: int


@dataclass(frozen=True)
class Pinhole:
    """A camera's pose and intrinsics: optical centre (3,) and world-from-camera rotation
    (3, 3) [m], focal lengths and principal point [px], image size [px]."""

    position: FloatArray
    rotation: FloatArray
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int


def robot_box(camera: Pinhole, tool: FloatArray, shape: RobotShape) -> tuple[int, int, int, int] | None:
    """The image rows and columns ``[r0, r1) x [c0, c1)`` that the tool sphere and its rod,
    grown by the margin, can cover; None if none (everything if they reach behind the camera)."""
    reach = max(shape.tool_radius, shape.rod_radius) + shape.margin
    signs = np.array([(dx, dy, dz) for dx in (-1, 1) for dy in (-1, 1) for dz in (-1, 1)], dtype=float)
    top = tool + np.array((0.0, 0.0, shape.rod_length))
    corners = np.vstack((tool + reach * signs, top + reach * signs))
    local = (corners - camera.position) @ camera.rotation
    if np.any(local[:, 2] <= 1e-3):
        return 0, camera.height, 0, camera.width
    # a segment's image lies within the hull of its ends' images: the box of the corners'
    u = camera.fx * local[:, 0] / local[:, 2] + camera.cx
    v = camera.fy * local[:, 1] / local[:, 2] + camera.cy
    c0, c1 = max(math.floor(u.min()) - 1, 0), min(math.ceil(u.max()) + 2, camera.width)
    r0, r1 = max(math.floor(v.min()) - 1, 0), min(math.ceil(v.max()) + 2, camera.height)
    if c0 >= c1 or r0 >= r1:
        return None
    return r0, r1, c0, c1


def without_robot(depth: FloatArray, camera: Pinhole, tool: FloatArray, shape: RobotShape) -> FloatArray:
    """``depth`` (H, W) [m] with the robot's pixels removed (NaN); see the module docstring.

    camera: the camera that took it; tool: the tool centre (3,) world [m]
    """
    box = robot_box(camera, tool, shape)
    if box is None:
        return depth
    r0, r1, c0, c1 = box
    patch = depth[r0:r1, c0:c1]
    rows, cols = np.nonzero(np.isfinite(patch) & (patch > 0.0))
    z = patch[rows, cols]
    local = np.column_stack(
        ((cols + c0 - camera.cx) * z / camera.fx, (rows + r0 - camera.cy) * z / camera.fy, z)
    )  # eq. (2), point-cloud paper
    offset = local @ camera.rotation.T + (camera.position - tool)
    rod_gap = np.hypot(offset[:, 0], offset[:, 1])
    own = (np.linalg.norm(offset, axis=1) < shape.tool_radius + shape.margin) | (
        (offset[:, 2] > 0.0)
        & (offset[:, 2] <= shape.rod_length)
        & (rod_gap < shape.rod_radius + shape.margin)
    )
    mask = np.zeros(depth.shape, dtype=bool)
    mask[rows[own] + r0, cols[own] + c0] = True
    if shape.dilation > 0:
        mask = ndimage.binary_dilation(mask, iterations=shape.dilation)
    out = depth.copy()
    out[mask] = np.nan
    return out


def without_edges(depth: FloatArray, jump: float) -> FloatArray:
    """``depth`` (H, W) [m] with every pixel that differs from a 4-neighbour by more than
    ``jump`` [m] removed (NaN)."""
    padded = np.pad(depth, 1, mode="edge")
    with np.errstate(invalid="ignore"):
        steps = np.stack(
            (
                np.abs(padded[:-2, 1:-1] - depth),
                np.abs(padded[2:, 1:-1] - depth),
                np.abs(padded[1:-1, :-2] - depth),
                np.abs(padded[1:-1, 2:] - depth),
            )
        )
        edge = np.nanmax(np.where(np.isnan(steps), 0.0, steps), axis=0) > jump
    out = depth.copy()
    out[edge] = np.nan
    return out
