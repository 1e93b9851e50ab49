"""The local plane model of the vision-augmented MMT paper, its update message, and its
rendering and task estimation on the local side (Sec. V-B and V-C).

A plane update is a :class:`~lagless.messages.ModelUpdate` named ``"plane"`` whose values
are ``(p_x, p_y, p_z, n_x, n_y, n_z)``: a point on the plane [m] and the unit normal
pointing into the surface, world (task) frame. An update with no values withdraws the
model: the local side renders free space.
"""

from __future__ import annotations

import math

import numpy as np

from lagless.config import check_range
from lagless.messages import Message, ModelUpdate, Packet, TaskCommand
from lagless.operators.device import HapticDevice
from lagless.systems.planar.proxy import PlaneProxy

__all__ = ["PLANE_MODEL", "PlaneFeedback", "parse_plane_update", "plane_update"]

PLANE_MODEL = "plane"


def plane_update(revision: int, point: np.ndarray | None, normal: np.ndarray | None) -> ModelUpdate:
    """The update message for the plane through ``point`` [m] with inward ``normal``
    (3-vectors), or, with either None, the message that withdraws the model."""
    if point is None or normal is None:
        return ModelUpdate(PLANE_MODEL, revision)
    values = (*np.asarray(point, dtype=float).tolist(), *np.asarray(normal, dtype=float).tolist())
    return ModelUpdate(PLANE_MODEL, revision, tuple(values))


def parse_plane_update(update: ModelUpdate) -> tuple[np.ndarray, np.ndarray] | None:
    """``(point, normal)`` of a plane update, or None if it withdraws the model or is not
    a well-formed plane (wrong name or number of values, zero normal)."""
    if update.model != PLANE_MODEL or len(update.values) != 6:
        return None
    point = np.array(update.values[:3])
    normal = np.array(update.values[3:])
    norm = float(np.linalg.norm(normal))
    if not norm > 1e-9:
        return None
    return point, normal / norm


class PlaneFeedback:
    """Renders the newest plane model with a proxy and estimates the operator's task.

    stiffness: proxy stiffness K of eq. (3) [N/m]
    smoothing_time: time constant [s] with which the rendered plane follows the newest
        update. 0 renders each update at once, eq. (2) as published. Our addition: in
        contact the model's location is the slave's measured position, so the rendered
        plane moves with the slave; a short first-order smoothing (tens of ms) keeps that
        coupling from setting the device bouncing on the plane.
    The task (Sec. V-C) is ``x_task`` = the proxy and ``F_task`` = the force the operator
    applies to the model, estimated as the negated displayed force (quasi-static: the
    handle's inertia is neglected). Updates older than the newest revision are ignored.
    """

    renders_model = True  # a local model: it stays valid while the link is down

    def __init__(self, stiffness: float, smoothing_time: float = 0.0) -> None:
        check_range("smoothing_time [s]", smoothing_time, 0.0, 10.0)
        self.proxy = PlaneProxy(stiffness)
        self.smoothing_time = float(smoothing_time)
        self.revision = -1
        self._target: tuple[list[float], list[float]] | None = None  # the newest model
        self._rendered: tuple[list[float], list[float]] | None = None
        self._last_t = -np.inf
        self._proxy_position = np.zeros(3)
        self._in_contact = False

    @property
    def rendered_plane(self) -> tuple[list[float], list[float]] | None:
        """The plane rendered now: a point on it [m] and its unit normal, task frame (None:
        no model)."""
        return self._rendered

    @property
    def in_contact(self) -> bool:
        """Whether the proxy was on the plane at the last rendered tick."""
        return self._in_contact

    @property
    def proxy_position(self) -> np.ndarray:
        """The proxy [m] as of the last rendered tick (the device position in free space)."""
        return self._proxy_position

    def on_packet(self, packet: Packet) -> None:
        msg = packet.message
        if not isinstance(msg, ModelUpdate) or msg.model != PLANE_MODEL or msg.revision <= self.revision:
            return
        self.revision = msg.revision
        plane = parse_plane_update(msg)
        if plane is None:
            self._target = self._rendered = None
            self.proxy.clear_model()
            return
        self._target = (plane[0].tolist(), plane[1].tolist())
        if self._rendered is None or self.smoothing_time == 0.0:
            self._rendered = self._target  # eq. (2): p_m = p_s, n_m = n_s
            self.proxy.set_model(*plane)

    def _follow(self, t: float) -> None:
        """Move the rendered plane toward the newest model (first order, ``smoothing_time``)."""
        dt = t - self._last_t
        self._last_t = t
        if self._target is None or self._rendered is None or self._rendered is self._target:
            return
        alpha = 1.0 - math.exp(-dt / self.smoothing_time) if math.isfinite(dt) else 1.0
        (p, n), (p_new, n_new) = self._rendered, self._target
        # In floats, per axis: this runs every haptic tick.
        p_list = [a + alpha * (b - a) for a, b in zip(p, p_new, strict=True)]
        n_list = [a + alpha * (b - a) for a, b in zip(n, n_new, strict=True)]
        norm = math.hypot(*n_list)
        n_list = [c / norm for c in n_list]
        self.proxy.move_model(p_list, n_list)
        self._rendered = (p_list, n_list)

    def force(self, t: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        if self.smoothing_time > 0.0:
            self._follow(t)
        state = self.proxy.render(position)
        self._proxy_position = state.proxy
        self._in_contact = state.in_contact
        return state.force

    def command(self, device: HapticDevice) -> Message:
        return TaskCommand(
            tuple(self._proxy_position.tolist()),  # type: ignore[arg-type]
            tuple(-f for f in device.force.tolist()),  # type: ignore[arg-type]
            self._in_contact,
        )
