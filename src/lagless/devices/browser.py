"""A gizmo dragged on a web page as the input device.

The page sends the gizmo's position whenever the browser has a new one: irregularly, at the
browser's own rate (tens of hertz), with gaps. :meth:`BrowserDevice.push` takes each event
(from the page's thread); :meth:`BrowserDevice.read` gives the 1 kHz loop a smooth handle
position. With Δ the median of the last 32 intervals between events (held within [2 ms,
100 ms]; its inverse is the measured rate, :attr:`BrowserDevice.rate_hz`), the path is
rendered one interval late, interpolated linearly between the two events around that
instant,

    x_path(t) = lerp(p_k, p_k+1, (t − Δ − t_k) / (t_k+1 − t_k)),

carried on along the last segment for half its length at most when the next event is
late (a jittered event then costs no stall), then held; a critically damped second-order follower
of that path,

    x'' = ω² (x_path − x) − 2 ω x',    ω = 4 / Δ,

solved exactly over each loop step (stable at any step), rounds its corners: a steady drag
comes out at its own steady speed, about 1.5 Δ behind, and the velocity never jumps.

Input older than ``stale_after`` (100 ms) is not trusted: the reading is then not fresh and
its buttons are released, so the deadman lets go and the robot holds. An event that is not
three finite coordinates is refused and counted (:attr:`BrowserDevice.rejected`).
"""

from __future__ import annotations

import itertools
import math
import threading
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lagless.devices.base import DeviceSample
from lagless.errors import ConfigError

__all__ = ["BrowserDevice", "BrowserParams"]

FloatArray = npt.NDArray[np.float64]

_INTERVALS = 32  # event intervals the rate is measured over
_MIN_INTERVAL = 0.002  # [s]
_MAX_INTERVAL = 0.1  # [s]
_MAX_STEP = 0.05  # [s]: a longer gap between reads is taken as this long
_EXTRAPOLATE = 1.5  # the furthest along the last segment the path is carried, in its lengths
_KEPT_EVENTS = 6  # the latest events the path is drawn through


@dataclass(frozen=True)
class BrowserParams:
    """stale_after: input older than this is not trusted [s]; buttons: how many the page
    has (button 0 is the deadman); smoothing: ``"path"`` (the module notes' smoothed path,
    the default) or ``"hold"`` (each event's position held until the next, its velocity the
    last two events' difference: the straightforward way, kept as the baseline of
    ``lagless bench --console``)."""

    stale_after: float = 0.1
    buttons: int = 2
    smoothing: str = "path"

    def __post_init__(self) -> None:
        if self.smoothing not in ("path", "hold"):
            raise ConfigError(f"smoothing must be path or hold, got {self.smoothing!r}")
        if not (math.isfinite(self.stale_after) and self.stale_after > 0):
            raise ConfigError(f"stale_after must be a finite number of seconds > 0, got {self.stale_after!r}")
        if not (isinstance(self.buttons, int) and self.buttons >= 1):
            raise ConfigError(f"buttons must be a whole number >= 1, got {self.buttons!r}")


def _path(events: list[tuple[float, FloatArray]], t: float, last: FloatArray) -> FloatArray:
    """The events' path at ``t`` [s]: linear between the two events around it; before the
    first, the first; after the last, on along the last segment for half its length at most."""
    if len(events) < 2 or t <= events[0][0]:
        return events[0][1] if events else last
    for (t0, p0), (t1, p1) in itertools.pairwise(events):
        if t <= t1:
            return p0 + (t - t0) / (t1 - t0) * (p1 - p0)
    (t0, p0), (t1, p1) = events[-2], events[-1]
    return p0 + min((t - t0) / (t1 - t0), _EXTRAPOLATE) * (p1 - p0)


