"""A Force Dimension haptic device (omega, sigma, delta, lambda, Novint Falcon) through
forcedimension-core's bindings of the Force Dimension SDK, as the input device.

The adapter runs the device's servo loop in a thread of its own at 1 kHz, as the SDK wants
it (``dhd.getPosition``, ``dhd.getLinearVelocity``, ``dhd.getButtonMask``, ``dhd.setForce``
each cycle): the console's loop only takes the newest reading and leaves the newest force
(:class:`~lagless.devices.haptic.ServoState`: clamped to ``max_force``, zero when not finite
or when the console stops asking). Positions [m] and forces [N] are turned between the
SDK's frame and the console's (:data:`~lagless.devices.haptic.AXES_FORCE_DIMENSION`).
Buttons in :class:`~lagless.devices.DeviceSample` order: the deadman (button 0, the centre
or only button, by default), then the clutch (button 1).

forcedimension-core is an optional extra (``pip install lagless[forcedimension]``), which
also needs the SDK's own library and drivers; without them, or without a device, opening
is refused in one line.
"""

from __future__ import annotations

import threading
import time
from types import ModuleType
from typing import Any

import numpy as np

from lagless.devices.base import DeviceSample
from lagless.devices.haptic import AXES_FORCE_DIMENSION, AxisMap, ServoState
from lagless.devices.optional import import_optional
from lagless.errors import ConfigError

__all__ = ["ForceDimensionDevice"]

SERVO_PERIOD = 0.001  # [s]


class ForceDimensionDevice:
    """The first Force Dimension device the SDK finds (module notes).

    max_force: the largest force sent to the motors [N]
    deadman_button, clutch_button: the SDK's button indices for the two
    library: the ``forcedimension_core.dhd`` module (None: import it)
    """

    name = "forcedimension"
    has_motors = True

    def __init__(
        self,
        max_force: float = 8.0,
        deadman_button: int = 0,
        clutch_button: int = 1,
        library: ModuleType | Any = None,
    ) -> None:
        self.dhd = (
            library if library is not None else import_optional("forcedimension_core.dhd", "forcedimension")
        )
        if self.dhd.open() < 0:
            raise ConfigError(f"no Force Dimension device opened: {self.dhd.errorGetLastStr()}")
        self.dhd.enableForce(True)
        self.axes = AxisMap(AXES_FORCE_DIMENSION)
        self.state = ServoState(max_force)
        self.buttons = (deadman_button, clutch_button)
        self._stop = threading.Event()
        self._servo = threading.Thread(target=self._run, name="forcedimension-servo", daemon=True)
        self._servo.start()
        self._open = True

    def _cycle(self, position: list[float], velocity: list[float]) -> None:
        dhd = self.dhd
        failed = dhd.getPosition(out=position) < 0 or dhd.getLinearVelocity(out=velocity) < 0
        mask = int(dhd.getButtonMask())
        force = self.axes.to_device(self.state.force())
        failed = dhd.setForce(force.tolist()) < 0 or failed
        if failed:
            self.state.errors += 1
            return
        pressed = tuple(bool(mask >> b & 1) for b in self.buttons)
        self.state.put(self.axes.to_console(position), self.axes.to_console(velocity), pressed)

    def _run(self) -> None:
        position, velocity = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        due = time.perf_counter()
        while not self._stop.is_set():
            self._cycle(position, velocity)
            due += SERVO_PERIOD
            wait = due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            else:
                due = time.perf_counter()  # late: do not try to catch up
        self.dhd.setForce([0.0, 0.0, 0.0])

    def read(self, now: float) -> DeviceSample:
        """The servo thread's newest reading (``now`` is not needed)."""
        return self.state.sample()

    def send_force(self, force: np.ndarray) -> None:
        """Leave ``force`` [N] (console frame) for the servo thread."""
        self.state.want(force)

    def close(self) -> None:
        """Stop the servo thread with zero force, then close the device (idempotent)."""
        if not self._open:
            return
        self._open = False
        self.state.stop()
        self._stop.set()
        self._servo.join(1.0)
        self.dhd.enableForce(False)
        self.dhd.close()
