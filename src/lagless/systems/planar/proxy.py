"""A one-sided rigid plane rendered with a proxy (vision-augmented MMT paper, Sec. V-B).

The plane is the model ``(p, n)``: a point ``p`` [m] on it and the unit normal ``n``
pointing into the surface. In front of the plane the proxy follows the device; once the
device has passed through it, the proxy is the device position projected perpendicularly
onto the plane. The device renders ``F_m = K (x_proxy - x_m)``, eq. (3), which pushes it
back out along ``-n``. Task estimation (Sec. V-C) reads the same proxy: ``x_task`` is the
proxy, so the task is feasible against the model whatever the stiffness ``K``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lagless.config import check_range

__all__ = ["PlaneProxy", "ProxyState"]


class ProxyState(NamedTuple):
    """One rendering step.

    proxy: the proxy position [m]
    force: the force to display, eq. (3) [N]
    in_contact: the device is past the plane, so the proxy is constrained to it
    """

    proxy: np.ndarray
    force: np.ndarray
    in_contact: bool


class PlaneProxy:
    """Renders the current plane model; with no model, free space.

    stiffness: K of eq. (3) [N/m], as high as the device renders stably
    """

    def __init__(self, stiffness: float) -> None:
        check_range("stiffness [N/m]", stiffness, 0.0, 1e7, low_open=True)
        self.stiffness = float(stiffness)
        self._p: np.ndarray | None = None
        self._n: np.ndarray | None = None

    @property
    def has_model(self) -> bool:
        """Whether a plane is being rendered."""
        return self._n is not None

    def set_model(self, point: np.ndarray, normal: np.ndarray) -> None:
        """Render the plane through ``point`` [m] with inward ``normal``; eq. (2): p_m = p_s, n_m = n_s.

        A non-finite or zero normal clears the model (free space) rather than render nonsense.
        """
        p = np.asarray(point, dtype=float)
        n = np.asarray(normal, dtype=float)
        norm = float(np.linalg.norm(n))
        if not (np.isfinite(p).all() and math.isfinite(norm) and norm > 1e-9):
            self.clear_model()
            return
        self._p = p.copy()
        self._n = n / norm
        self._p_xyz: list[float] = self._p.tolist()
        self._n_xyz: list[float] = self._n.tolist()

    def move_model(self, point: list[float], normal: list[float]) -> None:
        """Replace the plane by one already known to be valid (finite, unit ``normal``), for
        example one blended from valid planes; skips the checks of :meth:`set_model`."""
        self._p_xyz, self._n_xyz = point, normal
        self._p = np.array(point)
        self._n = np.array(normal)

    def clear_model(self) -> None:
        """Render free space."""
        self._p = None
        self._n = None

    def render(self, device_position: np.ndarray) -> ProxyState:
        """The proxy and the force for the device at ``device_position`` [m]."""
        if self._n is None or self._p is None:
            return ProxyState(np.array(device_position, dtype=float), np.zeros(3), False)
        # Per axis in floats: this runs every haptic tick.
        x = np.asarray(device_position, dtype=float).tolist()
        p, n = self._p_xyz, self._n_xyz
        depth = sum((xi - pi) * ni for xi, pi, ni in zip(x, p, n, strict=True))  # > 0: behind the surface
        if not depth > 0.0:  # in front (or a non-finite position): free space
            free = np.array(x) if math.isfinite(depth) else np.array(self._p)
            return ProxyState(free, np.zeros(3), False)
        proxy = [xi - depth * ni for xi, ni in zip(x, n, strict=True)]
        k = self.stiffness
        force = [-k * depth * ni for ni in n]  # K (x_proxy - x_m), eq. (3)
        return ProxyState(np.array(proxy), np.array(force), True)
