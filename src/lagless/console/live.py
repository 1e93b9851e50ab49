"""A person at a live operator's side: ``lagless serve local SCENARIO --console``.

:class:`LiveConsole` seats a person, with the page's gizmo, in the place of the simulated
operator of the live side's half (:class:`~lagless.live.local_process.LocalLoop`, built over
a :class:`~lagless.console.report_tap.ReportTap`), and serves the same page as
``lagless console``, showing what this side has: the local model, the robot's reports as
they arrive over the network, the force. The page has no controls: the run is the one the
two sides agreed to in the handshake, and the robot side's safety layer holds the robot
while the deadman is released. The person's input stream goes to ``input.npz`` in the
side's ``--out`` folder. The status panel's round trip is twice the measured way back (this
side measures only what reaches it); the loop's lateness is in the side's status lines.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lagless.console.app import Shown
from lagless.console.input_log import InputLog
from lagless.console.page import ConsolePage
from lagless.console.person import seat_person
from lagless.console.registry import console_scene
from lagless.devices import BrowserDevice
from lagless.link import ChannelStats
from lagless.live.local_process import LocalLoop
from lagless.live.pacing import PacedLoop

__all__ = ["LiveConsole"]


class LiveConsole:
    """The page and the person of a live operator's side (module notes).

    scenario, config: the live run's; loop: the side's local loop (built with ``tap``)
    port: the page's port on 127.0.0.1
    """

    def __init__(self, scenario: str, config: Any, loop: LocalLoop, port: int) -> None:
        if loop.reports is None:
            raise ValueError("a live console needs the local loop built with tap=True")
        self.config, self.loop, self.local, self.reports = config, loop, loop.half, loop.reports
        self.device = BrowserDevice()
        self.inputs = InputLog()
        self.person = seat_person(self.local, self.device, time.monotonic, self.inputs)
        reach = self.person.mapping.params.limits
        title = f"lagless serve local {scenario}"
        self.page = ConsolePage(port, self.device, time.monotonic, reach, (), None, title)
        self.page.show(console_scene(scenario)(self))
        self.shown = Shown(self.page, self.device, lateness=False)

    def force(self) -> np.ndarray:
        """The force displayed to the person now [N]."""
        return np.asarray(self.local.local.motor_force, dtype=float).copy()

    def link_stats(self) -> tuple[ChannelStats, ChannelStats]:
        """(forward, backward) as this side sees them."""
        return self.loop.link_stats()

    def start(self, paced: PacedLoop, log: Callable[[str], None]) -> None:
        """Update the page from ``paced``'s scheduler from now on."""
        self.shown.rig, self.shown.paced = self, paced
        self.shown.note = "live: hold the handle to drive; let go and the robot holds"
        self.shown.thread.start()
        log(f"lagless serve local: the console is at http://127.0.0.1:{self.page.port}")

    def close(self, out: Path | None) -> None:
        """Stop the page; write the input stream into ``out`` (None: nowhere)."""
        self.shown.done.set()
        if self.shown.thread.is_alive():
            self.shown.thread.join(2.0)
        self.page.close()
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            self.inputs.save(out)
