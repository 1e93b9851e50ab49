"""``lagless console SCENARIO``: a person drives a scenario from the browser.

:func:`run_console` runs the scenario's halves (:class:`~lagless.console.rig.ConsoleRig`) at
wall-clock pace, 1 ms ticks as a live side runs them, with the person's browser device in
the simulated operator's place and the robot side behind the safety layer: unless the
person holds the handle, the robot holds. The page (:class:`~lagless.console.page.ConsolePage`)
is updated at 40 Hz from its own thread.

A session is a sequence of runs. The page's controls start, pause and resume the run (a
pause stops both sites' time; the page keeps showing), and reset it: the run ends, is
saved, and a new one is made with the knobs' values (the round trip, the mode), ready to
start. A run also ends at its duration, or where the scenario says it is over (a caught
pod). Each run is saved in a folder of its own (``run-1``, ``run-2``, ...): the usual
``metrics.json``, ``run.mcap`` and figures, the person's input stream (``input.npz``) and
``console.json`` (the scenario, seed and settings, the ticks run, the page's rates), from
which ``lagless replay`` repeats the run bit for bit (:mod:`lagless.console.replay`).
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from lagless.clock import TICK, Lateness, RunTiming, ticks_for
from lagless.config import apply_overrides
from lagless.console.page import ConsolePage, ConsoleView, Knob
from lagless.console.registry import SceneFactory, console_scene
from lagless.console.rig import ConsoleRig
from lagless.console.scene import ConsoleSite
from lagless.devices import BrowserDevice, BrowserParams, InputDevice
from lagless.devices.registry import open_device
from lagless.errors import ConfigError
from lagless.link import ChannelStats
from lagless.live.pacing import HAPTIC_SPIN_S, PacedLoop, lateness_summary
from lagless.results import RunResult, jsonable
from lagless.scenarios import get_scenario

__all__ = ["CONSOLE_FILE", "PAGE_RATE", "ConsoleRun", "Shown", "knobs", "run_console", "save_run"]

PAGE_RATE = 40.0  # [Hz] of the page's updates (at least 30 asked)
CONSOLE_FILE = "console.json"
"""What a saved console run says of itself (for ``lagless replay``)."""
KNOBS = ("delay", "mode")
"""The parameters the page's controls offer, where a scenario has them."""
_LATENESS_WINDOW = 5000  # ticks the status panel's lateness is taken over


@dataclass
class ConsoleRun:
    """One run of a console session.

    ticks: ticks run
    ended: why it ended: "duration", "over" (the scenario said so), "reset" or "stopped"
    page_updates: updates the page got during the run
    page_rate_hz: their rate over the run's wall time, pauses included [Hz]
    drag_rate_hz: the drag's measured event rate at the end (NaN: no drag) [Hz]
    missed_share: ticks started a whole tick late, of those run
    result: the run's result (metrics, series, figures)
    series: :meth:`~lagless.console.rig.ConsoleRig.console_series`, and the robot side's
        ``safety_state``
    folder: where it was saved (None: not saved)
    """

    ticks: int
    ended: str
    page_updates: int
    page_rate_hz: float
    drag_rate_hz: float
    missed_share: float
    result: RunResult
    series: dict[str, np.ndarray]
    folder: Path | None


def knobs(config: Any) -> list[Knob]:
    """The controls' knobs for ``config``: those of :data:`KNOBS` it has, with their ranges."""
    found = []
    for f in fields(config):
        if f.name in KNOBS and "unit" in f.metadata:
            meta = f.metadata
            unit = f" [{meta['unit']}]" if meta["unit"] not in ("", "-") else ""
            label = "round trip" if f.name == "delay" else f.name
            value = getattr(config, f.name)
            found.append(Knob(f.name, label + unit, value, meta["low"], meta["high"], tuple(meta["choices"])))
    return found


