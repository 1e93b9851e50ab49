"""From a device's readings to the operator's command: scaling, clutch, limits, deadman.

The commanded position is ``origin + scale · p + offset`` for the device's position ``p``
[m], clamped to the box ``origin ± limits`` (a clamped axis's velocity is zero). While the
clutch button is held, the command stays where it was and the hand may move the handle
back to the middle of its workspace; on release, ``offset`` takes up the difference, so
the command goes on from where it stopped, without a jump. The command is enabled only
while the deadman button is held and the reading is fresh: released, the robot side's
safety layer holds the robot. A reading that is not finite is refused (counted in
:attr:`DeviceMapping.rejected`) and treated as a released deadman; the command stays put.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lagless.devices.base import DeviceSample
from lagless.errors import ConfigError

__all__ = ["DeviceMapping", "MappedInput", "MappingParams"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class MappingParams:
    """How a device's motion becomes the command.

    scale: command metres per device metre [-] (> 0)
    origin: the command's centre [m]
    limits: half-extents of the box the command stays in, around ``origin`` [m]
    deadman_button: the button that must be held for the command to be enabled
    clutch_button: the button that, held, decouples the handle from the command (None: no
        clutch)
    """

    scale: float = 1.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    limits: tuple[float, float, float] = (0.1, 0.1, 0.1)
    deadman_button: int = 0
    clutch_button: int | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.scale, int | float) and math.isfinite(self.scale) and self.scale > 0):
            raise ConfigError(f"scale must be a finite number > 0, got {self.scale!r}")
        for name, values, positive in (("origin", self.origin, False), ("limits", self.limits, True)):
            ok = len(values) == 3 and all(math.isfinite(v) and (v > 0 or not positive) for v in values)
            if not ok:
                raise ConfigError(f"{name} must be three finite numbers{' > 0' if positive else ''} [m]")
        buttons = [("deadman_button", self.deadman_button), ("clutch_button", self.clutch_button)]
        for name, index in buttons:
            if index is not None and not (isinstance(index, int) and index >= 0):
                raise ConfigError(f"{name} must be a button index >= 0, got {index!r}")
        if self.clutch_button is not None and self.clutch_button == self.deadman_button:
            raise ConfigError("the clutch and the deadman must be different buttons")


@dataclass(frozen=True)
class MappedInput:
    """The operator's command from one reading.

    position: the commanded position [m]
    velocity: its velocity [m/s]
    enabled: the deadman is held and the reading fresh
    clutched: the clutch is held (the command stays put)
    """

    position: FloatArray
    velocity: FloatArray
    enabled: bool
    clutched: bool


def _pressed(buttons: tuple[bool, ...], index: int | None) -> bool:
    return index is not None and index < len(buttons) and bool(buttons[index])


class DeviceMapping:
    """Maps readings to commands (module notes)."""

    def __init__(self, params: MappingParams | None = None) -> None:
        self.params = p = params or MappingParams()
        self._origin = np.array(p.origin, dtype=float)
        self._limits = np.array(p.limits, dtype=float)
        self.offset = np.zeros(3)
        self.position = self._origin.copy()  # the last command [m]
        self._clutched = False
        self.rejected = 0  # readings refused: not finite

    def update(self, sample: DeviceSample) -> MappedInput:
        """The command from ``sample``."""
        p = self.params
        position = np.asarray(sample.position, dtype=float)
        velocity = np.asarray(sample.velocity, dtype=float)
        if (
            position.shape != (3,)
            or velocity.shape != (3,)
            or not (np.isfinite(position).all() and np.isfinite(velocity).all())
        ):
            self.rejected += 1
            return MappedInput(self.position.copy(), np.zeros(3), False, self._clutched)
        raw = self._origin + p.scale * position
        clutched = _pressed(sample.buttons, p.clutch_button)
        if clutched:
            self._clutched = True
            return MappedInput(self.position.copy(), np.zeros(3), self._enabled(sample), True)
        if self._clutched:  # released: go on from where the command stopped
            self.offset = self.position - raw
            self._clutched = False
        target = raw + self.offset
        low, high = self._origin - self._limits, self._origin + self._limits
        clamped = np.clip(target, low, high)
        command_velocity = np.where(clamped == target, p.scale * velocity, 0.0)
        self.position = clamped
        return MappedInput(clamped.copy(), command_velocity, self._enabled(sample), False)

    def _enabled(self, sample: DeviceSample) -> bool:
        return sample.fresh and _pressed(sample.buttons, self.params.deadman_button)
