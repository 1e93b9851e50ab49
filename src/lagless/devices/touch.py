"""A 3D Systems Touch (or another OpenHaptics device: Touch X, Phantom Premium) through
pyOpenHaptics, as the input device.

OpenHaptics runs its own servo loop at 1 kHz and calls the adapter's callback in it, each
cycle: the callback reads the handle's transform (its translation in millimetres, turned
into metres) and the buttons' mask, and sets the newest force the console left
(:class:`~lagless.devices.haptic.ServoState`: clamped to ``max_force``, zero when not finite
or when the console stops asking). The velocity is the position's difference over the
cycle, low-passed at 30 Hz (OpenHaptics' own velocity is not read). Positions and forces are
turned between OpenHaptics' frame and the console's
(:data:`~lagless.devices.haptic.AXES_OPENHAPTICS`). Buttons in
:class:`~lagless.devices.DeviceSample` order: the deadman (the stylus's first, dark grey
button, mask bit 0, by default), then the clutch (the second, light grey one, bit 1).

pyOpenHaptics is an optional extra (``pip install lagless[touch]``), which also needs
OpenHaptics and the device's driver; without them, or without a device, opening is refused
in one line. The library is handed in for the tests as an object with its three parts:
``hd`` (``get_transform``, ``get_buttons``, ``set_force``), ``hd_callback`` (the decorator
that makes a servo callback) and ``HapticDevice``.
"""

from __future__ import annotations

import math
import time
from types import SimpleNamespace
from typing import Any

import numpy as np

from lagless.devices.base import DeviceSample
from lagless.devices.haptic import AXES_OPENHAPTICS, AxisMap, ServoState
from lagless.devices.optional import import_optional
from lagless.errors import ConfigError

__all__ = ["TouchDevice", "open_haptics"]

VELOCITY_CUTOFF = 30.0  # [Hz] of the velocity's low-pass


def open_haptics() -> SimpleNamespace:
    """pyOpenHaptics' three parts (module notes), or a one-line refusal."""
    hd = import_optional("pyOpenHaptics.hd", "touch")
    callback = import_optional("pyOpenHaptics.hd_callback", "touch")
    device = import_optional("pyOpenHaptics.hd_device", "touch")
    return SimpleNamespace(hd=hd, hd_callback=callback.hd_callback, HapticDevice=device.HapticDevice)


class TouchDevice:
    """The default OpenHaptics device (module notes).

    max_force: the largest force sent to the motors [N] (the Touch's peak is 3.3 N)
    deadman_button, clutch_button: bits of OpenHaptics' button mask for the two
    library: :func:`open_haptics`'s parts (None: import them)
    """

    name = "touch"
    has_motors = True

    def __init__(
        self,
        max_force: float = 3.3,
        deadman_button: int = 0,
        clutch_button: int = 1,
        library: Any = None,
    ) -> None:
        self.lib = library if library is not None else open_haptics()
        self.axes = AxisMap(AXES_OPENHAPTICS)
        self.state = ServoState(max_force)
        self.buttons = (deadman_button, clutch_button)
        self._last: tuple[float, np.ndarray] | None = None
        self._velocity = np.zeros(3)
        try:
            self.device = self.lib.HapticDevice(
                device_name="Default Device",
                callback=self.lib.hd_callback(self._cycle),
                scheduler_type="async",
            )
        except Exception as e:  # the library's own errors are its own classes
            raise ConfigError(f"no OpenHaptics device opened: {e}") from None
        self._open = True

    def _cycle(self) -> None:
        """One servo cycle (OpenHaptics' thread)."""
        hd = self.lib.hd
        now = time.perf_counter()
        transform = hd.get_transform()
        position = np.array([transform[3][0], transform[3][1], transform[3][2]], dtype=float) * 1e-3
        if self._last is not None:
            dt = now - self._last[0]
            if dt > 0:
                alpha = 1.0 - math.exp(-2.0 * math.pi * VELOCITY_CUTOFF * dt)
                self._velocity += alpha * ((position - self._last[1]) / dt - self._velocity)
        self._last = (now, position)
        mask = int(hd.get_buttons())
        pressed = tuple(bool(mask >> b & 1) for b in self.buttons)
        if np.isfinite(position).all():
            self.state.put(self.axes.to_console(position), self.axes.to_console(self._velocity), pressed)
        else:
            self.state.errors += 1
        hd.set_force(self.axes.to_device(self.state.force()).tolist())

    def read(self, now: float) -> DeviceSample:
        """The servo callback's newest reading (``now`` is not needed)."""
        return self.state.sample()

    def send_force(self, force: np.ndarray) -> None:
        """Leave ``force`` [N] (console frame) for the servo callback."""
        self.state.want(force)

    def close(self) -> None:
        """Ask for zero force, then close the device (idempotent)."""
        if self._open:
            self._open = False
            self.state.stop()
            time.sleep(0.005)  # a few servo cycles send the zero force
            self.device.close()