class _Session:
    """The runs of one console, and what the page's controls do to them."""

    def __init__(self, scenario: str, overrides: Sequence[str], seed: int, stop: threading.Event) -> None:
        self.scenario, self.overrides, self.seed, self.stop = scenario, list(overrides), seed, stop
        self.config = apply_overrides(get_scenario(scenario).default_config(), self.overrides)
        self.running = threading.Event()  # set: the run ticks
        self.wake = threading.Event()  # set by a control, for a wait to look again
        self.halt = threading.Event()  # set: the current stretch of ticks ends
        self.reset_to: dict[str, str] | None = None
        self.lock = threading.Lock()

    def toggle(self) -> None:
        if self.running.is_set():
            self.running.clear()
            self.halt.set()
        else:
            self.running.set()
        self.wake.set()

    def reset(self, values: dict[str, str]) -> None:
        with self.lock:
            self.reset_to = values
        self.running.clear()
        self.halt.set()
        self.wake.set()

    def take_reset(self) -> dict[str, str] | None:
        with self.lock:
            values, self.reset_to = self.reset_to, None
        return values

    def wait(self) -> None:
        """Until a control is used or the session is stopped."""
        while not self.stop.is_set() and not self.wake.wait(0.1):
            pass
        self.wake.clear()

    def apply(self, values: dict[str, str]) -> str:
        """Take the knobs' ``values`` for the next run; returns what became of them, in words
        (a value the config refuses leaves the settings as they were)."""
        before = list(self.overrides)
        try:
            for name, text in values.items():
                value = getattr(self.config, name)
                if (float(text) != value) if isinstance(value, float) else (text != str(value)):
                    self.overrides.append(f"{name}={text}")
            self.config = apply_overrides(get_scenario(self.scenario).default_config(), self.overrides)
        except (ConfigError, ValueError) as e:
            self.overrides = before
            return f"not applied: {e}"
        return "press Start to begin"


class Shown:
    """The page's thread: updates the page from the site now running (:attr:`rig`, its loop
    :attr:`paced`), :data:`PAGE_RATE` times a second; the loop's lateness from its meter
    unless ``lateness`` is false."""

    def __init__(self, page: ConsolePage, device: InputDevice, *, lateness: bool = True) -> None:
        self.page, self.device, self.lateness = page, device, lateness
        self.rig: ConsoleSite | None = None
        self.paced: PacedLoop | None = None
        self.note = "press Start to begin"
        self.late: deque[float] = deque(maxlen=_LATENESS_WINDOW)
        self.done = threading.Event()
        self.errors = 0  # page updates that failed
        self.thread = threading.Thread(target=self._loop, name="console-page", daemon=True)

    def _loop(self) -> None:
        due = time.monotonic()
        while not self.done.wait(max(0.0, (due := due + 1.0 / PAGE_RATE) - time.monotonic())):
            rig, paced = self.rig, self.paced
            if rig is None or paced is None:
                continue
            try:
                self._show(rig, paced)
            except Exception as e:  # a display's failure must not end the display
                self.errors += 1
                self.note = f"the page's update failed ({type(e).__name__}: {e}); the run goes on"

    def _show(self, rig: ConsoleSite, paced: PacedLoop) -> None:
        if self.lateness:  # else another reader (a live side's status line) takes them
            self.late.extend(paced.meter.take())
        last = rig.person.last
        force = rig.force()
        now = paced.scheduler.time
        rate = self.device.rate_hz if isinstance(self.device, BrowserDevice) else math.nan
        lines = status_lines(rig, now, self.late, rate, last.enabled, force, self.device.name)
        self.page.update(ConsoleView(last.position.copy(), force, last.enabled, now, (self.note, *lines)))


