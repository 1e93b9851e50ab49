"""The surface of a point cloud near a point: its outward normal and a point on it, as the
remote side of point-cloud MMT needs them in contact (eq. (5)'s normal, eq. (6)'s depth).

``"pca"`` (our default) fits a plane to the points within a radius, twice: the second time
without the points far off the first fit (flying pixels, leftovers of the robot); its
normal is the direction of least spread. ``"average"`` is eq. (11) of the point-cloud paper,
the mean of the unit vectors from the points to the query point, as the paper's proxy does:
where the camera samples one side of the contact more densely, that mean leans toward the
sparse side (tens of degrees on the book-and-plank scene), which turns normal force into
apparent friction.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

from lagless.systems.pointcloud.cloud_model import CloudSnapshot

__all__ = ["NormalMethod", "plane_through", "surface_at"]

FloatArray = npt.NDArray[np.float64]
NormalMethod = Literal["pca", "average"]


def plane_through(points: FloatArray, tolerance: float) -> tuple[FloatArray, FloatArray]:
    """A plane fitted to ``points`` (N, 3) [m] by least squares, then again without the
    points farther than ``tolerance`` [m] from it; its unit normal (either sign) and the
    centroid of the points kept."""
    centre = points.mean(axis=0)
    spread = points - centre
    _, vectors = np.linalg.eigh(spread.T @ spread)
    n = vectors[:, 0]
    keep = np.abs(spread @ n) <= tolerance
    if 3 <= int(keep.sum()) < len(points):
        centre = points[keep].mean(axis=0)
        spread = points[keep] - centre
        _, vectors = np.linalg.eigh(spread.T @ spread)
        n = vectors[:, 0]
    return n, centre


def surface_at(
    snapshot: CloudSnapshot,
    position: npt.ArrayLike,
    radius: float,
    tolerance: float,
    method: NormalMethod = "pca",
) -> tuple[FloatArray, FloatArray] | None:
    """The outward unit normal (toward ``position``) and a surface point, world frame, of the
    cloud ``snapshot`` near ``position`` (3,) [m], from its points within ``radius`` [m];
    None where there are fewer than 3."""
    tree = snapshot.tree
    if tree is None:
        return None
    centre = np.asarray(position, dtype=float) - snapshot.offset
    index = tree.query_ball_point(centre, radius)
    if len(index) < 3:
        return None
    points = snapshot.points[index]
    mean_point = points.mean(axis=0)
    if method == "pca":
        n, mean_point = plane_through(points, tolerance)
        if float(n @ (centre - mean_point)) < 0.0:
            n = -n
    else:
        away = centre - points
        lengths = np.linalg.norm(away, axis=1)
        keep = lengths > 1e-9
        n = (away[keep] / lengths[keep, None]).mean(axis=0)  # eq. (11), point-cloud paper
    norm = float(np.linalg.norm(n))
    if not norm > 1e-9:
        return None
    return n / norm, mean_point + snapshot.offset
