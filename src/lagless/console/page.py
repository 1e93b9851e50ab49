"""The operator console's page, served by viser (its client is bundled with it: the page
works offline, and this project writes no JavaScript of its own).

Every page shows, in the scenario's task frame [m] (:class:`~lagless.console.scene.ConsoleScene`):

* ``/operator/command``: the command, now (where the handle sends the robot);
* ``/operator/force``: the displayed force as an arrow from the command (1 cm per newton);
* the scenario's own objects: the local model and the robot site's state as last reported;
* a status panel: round trip, loss, packet rates each way, the loop's lateness, the drag's
  rate, the deadman, the force, and the scenario's own lines.

One tab drives: the first to connect. Only it has the handle (``/operator/handle``, a
gizmo: dragging it is holding the deadman; letting go releases it, and the robot holds) and
the controls (start/pause, reset, and the scenario's main knobs, the round trip and the
mode, which take effect at the next reset). Every other tab is a read-only observer, with a
button to take the controls once the driving tab has gone (a reload of the driving tab,
with no other tab waiting, drives again).

:meth:`ConsolePage.update` moves everything, from the console loop's snapshot, at 30 Hz or
more (40 Hz, :data:`~lagless.console.app.PAGE_RATE`).
"""

from __future__ import annotations

import contextlib
import io
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt
import viser

from lagless.console.scene import ConsoleScene
from lagless.devices import BrowserDevice

__all__ = ["ConsolePage", "ConsoleView", "Knob", "PageControls"]

FloatArray = npt.NDArray[np.float64]

FORCE_SCALE = 0.01  # [m/N] of the force arrow
_KEEP_ALIVE = 0.05  # [s] between the repeats of a still drag's position (see ConsolePage)


@dataclass(frozen=True)
class ConsoleView:
    """What the page shows at one instant, besides the scenario's own objects.

    command: the operator's command, in device coordinates [m]
    force: the force displayed to the operator, in device coordinates [N]
    enabled: the deadman is held
    time: the run's time [s]
    status: the status panel's lines
    """

    command: FloatArray
    force: FloatArray
    enabled: bool
    time: float
    status: tuple[str, ...]


@dataclass(frozen=True)
class Knob:
    """One of the scenario's main parameters on the controls.

    name: its parameter name (as ``--set`` takes it); label: the text beside it
    value: its value now; low, high: its range (numbers); choices: its choices (text)
    """

    name: str
    label: str
    value: float | str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()


class PageControls(Protocol):
    """What the controls do (the console's session)."""

    def toggle(self) -> None:
        """Start, pause or resume the run."""
        ...

    def reset(self, values: dict[str, str]) -> None:
        """End the run and make a new one with the knobs at ``values`` (name → text)."""
        ...


class _Seat:
    """The driving tab's own objects: its handle, its controls."""

    def __init__(self, client: viser.ClientHandle) -> None:
        self.client = client
        self.handle: viser.TransformControlsHandle | None = None
        self.start: viser.GuiButtonHandle | None = None
        self.knobs: dict[str, viser.GuiNumberHandle[float] | viser.GuiDropdownHandle[str]] = {}