def status_lines(
    rig: ConsoleSite,
    now: float,
    late: deque[float],
    drag_rate: float,
    enabled: bool,
    force: np.ndarray,
    device: str = "browser",
) -> tuple[str, ...]:
    """The status panel's lines (``now``: the run's time [s]; ``late``: the last ticks'
    lateness [s]; ``drag_rate``: the drag's event rate [Hz], NaN for none; ``device``: the
    person's device's name)."""
    _, p99, _, missed = lateness_summary(list(late))
    forward, backward = rig.link_stats()
    back = _recent_delay(backward)
    out = _recent_delay(forward)
    trip = back + (back if math.isnan(out) else out)  # a live side knows only the way back
    sent = forward.sent_packets + backward.sent_packets
    lost = _lost(forward) + _lost(backward)
    seconds = max(now, 1e-3)
    trip_text = "no packets yet" if math.isnan(trip) else f"{1e3 * trip:.0f} ms"
    rate_text = "no drag yet" if math.isnan(drag_rate) else f"{drag_rate:.0f} Hz"
    rate_text = rate_text if device == "browser" else device
    return (
        f"**t** {now:.1f} s · **round trip** {trip_text} · **loss** {100 * lost / max(sent, 1):.1f} %",
        f"**packets** to the robot {forward.sent_packets / seconds:.0f}/s, "
        f"back {backward.sent_packets / seconds:.0f}/s",
        f"**loop** lateness p99 {1e3 * p99:.2f} ms, missed {100 * missed / max(1, len(late)):.2f} %",
        f"**drag** {rate_text} · **deadman** {'held' if enabled else 'released: the robot holds'}",
        f"**force** {float(np.linalg.norm(force)):.2f} N",
    )


def _recent_delay(stats: ChannelStats) -> float:
    recent = stats.latencies[-50:]
    return float(np.mean(recent)) if len(recent) else math.nan


def _lost(stats: ChannelStats) -> int:
    return stats.lost_random + stats.lost_burst + stats.lost_outage + stats.dropped_queue


def _joined(stretches: list[RunTiming], ticks: int) -> RunTiming:
    """One run's timing from its stretches between pauses (lateness: the worst stretch's
    percentiles, the missed ticks summed)."""
    late = [s.lateness for s in stretches if s.lateness is not None]
    lateness = Lateness(
        max((s.p50_s for s in late), default=0.0),
        max((s.p99_s for s in late), default=0.0),
        max((s.max_s for s in late), default=0.0),
        sum(s.missed for s in late),
        sum(s.ticks for s in late),
    )
    wall = sum(s.wall_time_s for s in stretches)
    return RunTiming(ticks, ticks * TICK, wall, lateness, {})


def run_console(
    scenario: str,
    overrides: Sequence[str] = (),
    *,
    port: int = 8080,
    seed: int = 0,
    stop: threading.Event | None = None,
    on_ready: Callable[[ConsolePage], None] | None = None,
    out: Path | None = None,
    runs: int | None = 1,
    autostart: bool = True,
    device: str = "browser",
    browser: BrowserParams | None = None,
) -> list[ConsoleRun]:
    """Serve a console of ``scenario`` (its config: the defaults with ``overrides``, as
    ``--set`` takes them) on ``port`` and run it (module notes) until ``runs`` runs ended
    (None: until ``stop``).

    out: save each run in ``out/run-K`` (None: save nothing)
    autostart: the first run starts at once (else at the page's Start)
    device: the person's device (:data:`~lagless.devices.registry.DEVICES`; "browser": the
        page's gizmo)
    browser: the browser device's parameters
    """
    stop = threading.Event() if stop is None else stop
    session = _Session(scenario, overrides, seed, stop)
    make_scene = console_scene(scenario)
    person = BrowserDevice(browser) if device == "browser" else open_device(device)
    try:
        return _serve(scenario, session, make_scene, person, port, on_ready, out, runs, autostart)
    finally:
        person.close()


def _serve(
    scenario: str,
    session: _Session,
    make_scene: SceneFactory,
    device: InputDevice,
    port: int,
    on_ready: Callable[[ConsolePage], None] | None,
    out: Path | None,
    runs: int | None,
    autostart: bool,
) -> list[ConsoleRun]:
    seed, stop = session.seed, session.stop
    rig = ConsoleRig(scenario, session.config, device, time.monotonic, seed)
    title = f"lagless console: {scenario}"
    dragged = device if isinstance(device, BrowserDevice) else None
    page = ConsolePage(port, dragged, time.monotonic, rig.reach, knobs(session.config), session, title)
    shown = Shown(page, device)
    done: list[ConsoleRun] = []
    if autostart:
        session.running.set()
    try:
        page.show(make_scene(rig))
        if on_ready is not None:
            on_ready(page)
        shown.thread.start()
        while True:
            run = _run_once(rig, session, page, shown)
            if run is not None:  # (None: it ended before it began, nothing to keep)
                done.append(run)
                if out is not None:
                    run.folder = _save(run, rig, session, out / f"run-{len(done)}")
            if stop.is_set() or (runs is not None and len(done) >= runs):
                break
            values = session.take_reset()
            while values is None and not stop.is_set():  # over: wait for a reset
                shown.note = f"run over ({done[-1].ended}): press Reset for a new one"
                session.wait()
                values = session.take_reset()
            if values is None:
                break
            shown.note = session.apply(values)
            rig = ConsoleRig(scenario, session.config, device, time.monotonic, seed)
            page.show(make_scene(rig))
    finally:
        shown.done.set()
        if shown.thread.is_alive():
            shown.thread.join(2.0)
        page.close()
    return done