class BrowserDevice:
    """The page's gizmo (module notes); times are the caller's one clock [s]."""

    name = "browser"
    has_motors = False

    def __init__(self, params: BrowserParams | None = None) -> None:
        self.params = params or BrowserParams()
        self._lock = threading.Lock()
        self._event = np.zeros(3)
        self._recent: deque[tuple[float, FloatArray]] = deque(maxlen=_KEPT_EVENTS)  # (time, position)
        self._buttons: tuple[bool, ...] = (False,) * self.params.buttons
        self._arrived = -math.inf
        self._intervals: deque[float] = deque(maxlen=_INTERVALS)
        self._median = math.nan  # of the intervals [s], kept at each event
        self._position: FloatArray | None = None
        self._velocity = np.zeros(3)
        self._last_read = -math.inf
        self.events = 0  # events taken
        self.rejected = 0  # events refused

    def push(self, position: npt.ArrayLike, buttons: tuple[bool, ...], now: float) -> bool:
        """Take the page's event at ``now`` [s]: the gizmo's position [m] and the buttons held;
        False (and counted) if it is refused."""
        try:
            p = np.array(position, dtype=float)
        except (TypeError, ValueError):
            p = np.full(1, math.nan)
        if p.shape != (3,) or not np.isfinite(p).all() or not math.isfinite(now):
            with self._lock:
                self.rejected += 1
            return False
        n = self.params.buttons
        held = tuple(bool(b) for b in buttons[:n]) + (False,) * max(0, n - len(buttons))
        with self._lock:
            if self.events and now > self._arrived:
                self._intervals.append(now - self._arrived)
                self._median = float(np.median(self._intervals))
            if not self._recent or now > self._recent[-1][0]:
                self._recent.append((now, p))
            self._event, self._buttons, self._arrived = p, held, now
            self.events += 1
        return True

    @property
    def rate_hz(self) -> float:
        """The measured event rate [Hz] (NaN before two events)."""
        with self._lock:
            return 1.0 / self._median

    def _interval(self) -> float:
        raw = _MAX_INTERVAL if math.isnan(self._median) else self._median
        return min(max(raw, _MIN_INTERVAL), _MAX_INTERVAL)

    def read(self, now: float) -> DeviceSample:
        """The smoothed handle at ``now`` [s] (module notes)."""
        with self._lock:
            last, buttons, arrived = self._event.copy(), self._buttons, self._arrived
            recent = list(self._recent)
            interval = self._interval()
            seen = self.events > 0
        if self.params.smoothing == "hold":
            return self._held(now, recent, buttons, arrived, seen)
        target = _path(recent, now - interval, last)  # the path one interval late
        if self._position is None:
            if not seen:
                return DeviceSample(np.zeros(3), np.zeros(3), (False,) * self.params.buttons, False)
            self._position, self._last_read = target.copy(), now
        dt = min(max(now - self._last_read, 0.0), _MAX_STEP)
        self._last_read = max(self._last_read, now)
        omega = 4.0 / interval
        error = self._position - target
        c = self._velocity + omega * error
        decay = math.exp(-omega * dt)
        self._position = target + (error + c * dt) * decay
        self._velocity = (self._velocity - omega * c * dt) * decay
        fresh = now - arrived <= self.params.stale_after
        held = buttons if fresh else (False,) * self.params.buttons
        return DeviceSample(self._position.copy(), self._velocity.copy(), held, fresh)

    def _held(
        self,
        now: float,
        recent: list[tuple[float, FloatArray]],
        buttons: tuple[bool, ...],
        arrived: float,
        seen: bool,
    ) -> DeviceSample:
        """The baseline: the newest event as it is."""
        if not seen:
            return DeviceSample(np.zeros(3), np.zeros(3), (False,) * self.params.buttons, False)
        (t1, p1) = recent[-1]
        velocity = (p1 - recent[-2][1]) / (t1 - recent[-2][0]) if len(recent) > 1 else np.zeros(3)
        fresh = now - arrived <= self.params.stale_after
        held = buttons if fresh else (False,) * self.params.buttons
        return DeviceSample(p1.copy(), velocity, held, fresh)

    def send_force(self, force: FloatArray) -> None:
        """No motors: the page shows the force instead."""

    def close(self) -> None:
        """Nothing to release."""
