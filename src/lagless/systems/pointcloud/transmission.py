"""What the remote side transmits, and how often it sends geometry (point-cloud paper, Sec. III-E/F).

:func:`transmission_mode` is eq. (8): geometry only while the slave is in free space,
physical properties only while it is in contact. :func:`geometry_rate_hz` is eq. (4), the
geometry update rate ``r = min(2 + v_s, 25)`` [Hz] with v_s in cm/s, and
:class:`GeometryRateLimiter` turns it into the base ticks on which a geometry frame is due.
"""

from __future__ import annotations

import math
from typing import Literal

from lagless.config import check_range
from lagless.errors import ConfigError

__all__ = [
    "F_THRES",
    "MAX_GEOMETRY_RATE_HZ",
    "MIN_GEOMETRY_RATE_HZ",
    "GeometryRateLimiter",
    "TransmissionMode",
    "geometry_rate_hz",
    "transmission_mode",
]

TransmissionMode = Literal["geometry", "properties"]

F_THRES = 0.3
"""f_thres [N]: the slave is in contact when |f_s| reaches it (Sec. III-F)."""

MIN_GEOMETRY_RATE_HZ = 2.0
"""The geometry update rate at rest [Hz] (eq. (4))."""

MAX_GEOMETRY_RATE_HZ = 25.0
"""The highest geometry update rate [Hz] (eq. (4); half the ToF camera's 50 fps)."""


def transmission_mode(force_magnitude: float, f_thres: float = F_THRES) -> TransmissionMode:
    """Eq. (8), point-cloud paper: "geometry" if ``|f_s| < f_thres``, else "properties".

    force_magnitude: |f_s|, the magnitude of the measured slave force [N] (a negative value
    is taken by its absolute value); f_thres: the contact threshold [N].
    A non-finite force gives "properties" (our choice: never send geometry, which would make
    the model jump under the operator, while the slave's state is unknown).
    """
    check_range("f_thres [N]", f_thres, 0.0, 1e4)
    f = abs(float(force_magnitude))
    if math.isfinite(f) and f < f_thres:
        return "geometry"
    return "properties"


def geometry_rate_hz(slave_speed: float) -> float:
    """Eq. (4), point-cloud paper: the geometry update rate ``r = min(2 + v_s, 25)`` [Hz].

    slave_speed: |v_s|, the slave's speed [m/s] (a negative value is taken by its absolute
    value). The paper's v_s is in cm/s; this is the one place where it is converted.
    A NaN speed gives the lowest rate, 2 Hz (our choice).

    The same rate is also defined as ``geometry_update_rate`` in
    ``lagless.systems.pointcloud.depth_filters``; the two are to be merged.
    """
    v_cm_per_s = abs(float(slave_speed)) * 100.0  # m/s -> cm/s, as eq. (4) takes it
    if math.isnan(v_cm_per_s):
        return MIN_GEOMETRY_RATE_HZ
    return min(MIN_GEOMETRY_RATE_HZ + v_cm_per_s, MAX_GEOMETRY_RATE_HZ)


class GeometryRateLimiter:
    """Which base ticks get a geometry frame, at the rate of eq. (4).

    tick: the base tick [s] (1 ms). The interval between frames is ``1 / r`` rounded to the
    nearest whole number of ticks (at least one); r is evaluated from the slave's speed *now*,
    so when the slave speeds up, a frame becomes due as soon as the shorter interval has passed.

    Call :meth:`is_due` on a tick with the slave's speed; when it is True and the frame goes
    out, call :meth:`sent`. The first frame is due at once. (The scenario decides what is
    sent: the remote side sends geometry only in the "geometry" mode of eq. (8).)
    """

    def __init__(self, tick: float = 0.001) -> None:
        check_range("tick [s]", tick, 0.0, 1.0, low_open=True)
        self.tick = float(tick)
        self._last: int | None = None

    @property
    def last_sent(self) -> int | None:
        """The tick of the last frame sent, or None before the first."""
        return self._last

    def reset(self) -> None:
        """Forget the last frame: the next one is due at once."""
        self._last = None

    def interval_ticks(self, slave_speed: float) -> int:
        """The ticks between two frames at the rate of eq. (4) for ``slave_speed`` [m/s]."""
        return max(1, math.floor(1.0 / (geometry_rate_hz(slave_speed) * self.tick) + 0.5))  # half up

    def is_due(self, tick: int, slave_speed: float) -> bool:
        """Whether a geometry frame is due on base tick ``tick`` (>= the last sent one)."""
        if self._last is None:
            return True
        if tick < self._last:
            raise ConfigError(f"tick {tick} is before the last frame's tick {self._last}; time runs forward")
        return tick - self._last >= self.interval_ticks(slave_speed)

    def sent(self, tick: int) -> None:
        """Record that a geometry frame went out on base tick ``tick``."""
        if self._last is not None and tick < self._last:
            raise ConfigError(f"tick {tick} is before the last frame's tick {self._last}; time runs forward")
        self._last = int(tick)