def _run_once(rig: ConsoleRig, session: _Session, page: ConsolePage, shown: Shown) -> ConsoleRun | None:
    """One run, to its end; the rig closed at the end. None: it was stopped before its first
    tick."""
    paced = PacedLoop(HAPTIC_SPIN_S)
    rig.schedule(paced.scheduler)
    shown.rig, shown.paced = rig, paced
    n = ticks_for(rig.duration)
    stretches: list[RunTiming] = []
    ended = "duration"
    updates0, wall0 = page.updates, time.perf_counter()
    scheduler = paced.scheduler

    def poll(done: int) -> None:
        nonlocal ended
        if session.stop.is_set():
            session.halt.set()
        elif rig.over(scheduler.time):
            ended = "over"
            session.halt.set()

    try:
        while scheduler.tick < n and ended == "duration":
            if session.stop.is_set():
                ended = "stopped"
                break
            if session.reset_to is not None:
                ended = "reset"
                break
            if not session.running.is_set():
                page.set_running(False)
                if scheduler.tick:
                    shown.note = "paused: press Start"
                session.wait()
                continue
            page.set_running(True)
            shown.note = "running"
            session.halt.clear()
            paced.meter.origin = None  # a stretch's own tick 0
            stretches.append(paced.run(n - scheduler.tick, time.perf_counter() + 0.01, session.halt, poll))
    finally:
        rig.close()
        page.set_running(False)
    if session.stop.is_set() and ended == "duration" and scheduler.tick < n:
        ended = "stopped"
    if scheduler.tick == 0:
        return None
    timing = _joined(stretches, scheduler.tick)
    elapsed = max(time.perf_counter() - wall0, 1e-9)
    late = timing.lateness
    missed = late.missed / late.ticks if late is not None and late.ticks else 0.0
    result = rig.result(timing)
    series = {**rig.console_series(), "safety_state": result.series["safety_state"]}
    updates = page.updates - updates0
    drag = shown.device.rate_hz if isinstance(shown.device, BrowserDevice) else math.nan
    return ConsoleRun(scheduler.tick, ended, updates, updates / elapsed, drag, missed, result, series, None)


def save_run(
    folder: Path, rig: ConsoleRig, result: RunResult, settings: Sequence[str], ticks: int, **about: Any
) -> Path:
    """Write a console run into ``folder``: its ``result`` (``metrics.json``, ``run.mcap``,
    figures), the rig's input stream and :data:`CONSOLE_FILE` (the scenario, the seed, the
    ``settings`` as ``--set`` takes them, the ``ticks`` run, and ``about``'s entries)."""
    result.save(folder)
    rig.inputs.save(folder)
    told = {"scenario": rig.scenario, "seed": rig.seed, "set": list(settings), "ticks": ticks, **about}
    (folder / CONSOLE_FILE).write_text(json.dumps(jsonable(told), indent=2) + "\n")
    return folder


def _save(run: ConsoleRun, rig: ConsoleRig, session: _Session, folder: Path) -> Path:
    return save_run(
        folder,
        rig,
        run.result,
        session.overrides,
        run.ticks,
        ended=run.ended,
        page_rate_hz=run.page_rate_hz,
        drag_rate_hz=run.drag_rate_hz,
        missed_share=run.missed_share,
    )
