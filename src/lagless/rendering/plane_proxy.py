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

    def clear_model(self) -> None:
        """Render free space."""
        self._p = None
        self._n = None

    def render(self, device_position: np.ndarray) -> ProxyState:
        """The proxy and the force for the device at ``device_position`` [m]."""
        x = np.asarray(device_position, dtype=float)
        if self._n is None or self._p is None or not np.isfinite(x).all():
            return ProxyState(x.copy(), np.zeros_like(x), False)
        depth = float((x - self._p) @ self._n)  # > 0: the device is behind the surface
        if depth <= 0.0:
            return ProxyState(x.copy(), np.zeros_like(x), False)
        proxy = x - depth * self._n
        return ProxyState(proxy, self.stiffness * (proxy - x), True)
