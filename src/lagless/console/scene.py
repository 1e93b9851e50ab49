"""What one scenario shows on the console's page, besides what every page shows.

Every page shows the handle (the gizmo the person drags), the command, the displayed force
as an arrow and a status panel (:mod:`lagless.console.page`). A scenario's
:class:`ConsoleScene` adds its own objects: the local model as the operator's side holds it
and the robot site's state as last reported, and says how its task frame, where the page
draws, relates to the device's coordinates, where the person's hand is.

A scene is made from the operator's site it shows (:class:`ConsoleSite`: a simulated
console's rig or a live operator's side; its factory is registered in
:mod:`lagless.console.registry`); :meth:`ConsoleScene.update` is called from the page's
thread, reads what the halves hold now and moves its objects. Reading a half's
state from another thread is a snapshot that may mix two ticks, which a display can bear;
nothing here writes to a half.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
import viser

from lagless.console.person import PersonLoop
from lagless.console.report_tap import ReportTap
from lagless.link import ChannelStats
from lagless.run import LocalHalf

__all__ = ["ConsoleScene", "ConsoleSite", "Markers"]

FloatArray = npt.NDArray[np.float64]
Vec3 = tuple[float, float, float]


class ConsoleSite(Protocol):
    """The operator's site as a console's page sees it: a simulated console's
    :class:`~lagless.console.rig.ConsoleRig`, or a live operator's side
    (:class:`~lagless.console.live.LiveConsole`).

    config: the scenario's config; local: the operator's half (a person seated in it);
    reports: its endpoint, noting the robot's reports; person: the person's tick
    """

    config: Any
    local: LocalHalf
    reports: ReportTap
    person: PersonLoop

    def force(self) -> FloatArray:
        """The force displayed to the person now [N]."""
        ...

    def link_stats(self) -> tuple[ChannelStats, ChannelStats]:
        """(forward, backward) as this site knows them."""
        ...


class ConsoleScene:
    """A scenario's objects on the page (module notes); this base shows nothing of its own,
    and its task frame is the device's.

    camera: where the page's camera starts, and the point it looks at, task frame [m]
    axes: the handle's axes that move (a planar task's handle moves in x and y only)
    handle_scale: the handle's size on the page [m]
    grid: the floor grid's centre (x, y) and its side, task frame [m]
    """

    camera: tuple[Vec3, Vec3] = ((-0.25, -0.3, 0.2), (0.0, 0.0, 0.0))
    axes: tuple[bool, bool, bool] = (True, True, True)
    handle_scale = 0.06
    grid: Vec3 = (0.0, 0.0, 0.6)

    def __init__(self, rig: ConsoleSite | None = None) -> None:
        self.rig = rig  # the site it shows
        self._handles: list[Any] = []

    def to_task(self, device: FloatArray) -> FloatArray:
        """Where the page draws the handle at ``device`` [m] (task frame [m])."""
        return np.asarray(device, dtype=float)

    def to_device(self, task: FloatArray) -> FloatArray:
        """The device position [m] whose handle the page draws at ``task`` [m]."""
        return np.asarray(task, dtype=float)

    def keep(self, handle: Any) -> Any:
        """Note ``handle`` (a scene node this scene added) for :meth:`remove`; returns it."""
        self._handles.append(handle)
        return handle

    def add(self, scene: viser.SceneApi) -> None:
        """Add the scenario's objects to ``scene``."""

    def update(self, now: float) -> None:
        """Move the objects to what the halves hold at the run's time ``now`` [s] (the
        page's thread)."""

    def status(self) -> tuple[str, ...]:
        """The scenario's lines of the status panel."""
        return ()

    def remove(self) -> None:
        """Take the scenario's objects off the page (before a new run's scene)."""
        for handle in self._handles:
            handle.remove()
        self._handles.clear()


class Markers:
    """Points that mark events (contacts, model updates) on the page: the newest ``keep``.

    scene: where to draw; name: the node's name; color: RGB 0-255; size: the points' size [m]
    """

    def __init__(self, scene: viser.SceneApi, name: str, color: tuple[int, int, int], size: float) -> None:
        self.points: deque[FloatArray] = deque(maxlen=64)
        self.handle = scene.add_point_cloud(
            name, points=np.zeros((1, 3), np.float32), colors=color, point_size=size, visible=False
        )
        self._shown = 0
        self.count = 0  # events marked so far

    def mark(self, point: FloatArray) -> None:
        """Add a marker at ``point`` [m] (task frame)."""
        self.points.append(np.asarray(point, dtype=float).copy())
        self.count += 1

    def show(self) -> None:
        """Draw the markers added since the last call (the page's thread)."""
        if self.count == self._shown:
            return
        self._shown = self.count
        self.handle.points = np.array(self.points, dtype=np.float32).reshape(-1, 3)
        self.handle.visible = True
