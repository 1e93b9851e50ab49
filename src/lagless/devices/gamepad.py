"""A gamepad on the operator's machine (pygame's SDL joystick API) as the input device.

Rate control (:mod:`lagless.devices.rate`): the left stick moves the handle in x (up:
away from the operator) and y (left), the right stick's vertical axis in z (up), at up to
``max_speed`` at full deflection. Buttons, in :class:`~lagless.devices.DeviceSample` order:
the deadman (held: the left shoulder button, SDL button 4 by default), then the clutch
(the right shoulder button, 5). The pad has no force display: :meth:`GamepadDevice.send_force`
does nothing (its rumble is not a force).

pygame is an optional extra (``pip install lagless[gamepad]``); without it, or without a
pad, opening the device is refused in one line. The library is handed in for the tests (a
fake of its joystick API); pygame must be polled from the thread that initialised it, which
here is the thread that reads the device (the console's loop): :meth:`read` pumps SDL's
events, costing a few microseconds, no servo thread of its own is needed.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

from lagless.devices.base import DeviceSample
from lagless.devices.optional import import_optional
from lagless.devices.rate import RateDevice, RateParams
from lagless.errors import ConfigError

__all__ = ["GamepadDevice"]

STICKS = ((1, -1.0), (0, -1.0), (3, -1.0))
"""(SDL axis, sign) of x, y, z: left stick up (axis 1 negative) is +x, left (axis 0
negative) is +y, right stick up (axis 3 negative) is +z."""


class GamepadDevice(RateDevice):
    """The first gamepad SDL finds (module notes).

    rate: how the sticks' deflection moves the handle
    deadman_button, clutch_button: the SDL buttons for the deadman and the clutch
    library: the pygame module (None: import it)
    """

    name = "gamepad"

    def __init__(
        self,
        rate: RateParams | None = None,
        deadman_button: int = 4,
        clutch_button: int = 5,
        library: ModuleType | Any = None,
    ) -> None:
        self.pygame = library if library is not None else import_optional("pygame", "gamepad")
        self.pygame.init()
        self.pygame.joystick.init()
        if self.pygame.joystick.get_count() < 1:
            self.pygame.quit()
            raise ConfigError("no gamepad found: connect one, or choose another --device")
        self.stick = self.pygame.joystick.Joystick(0)
        self.stick.init()
        super().__init__(rate, deadman_button, clutch_button)

    def read(self, now: float) -> DeviceSample:
        """Pump SDL's events, then the sticks and the buttons, integrated to ``now`` [s]."""
        if not self.open:
            return self.sample((0.0, 0.0, 0.0), [], now)
        self.pygame.event.pump()
        stick = self.stick
        axes = stick.get_numaxes()
        deflection = [sign * stick.get_axis(axis) if axis < axes else 0.0 for axis, sign in STICKS]
        count = stick.get_numbuttons()
        held = [bool(stick.get_button(b)) if b < count else False for b in range(max(self.buttons) + 1)]
        return self.sample(deflection, held, now)

    def release(self) -> None:
        """Let SDL go."""
        self.pygame.quit()
