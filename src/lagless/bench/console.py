"""``lagless bench --console``: how late the browser's drag reaches the robot's command, and
how often the console's page is updated.

A console of ``direct`` runs at wall-clock pace, its page served (no browser: a thread pushes
the gizmo's events into the page's device as the page's callbacks would, at a browser's
rate with its jitter, a drag along x at 5 cm/s back and forth with the deadman held). For
each event, its **input latency** is the time from the event to the first command sent
(the operator side's command of that tick, read on the same clock) that has reached the
event's position; events within 0.15 s of a turn of the drag are left out. Beside the
latency, the **velocity steps**: the p99 of the command velocity's change from one tick to
the next [m/s], which a smooth command keeps small. Both ways of bringing the events to the
1 kHz loop run side by side, at 20 Hz (as headless Chromium's drag arrived) and 60 Hz (a
display's rate): ``path`` (the device's smoothed path one interval late, the default) and
``hold`` (each event's position held until the next, the straightforward way).
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from lagless.console.app import run_console
from lagless.devices import BrowserParams

__all__ = ["ConsoleBenchRow", "console_bench", "print_console_bench"]

SPEED = 0.05  # [m/s] of the drag
SWING = 0.04  # [m]: the drag goes between ±SWING
JITTER = 0.25  # the events' interval jitter, a share of the interval (uniform ±)
_NEAR_TURN = 0.15  # [s]


@dataclass(frozen=True)
class ConsoleBenchRow:
    """One way at one event rate: the input latency's p50 and p99 [s], the events it is
    taken over, the velocity steps' p99 [m/s], the page's update rate [Hz] and the share of
    the loop's ticks that started a whole tick late."""

    smoothing: str
    rate_hz: float
    latency_p50_s: float
    latency_p99_s: float
    events: int
    velocity_step_p99: float
    page_rate_hz: float
    missed_share: float


def _drag(t: float) -> float:
    """The drag's x at ``t`` [s] after its start: a triangle wave of speed :data:`SPEED`."""
    period = 4 * SWING / SPEED
    phase = (t % period) / period
    return SWING * (4 * phase - 1 if phase < 0.5 else 3 - 4 * phase)


def _near_turn(t: float) -> bool:
    quarter = SWING / SPEED
    return abs(((t + quarter) % (2 * quarter)) - quarter) > quarter - _NEAR_TURN


def _one(smoothing: str, rate: float, seconds: float, seed: int, port: int) -> ConsoleBenchRow:
    rng = np.random.default_rng(seed)
    pushed: list[tuple[float, float]] = []  # (when, x)
    done = threading.Event()
    origin: list[float] = []  # the drag's start [s]

    def pusher(page: Any) -> None:
        def push() -> None:
            start = time.monotonic() + 0.3
            origin.append(start)
            due = start
            while not done.is_set():
                due += (1.0 + JITTER * rng.uniform(-1, 1)) / rate
                wait = due - time.monotonic()
                if wait > 0 and done.wait(wait):
                    return
                now = time.monotonic()
                x = _drag(now - start)
                page.device.push(np.array([x, 0.0, 0.0]), (True,), now)
                pushed.append((now, x))

        threading.Thread(target=push, name="bench-drag", daemon=True).start()

    settings = [f"duration={seconds}", "delay=0.2"]
    try:
        runs = run_console(
            "direct", settings, port=port, on_ready=pusher, browser=BrowserParams(smoothing=smoothing)
        )
    finally:
        done.set()
    run = runs[0]
    when, command = run.series["input_time"], run.series["command"][:, 0]
    start = origin[0] if origin else 0.0
    latencies = []
    for k in range(1, len(pushed)):
        t, x = pushed[k]
        going_up = x > pushed[k - 1][1]
        if _near_turn(t - start) or t > when[-1] - 0.5:
            continue
        after = np.nonzero(when >= t)[0]
        if not len(after):
            continue
        rest = command[after[0] :]
        reached = np.nonzero(rest >= x if going_up else rest <= x)[0]
        if len(reached):
            latencies.append(when[after[0] + reached[0]] - t)
    velocity = np.diff(command) / np.maximum(np.diff(when), 1e-6)
    steps = np.abs(np.diff(velocity))
    p50, p99 = np.percentile(latencies, [50, 99]) if latencies else (np.nan, np.nan)
    return ConsoleBenchRow(
        smoothing,
        rate,
        float(p50),
        float(p99),
        len(latencies),
        float(np.percentile(steps, 99)) if len(steps) else float("nan"),
        run.page_rate_hz,
        run.missed_share,
    )


def console_bench(seconds: float = 10.0, rates: tuple[float, ...] = (20.0, 60.0)) -> list[ConsoleBenchRow]:
    """Both ways at each event rate, ``seconds`` [s] each (module notes)."""
    return [
        _one(smoothing, rate, seconds, seed, _free_port())
        for seed, (rate, smoothing) in enumerate((r, s) for r in rates for s in ("path", "hold"))
    ]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
    return port


def print_console_bench(console: Console, rows: list[ConsoleBenchRow]) -> None:
    """The table of :func:`console_bench`."""
    table = Table(title="the console: from the browser's drag to the command sent (direct, no browser)")
    for column in ("events", "way", "latency p50", "latency p99", "velocity step p99", "page", "missed"):
        table.add_column(column, justify="left" if column in ("events", "way") else "right")
    for r in rows:
        table.add_row(
            f"{r.rate_hz:.0f} Hz ({r.events})",
            r.smoothing + (" (ours)" if r.smoothing == "path" else " (straightforward)"),
            f"{1e3 * r.latency_p50_s:.1f} ms",
            f"{1e3 * r.latency_p99_s:.1f} ms",
            f"{1e3 * r.velocity_step_p99:.2f} mm/s",
            f"{r.page_rate_hz:.1f} Hz",
            f"{100 * r.missed_share:.2f} %",
        )
    console.print(table)
