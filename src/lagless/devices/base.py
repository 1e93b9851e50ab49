"""What every input device gives the operator's side (see :mod:`lagless.devices`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

__all__ = ["DeviceSample", "InputDevice"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DeviceSample:
    """One reading of a device.

    position: the handle's position in device coordinates [m]
    velocity: its velocity [m/s]
    buttons: the buttons' states, in the device's order (True: pressed)
    fresh: whether the reading is current (False: the device's input is too old to trust,
        for example a browser whose events stopped; the deadman is then released)
    """

    position: FloatArray
    velocity: FloatArray
    buttons: tuple[bool, ...] = ()
    fresh: bool = True


class InputDevice(Protocol):
    """An input device at the operator's side.

    name: what it is, for messages
    has_motors: whether :meth:`send_force` displays anything

    A device whose library needs its own servo thread (a haptic device at 1 kHz) runs that
    thread itself; :meth:`read` and :meth:`send_force` are then cheap and never wait.
    """

    name: str
    has_motors: bool

    def read(self, now: float) -> DeviceSample:
        """The device's state at ``now`` [s] (the operator loop's clock)."""
        ...

    def send_force(self, force: FloatArray) -> None:
        """Display ``force`` [N] in device coordinates (a no-op without motors)."""
        ...

    def close(self) -> None:
        """Release the device (idempotent)."""
        ...
