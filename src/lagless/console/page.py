"""The operator console's page, served by viser (its client is bundled with it: the page
works offline, and this project writes no JavaScript of its own).

The scene, in the operator's frame (the device's, relative to the robot's home) [m]:

* ``/scene/wall``: the wall as the operator's side knows it (its declared place);
* ``/operator/handle``: the gizmo the person drags: the command, now. Dragging it is
  holding the deadman; letting go releases it, and the robot holds;
* ``/remote/robot``: the robot as the remote side last reported it (one backward delay
  old), beside the handle, so that the delay shows at a glance;
* ``/operator/force``: the displayed force as a line from the handle (1 cm per newton).

A status panel shows the delay, the loop's lateness, the drag's rate, the deadman and the
force. :meth:`ConsolePage.update` moves everything, from the console's loop thread's
snapshot, at 30 Hz or more (40 Hz, :data:`~lagless.console.app.PAGE_RATE`). Every browser
tab shows the same scene, and the tab that drags drives (read-only observer tabs are still
to come).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import viser

from lagless.devices import BrowserDevice

__all__ = ["ConsolePage", "ConsoleView"]

FloatArray = npt.NDArray[np.float64]

FORCE_SCALE = 0.01  # [m/N] of the force arrow
_KEEP_ALIVE = 0.05  # [s] between the repeats of a still drag's position (see ConsolePage)


@dataclass(frozen=True)
class ConsoleView:
    """What the page shows at one instant.

    command: the operator's command, the handle [m]
    robot: the robot as last reported (None before the first report) [m]
    force: the force displayed to the operator [N]
    enabled: the deadman is held
    time: the run's time [s]
    status: the status panel's lines
    """

    command: FloatArray
    robot: FloatArray | None
    force: FloatArray
    enabled: bool
    time: float
    status: tuple[str, ...]


class ConsolePage:
    """The page (module notes).

    port: where viser serves it, on 127.0.0.1
    device: the browser device the gizmo feeds
    clock: the clock the device's events are stamped with [s]
    wall_x: the wall face's x in the operator's frame [m]
    reach: the handle's limits, half-extents around the origin [m]

    viser's callbacks run on its own thread. While the person holds the gizmo still, the
    browser sends nothing, so the page repeats the held position every 50 ms for as long as
    the drag lasts and the tab is connected; a tab that goes away ends the drag. So the
    100 ms rule of :class:`~lagless.devices.BrowserDevice` catches a lost browser, not a
    still hand.
    """

    def __init__(
        self,
        port: int,
        device: BrowserDevice,
        clock: Callable[[], float],
        wall_x: float,
        reach: tuple[float, float, float],
        title: str = "lagless console",
    ) -> None:
        self.device = device
        self.clock = clock
        self.server = viser.ViserServer(host="127.0.0.1", port=port, label=title, verbose=False)
        self._lock = threading.Lock()
        self._dragging: int | None = None  # the client id of the tab that drags
        self._held = np.zeros(3)
        self.updates = 0  # update() calls that reached the page
        camera = self.server.initial_camera
        camera.position = (wall_x - 0.16, -0.2, 0.12)  # behind and beside the operator, at the wall
        camera.look_at = (wall_x * 0.5, 0.0, 0.0)
        camera.up = (0.0, 0.0, 1.0)
        camera.near = 0.005
        scene = self.server.scene
        scene.add_grid("/scene/grid", width=0.4, height=0.4, cell_size=0.02, section_size=0.1)
        self.wall = scene.add_box(
            "/scene/wall",
            color=(150, 150, 170),
            dimensions=(0.01, 0.2, 0.2),
            position=(wall_x + 0.005, 0.0, 0.0),
            opacity=0.6,
        )
        self.handle = scene.add_transform_controls(
            "/operator/handle",
            scale=0.06,
            disable_rotations=True,
            translation_limits=tuple((-r, r) for r in reach),  # type: ignore[arg-type]
        )
        scene.add_icosphere("/operator/handle/tip", radius=0.006, color=(40, 120, 255))
        self.robot = scene.add_icosphere("/remote/robot", radius=0.008, color=(255, 140, 0), opacity=0.8)
        self.force = scene.add_line_segments(
            "/operator/force", points=np.zeros((1, 2, 3)), colors=(220, 30, 30), thickness=4.0
        )
        self.status = self.server.gui.add_markdown("waiting for the run")
        self.handle.on_update(self._on_drag)
        self.server.on_client_disconnect(self._gone)
        self._stop = threading.Event()
        self._keep_alive = threading.Thread(target=self._repeat, name="console-drag", daemon=True)
        self._keep_alive.start()

    @property
    def port(self) -> int:
        """The port the page is served on."""
        return int(self.server.get_port())

    def _on_drag(self, event: viser.TransformControlsEvent) -> None:
        """A drag's start, move or end (viser's thread): the gizmo's position, and the deadman
        held from the start to the end."""
        with self._lock:
            if event.phase == "start":
                self._dragging = event.client_id if event.client_id is not None else -1
            elif event.phase == "end":
                self._dragging = None
            self._held = np.array(event.target.position, dtype=float)
            held, dragging = self._held.copy(), self._dragging is not None
        self.device.push(held, (dragging,), self.clock())

    def _gone(self, client: viser.ClientHandle) -> None:
        with self._lock:
            if self._dragging != client.client_id:
                return
            self._dragging = None
            held = self._held.copy()
        self.device.push(held, (False,), self.clock())

    def _repeat(self) -> None:
        while not self._stop.wait(_KEEP_ALIVE):
            with self._lock:
                dragging, held = self._dragging is not None, self._held.copy()
            if dragging:
                self.device.push(held, (True,), self.clock())

    def update(self, view: ConsoleView) -> None:
        """Show ``view`` (from any thread)."""
        with self.server.atomic():
            if view.robot is not None:
                self.robot.position = tuple(view.robot.tolist())
            tip = view.command + FORCE_SCALE * view.force
            self.force.points = np.array([[view.command, tip]], dtype=np.float32)
            if not self._drag_in_progress():
                self.handle.position = tuple(view.command.tolist())
            self.status.content = "\n\n".join(view.status)
        self.updates += 1

    def _drag_in_progress(self) -> bool:
        with self._lock:
            return self._dragging is not None

    def close(self) -> None:
        """Stop serving the page."""
        self._stop.set()
        self.server.stop()


def status_lines(
    *,
    time: float,
    delay: float,
    lateness_p99: float,
    missed: float,
    rate: float,
    enabled: bool,
    force: FloatArray,
) -> tuple[str, ...]:
    """The status panel's lines."""
    rate_text = "no drag yet" if math.isnan(rate) else f"{rate:.0f} Hz"
    return (
        f"**t** {time:.1f} s · **round trip** {1e3 * delay:.0f} ms",
        f"**loop** lateness p99 {1e3 * lateness_p99:.2f} ms, missed {100 * missed:.2f} %",
        f"**drag** {rate_text} · **deadman** {'held' if enabled else 'released: the robot holds'}",
        f"**force** {float(np.linalg.norm(force)):.2f} N",
    )