class ConsolePage:
    """The page (module notes).

    port: where viser serves it, on 127.0.0.1
    device: the browser device the handle feeds (None: the person uses another device, and
        the page has no handle to drag; the command shows where that device puts it)
    clock: the clock the device's events are stamped with [s]
    reach: the device's limits, half-extents around its origin [m]
    knobs: the scenario's main parameters, for the controls
    controls: what the controls do (None: no controls, as on a live operator's side, whose
        run the robot side agreed to and no page may pause)
    title: the page's title

    viser's callbacks run on its own threads. While the person holds the handle still, the
    browser sends nothing, so the page repeats the held position every 50 ms for as long as
    the drag lasts and the tab is connected; a tab that goes away ends the drag. So the
    100 ms rule of :class:`~lagless.devices.BrowserDevice` catches a lost browser, not a
    still hand.
    """

    def __init__(
        self,
        port: int,
        device: BrowserDevice | None,
        clock: Callable[[], float],
        reach: tuple[float, float, float],
        knobs: Sequence[Knob],
        controls: PageControls | None,
        title: str = "lagless console",
    ) -> None:
        self.device, self.clock, self.reach = device, clock, reach
        self.knobs, self.controls = tuple(knobs), controls
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its own banner; we print the URL
            self.server = viser.ViserServer(host="127.0.0.1", port=port, label=title, verbose=False)
        self._lock = threading.RLock()
        self._seat: _Seat | None = None  # the driving tab
        self._observers: dict[int, viser.ClientHandle] = {}
        self._dragging = False
        self._held = np.zeros(3)  # the device position the handle was last put at [m]
        self._running = False
        self.scenario: ConsoleScene = ConsoleScene()
        self.updates = 0  # update() calls that reached the page
        self.time = 0.0  # the run's time at the last update [s]
        self.time_at = float("nan")  # the clock's instant of that update [s]
        scene = self.server.scene
        self.grid: viser.GridHandle | None = None
        self.command = scene.add_icosphere("/operator/command", radius=0.006, color=(0, 70, 200))
        self.force = scene.add_arrows(
            "/operator/force",
            points=np.zeros((1, 2, 3), np.float32),
            colors=(220, 30, 30),
            shaft_radius=0.0015,
            head_radius=0.004,
            head_length=0.008,
        )
        self.status = self.server.gui.add_markdown("waiting for the run")
        self.server.on_client_connect(self._came)
        self.server.on_client_disconnect(self._gone)
        self._stop = threading.Event()
        self._keep_alive = threading.Thread(target=self._repeat, name="console-drag", daemon=True)
        self._keep_alive.start()

    @property
    def port(self) -> int:
        """The port the page is served on."""
        return int(self.server.get_port())

    @property
    def held(self) -> FloatArray:
        """The device position the handle was last put at [m]."""
        with self._lock:
            return self._held.copy()

    @property
    def driver(self) -> int | None:
        """The client id of the driving tab (None: none)."""
        with self._lock:
            return None if self._seat is None else self._seat.client.client_id

    # --- the scenario's scene -------------------------------------------------------------

    def show(self, scenario: ConsoleScene) -> None:
        """Show ``scenario``'s objects in place of the last run's."""
        with self._lock:
            self.scenario.remove()
            self.scenario = scenario
            if self.grid is not None:
                self.grid.remove()
            x, y, side = scenario.grid
            self.grid = self.server.scene.add_grid(
                "/scene/grid",
                width=side,
                height=side,
                cell_size=side / 30,
                section_size=side / 6,
                position=(x, y, 0.0),
            )
            scenario.add(self.server.scene)
            camera = self.server.initial_camera
            camera.position, camera.look_at = scenario.camera
            camera.up = (0.0, 0.0, 1.0)
            camera.near = 0.005
            if self._seat is not None:
                self._give_handle(self._seat)

    # --- tabs: the driver and the observers ------------------------------------------------

    def _came(self, client: viser.ClientHandle) -> None:
        with self._lock:
            if self._seat is None:
                self._seat_at(client)
            else:
                self._observe(client)

    def _seat_at(self, client: viser.ClientHandle) -> None:
        seat = self._seat = _Seat(client)
        gui = client.gui
        if self.controls is None:
            self._give_handle(seat)
            return
        controls = self.controls
        with gui.add_folder("Run"):
            seat.start = gui.add_button("Pause" if self._running else "Start")
            seat.start.on_click(lambda event: controls.toggle())
            reset = gui.add_button("Reset")
            reset.on_click(lambda event: self._reset(seat))
            for knob in self.knobs:
                if knob.choices:
                    seat.knobs[knob.name] = gui.add_dropdown(
                        knob.label, knob.choices, initial_value=str(knob.value)
                    )
                else:
                    seat.knobs[knob.name] = gui.add_number(
                        knob.label, float(knob.value), min=knob.low, max=knob.high, step=0.05
                    )
        self._give_handle(seat)

    def _give_handle(self, seat: _Seat) -> None:
        if seat.handle is not None:
            seat.handle.remove()
            seat.handle = None
        if self.device is None:
            return
        corners = [self.scenario.to_task(np.array(r) * s) for r, s in ((self.reach, -1.0), (self.reach, 1.0))]
        low, high = np.minimum(*corners), np.maximum(*corners)
        seat.handle = seat.client.scene.add_transform_controls(
            "/operator/handle",
            scale=self.scenario.handle_scale,
            disable_rotations=True,
            active_axes=self.scenario.axes,
            translation_limits=tuple(zip(low.tolist(), high.tolist(), strict=True)),  # type: ignore[arg-type]
            position=tuple(self.scenario.to_task(self._held).tolist()),
        )
        seat.handle.on_update(self._on_drag)

    def _observe(self, client: viser.ClientHandle) -> None:
        self._observers[client.client_id] = client
        note = client.gui.add_markdown("**Observing**: another tab drives; this one only shows.")
        take = client.gui.add_button("Take the controls")

        def taken(event: viser.GuiEvent[viser.GuiButtonHandle]) -> None:
            with self._lock:
                if self._seat is not None:
                    note.content = "**Observing**: another tab still drives."
                    return
                self._observers.pop(client.client_id, None)
                note.remove()
                take.remove()
                self._seat_at(client)

        take.on_click(taken)

    def _gone(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._observers.pop(client.client_id, None)
            if self._seat is None or self._seat.client.client_id != client.client_id:
                return
            self._seat = None
            was_dragging, self._dragging = self._dragging, False
            held = self._held.copy()
        if was_dragging and self.device is not None:
            self.device.push(held, (False,), self.clock())

    def _reset(self, seat: _Seat) -> None:
        values = {name: str(handle.value) for name, handle in seat.knobs.items()}
        if self.controls is not None:
            self.controls.reset(values)

    def set_running(self, running: bool) -> None:
        """Label the start button for a run that is ``running`` (or paused, or not begun)."""
        with self._lock:
            self._running = running
            if self._seat is not None and self._seat.start is not None:
                self._seat.start.label = "Pause" if running else "Start"

    # --- the drag --------------------------------------------------------------------------

    def _on_drag(self, event: viser.TransformControlsEvent) -> None:
        """A drag's start, move or end (viser's thread): the handle's position, and the
        deadman held from the start to the end. Only the driving tab has a handle."""
        with self._lock:
            if event.phase == "start":
                self._dragging = True
            elif event.phase == "end":
                self._dragging = False
            task = np.array(event.target.position, dtype=float)
            self._held = self.scenario.to_device(task)
            held, dragging = self._held.copy(), self._dragging
        if self.device is not None:
            self.device.push(held, (dragging,), self.clock())

    def _repeat(self) -> None:
        while not self._stop.wait(_KEEP_ALIVE):
            with self._lock:
                dragging, held = self._dragging, self._held.copy()
            if dragging and self.device is not None:
                self.device.push(held, (True,), self.clock())

    # --- updates ---------------------------------------------------------------------------

    def update(self, view: ConsoleView) -> None:
        """Show ``view`` and the scenario's objects as they are now (the page's thread)."""
        with self._lock:
            scenario = self.scenario
            command = scenario.to_task(view.command)
            tip = scenario.to_task(view.command + FORCE_SCALE * view.force)
            seat, dragging = self._seat, self._dragging
        with self.server.atomic():
            self.command.position = tuple(command.tolist())
            self.force.points = np.array([[command, tip]], dtype=np.float32)
            if seat is not None and seat.handle is not None and not dragging:
                seat.handle.position = tuple(command.tolist())
            scenario.update(view.time)
            self.status.content = "\n\n".join((*view.status, *scenario.status()))
        self.time, self.time_at = view.time, self.clock()
        self.updates += 1

    def close(self) -> None:
        """Stop serving the page."""
        self._stop.set()
        with contextlib.redirect_stdout(io.StringIO()):  # and "server stopped" (stop() joins its thread)
            self.server.stop()
