"""A 3Dconnexion SpaceMouse (pyspacemouse) as the input device.

Rate control (:mod:`lagless.devices.rate`): the cap's translation (x, y, z, each in
[-1, 1] as pyspacemouse gives it) moves the handle at up to ``max_speed`` at full
deflection; its rotations are not used. Buttons, in :class:`~lagless.devices.DeviceSample`
order: the deadman (the cap's left button, pyspacemouse's button 0, by default), then the
clutch (the right one, 1). No force display.

pyspacemouse is an optional extra (``pip install lagless[spacemouse]``); without it, or
without a device, opening is refused in one line. pyspacemouse reads the HID reports in a
thread of its own; :meth:`SpaceMouseDevice.read` takes its newest state.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from lagless.devices.base import DeviceSample
from lagless.devices.optional import import_optional
from lagless.devices.rate import RateIntegrator, RateParams
from lagless.errors import ConfigError

__all__ = ["SpaceMouseDevice"]


class SpaceMouseDevice:
    """The first SpaceMouse pyspacemouse finds (module notes).

    rate: how the cap's deflection moves the handle
    deadman_button, clutch_button: pyspacemouse's button indices for the two
    library: the pyspacemouse module (None: import it)
    """

    name = "spacemouse"
    has_motors = False

    def __init__(
        self,
        rate: RateParams | None = None,
        deadman_button: int = 0,
        clutch_button: int = 1,
        library: ModuleType | Any = None,
    ) -> None:
        self.library = library if library is not None else import_optional("pyspacemouse", "spacemouse")
        self.device = self.library.open()
        if not self.device:
            raise ConfigError("no SpaceMouse found: connect one, or choose another --device")
        self.motion = RateIntegrator(rate)
        self.buttons = (deadman_button, clutch_button)
        self._open = True

    def read(self, now: float) -> DeviceSample:
        """The cap's newest state, integrated to ``now`` [s]."""
        if not self._open:
            return DeviceSample(self.motion.position.copy(), np.zeros(3), (), fresh=False)
        reader = self.device if hasattr(self.device, "read") else self.library
        state = reader.read()
        self.motion.step((state.x, state.y, state.z), now)
        held = list(getattr(state, "buttons", ()))
        pressed = tuple(bool(held[b]) if b < len(held) else False for b in self.buttons)
        return DeviceSample(self.motion.position.copy(), self.motion.velocity.copy(), pressed)

    def send_force(self, force: np.ndarray) -> None:
        """No force display on a SpaceMouse."""

    def close(self) -> None:
        """Close the device (idempotent)."""
        if self._open:
            self._open = False
            closer = self.device if hasattr(self.device, "close") else self.library
            closer.close()
