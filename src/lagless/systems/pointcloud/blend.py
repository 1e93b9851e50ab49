"""The local side's update controller for physical properties (point-cloud paper, Sec. III-F.2).

A sudden change of the rendered stiffness or friction destabilises the haptic loop, so the
local side moves from the properties it applies now to newly received ones linearly over an
updating period of 500 ms. An update that arrives during a blend (the paper's "updating
overlap") stops the current blend and starts a new 500 ms one, from the value applied at
that instant to the newer target, so the applied values never step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from lagless.config import check_range
from lagless.errors import ConfigError

__all__ = ["ParameterBlend", "Properties"]


class Properties(NamedTuple):
    """Physical properties applied by the local model: stiffness k [N/m], friction µ [-]."""

    k: float
    mu: float


def _lerp(start: float, target: float, s: float) -> float:
    """``start + s (target - start)`` for s in [0, 1], clipped to [start, target]; monotone in s.

    Rounding can put the unclipped value one ulp past the target; the clip keeps the blend
    monotone up to the exact target.
    """
    value = start + s * (target - start)
    low, high = (start, target) if start <= target else (target, start)
    return min(max(value, low), high)


class ParameterBlend:
    """Linear blending of received (k, µ) over ``period`` (Sec. III-F.2, Fig. 7 right).

    period: the updating period [s] (0.5); k0, mu0: the properties applied before the first
    update [N/m], [-] (Sec. III-E: 2000 N/m and 0.15).

    ``value(t)`` is continuous in t and across every :meth:`receive`, monotone within each
    blend, and exactly the target from ``t_receive + period`` on.
    """

    def __init__(self, period: float = 0.5, *, k0: float = 2000.0, mu0: float = 0.15) -> None:
        check_range("period [s]", period, 0.0, 1e3, low_open=True)
        if not (math.isfinite(k0) and k0 > 0.0 and math.isfinite(mu0) and mu0 >= 0.0):
            raise ConfigError(f"k0 [N/m] must be > 0 and mu0 [-] >= 0, both finite; got {k0!r}, {mu0!r}")
        self.period = float(period)
        self._start = Properties(float(k0), float(mu0))
        self._target = self._start
        self._t0 = -math.inf  # no blend running: the start is the target

    @property
    def target(self) -> Properties:
        """The properties the current (or last) blend ends at."""
        return self._target

    @property
    def start_time(self) -> float:
        """When the current (or last) blend began [s] (-inf before the first update)."""
        return self._t0

    def blending(self, t: float) -> bool:
        """Whether a blend is still running at time t [s]."""
        return t < self._t0 + self.period

    def value(self, t: float) -> Properties:
        """The properties to apply at time t [s]: linear from the blend's start to its target."""
        if t >= self._t0 + self.period:
            return self._target  # exactly the target once the period is over
        s = max(0.0, (t - self._t0) / self.period)  # before the blend began: its start value
        start, target = self._start, self._target
        return Properties(_lerp(start.k, target.k, s), _lerp(start.mu, target.mu, s))

    def receive(self, t: float, k: float, mu: float) -> bool:
        """Start blending at time t [s] towards k [N/m], µ [-] from the value applied at t.

        Returns False, and changes nothing, for properties that cannot be rendered (non-finite,
        k <= 0, µ < 0: a bad packet). Raises :class:`ConfigError` if t is before the last
        update's time or not finite.
        """
        if not math.isfinite(t):
            raise ConfigError(f"receive time t [s] must be finite, got {t!r}")
        if t < self._t0:
            raise ConfigError(f"receive time {t!r} s is before the last update's {self._t0!r} s")
        k, mu = float(k), float(mu)
        if not (math.isfinite(k) and k > 0.0 and math.isfinite(mu) and mu >= 0.0):
            return False
        self._start = self.value(t)  # the updating overlap restarts from the blended value
        self._target = Properties(k, mu)
        self._t0 = float(t)
        return True
