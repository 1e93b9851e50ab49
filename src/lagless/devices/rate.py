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

from lagless.devices.base import DeviceSample
from lagless.errors import ConfigError

__all__ = ["RateDevice", "RateIntegrator", "RateParams"]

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


class RateDevice:
    """What a rate-controlled device adapter shares: the integrator, the deadman's and the
    clutch's button indices (reported in that order), no force display, and a close that
    releases the library once. A subclass reads its library and calls :meth:`sample`, and
    gives :meth:`release`.

    rate: how the deflection moves the handle
    deadman_button, clutch_button: the library's indices of the two buttons
    """

    has_motors = False

    def __init__(self, rate: RateParams | None, deadman_button: int, clutch_button: int) -> None:
        self.motion = RateIntegrator(rate)
        self.buttons = (deadman_button, clutch_button)
        self.open = True

    def sample(self, deflection: npt.ArrayLike, held: list[bool], now: float) -> DeviceSample:
        """The reading from the ``deflection`` (3,) [-] and the ``held`` buttons (the library's
        order) at ``now`` [s]; a closed device's is not fresh."""
        if not self.open:
            return DeviceSample(self.motion.position.copy(), np.zeros(3), (), fresh=False)
        self.motion.step(deflection, now)
        pressed = tuple(bool(held[b]) if b < len(held) else False for b in self.buttons)
        return DeviceSample(self.motion.position.copy(), self.motion.velocity.copy(), pressed)

    def send_force(self, force: np.ndarray) -> None:
        """No force display."""

    def release(self) -> None:
        """Let the library go (the subclass's)."""

    def close(self) -> None:
        """Release the device (idempotent)."""
        if self.open:
            self.open = False
            self.release()
