"""``lagless console SCENARIO``: a person drives a scenario from the browser.

:func:`run_console` runs the scenario's two halves over its simulated link, at wall-clock
pace (1 ms ticks, as a live side runs), with a :class:`~lagless.console.person.PersonLoop`
in the simulated operator's place, fed by the page's gizmo
(:class:`~lagless.devices.BrowserDevice`), and the robot side behind the safety layer, as
in a live run: unless the person holds the gizmo, the robot holds. The page
(:class:`~lagless.console.page.ConsolePage`) is updated at 40 Hz from its own thread.

Simplification, for now: only ``direct`` has a console (the other scenarios' pages, the
live operator's ``--console``, recording and replay are still to come).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from lagless.clock import ticks_for
from lagless.console.page import ConsolePage, ConsoleView, status_lines
from lagless.console.registry import console_sites
from lagless.devices import BrowserDevice
from lagless.live.pacing import HAPTIC_SPIN_S, PacedLoop, lateness_summary

__all__ = ["ConsoleRun", "run_console"]

PAGE_RATE = 40.0  # [Hz] of the page's updates (at least 30 asked)
_LATENESS_WINDOW = 5000  # ticks the status panel's lateness is taken over


@dataclass
class ConsoleRun:
    """What a console run did.

    ticks: ticks run
    page_updates: updates the page got
    page_rate_hz: their rate over the run [Hz]
    drag_rate_hz: the drag's measured event rate (NaN: no drag) [Hz]
    missed_share: ticks started a whole tick late
    series: every tick's ``time`` [s], ``command`` [m] and ``enabled`` (the operator's),
        ``reported`` (the robot as last reported to the operator's side, NaN before the
        first report) [m], ``robot_position`` (the robot where it is) [m] and
        ``safety_state`` (:class:`~lagless.safety.SafetyState`), all relative to home
    """

    ticks: int
    page_updates: int
    page_rate_hz: float
    drag_rate_hz: float
    missed_share: float
    series: dict[str, np.ndarray]


def run_console(
    scenario: str,
    config: Any,
    *,
    port: int = 8080,
    seed: int = 0,
    stop: threading.Event | None = None,
    on_ready: Callable[[ConsolePage], None] | None = None,
) -> ConsoleRun:
    """Run ``scenario`` with a person at the page on ``port`` for the config's duration (or
    until ``stop``); see the module notes."""
    make = console_sites(scenario)
    stop = threading.Event() if stop is None else stop
    device = BrowserDevice()
    sites = make(config, device, time.monotonic, seed)
    paced = PacedLoop(HAPTIC_SPIN_S)
    sites.schedule(paced.scheduler)
    person, reach = sites.person, sites.reach
    title = f"lagless console: {scenario}"
    page = ConsolePage(port, device, time.monotonic, sites.wall_x, reach, title)
    n = ticks_for(config.duration)
    late: deque[float] = deque(maxlen=_LATENESS_WINDOW)  # the last ticks' lateness [s]
    done = threading.Event()

    def show() -> None:
        due = time.monotonic()
        while not done.wait(max(0.0, (due := due + 1.0 / PAGE_RATE) - time.monotonic())):
            late.extend(paced.meter.take())
            _, p99, _, missed = lateness_summary(list(late))
            force = sites.force()
            status = status_lines(
                time=paced.scheduler.time,
                delay=config.delay,
                lateness_p99=p99,
                missed=missed / max(1, len(late)),
                rate=device.rate_hz,
                enabled=person.last.enabled,
                force=force,
            )
            last = person.last
            now = paced.scheduler.time
            view = ConsoleView(last.position.copy(), sites.reported(), force, last.enabled, now, status)
            page.update(view)

    viewer = threading.Thread(target=show, name="console-page", daemon=True)
    try:
        if on_ready is not None:
            on_ready(page)
        viewer.start()
        started = time.perf_counter()
        timing = paced.run(n, started + 0.05, stop)
        elapsed = max(time.perf_counter() - started, 1e-9)
    finally:
        done.set()
        if viewer.is_alive():
            viewer.join(2.0)
        page.close()
    lateness = timing.lateness
    missed_share = lateness.missed / lateness.ticks if lateness is not None and lateness.ticks else 0.0
    rate = page.updates / elapsed
    return ConsoleRun(timing.ticks, page.updates, rate, device.rate_hz, missed_share, sites.series())
