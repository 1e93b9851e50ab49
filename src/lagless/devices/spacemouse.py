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

from lagless.devices.base import DeviceSample
from lagless.devices.optional import import_optional
from lagless.devices.rate import RateDevice, RateParams
from lagless.errors import ConfigError

__all__ = ["SpaceMouseDevice"]


class SpaceMouseDevice(RateDevice):
    """The first SpaceMouse pyspacemouse finds (module notes).

    rate: how the cap's deflection moves the handle
    deadman_button, clutch_button: pyspacemouse's button indices for the two
    library: the pyspacemouse module (None: import it)
    """

    name = "spacemouse"

    def __init__(
        self,
        rate: RateParams | None = None,
        deadman_button: int = 0,
        clutch_button: int = 1,
        library: ModuleType | Any = None,
    ) -> None:
        self.library = library if library is not None else import_optional("pyspacemouse", "spacemouse")
        device = self.library.open()
        if not device:
            raise ConfigError("no SpaceMouse found: connect one, or choose another --device")
        # the opened device's own read and close where it has them, else the module's
        self._reader = device if hasattr(device, "read") else self.library
        self._closer = device if hasattr(device, "close") else self.library
        super().__init__(rate, deadman_button, clutch_button)

    def read(self, now: float) -> DeviceSample:
        """The cap's newest state, integrated to ``now`` [s]."""
        if not self.open:
            return self.sample((0.0, 0.0, 0.0), [], now)
        state = self._reader.read()
        return self.sample((state.x, state.y, state.z), list(getattr(state, "buttons", ())), now)

    def release(self) -> None:
        """Close the device."""
        self._closer.close()
