"""Rate control: a spring-centred stick or cap whose deflection is a velocity.

A gamepad's stick and a SpaceMouse's cap return to the centre when let go, so their
deflection cannot be the handle's position. :class:`RateIntegrator` makes it a velocity
instead: each axis's deflection ``d`` in [-1, 1], less a dead zone around the centre and
rescaled to fill [-1, 1] again, times ``max_speed``, integrated into a position that stays
in the box ``± reach``; an axis at a wall stops (its velocity is zero). The position is
the device coordinates the console's mapping takes, so the command moves while the stick
is held over and stays where it is when the stick is let go.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError

__all__ = ["RateIntegrator", "RateParams"]

FloatArray = npt.NDArray[np.float64]

LONGEST_STEP = 0.05  # [s]: a longer gap between two readings (a stalled loop) counts as this


@dataclass(frozen=True)
class RateParams:
    """How deflection becomes motion.

    max_speed: the speed at full deflection [m/s]
    dead_zone: the deflection around the centre that does nothing [-], in [0, 0.9]
    reach: half-extents of the box the position stays in [m]
    """

    max_speed: float = 0.1
    dead_zone: float = 0.1
    reach: tuple[float, float, float] = (0.08, 0.08, 0.08)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_speed) and self.max_speed > 0):
            raise ConfigError(f"max_speed must be a finite speed > 0 [m/s], got {self.max_speed!r}")
        if not (0.0 <= self.dead_zone <= 0.9):
            raise ConfigError(f"dead_zone must be in [0, 0.9], got {self.dead_zone!r}")
        if len(self.reach) != 3 or not all(math.isfinite(r) and r > 0 for r in self.reach):
            raise ConfigError(f"reach must be three sizes > 0 [m], got {self.reach!r}")


class RateIntegrator:
    """Deflections to a position and a velocity (module notes)."""

    def __init__(self, params: RateParams | None = None) -> None:
        self.params = p = params or RateParams()
        self._reach = np.array(p.reach, dtype=float)
        self.position = np.zeros(3)  # [m]
        self.velocity = np.zeros(3)  # [m/s]
        self._last: float | None = None

    def step(self, deflection: npt.ArrayLike, now: float) -> None:
        """Take the deflections (3,) [-] read at ``now`` [s]; a reading that is not three
        finite numbers stops the motion."""
        d = np.asarray(deflection, dtype=float).reshape(-1)
        dt = 0.0 if self._last is None else min(max(now - self._last, 0.0), LONGEST_STEP)
        self._last = now
        if d.shape != (3,) or not np.isfinite(d).all():
            self.velocity = np.zeros(3)
            return
        p = self.params
        live = np.clip((np.abs(d) - p.dead_zone) / (1.0 - p.dead_zone), 0.0, 1.0)
        wanted = p.max_speed * np.sign(d) * live
        moved = np.clip(self.position + wanted * dt, -self._reach, self._reach)
        self.velocity = np.where(moved == self.position + wanted * dt, wanted, 0.0)
        self.position = moved
