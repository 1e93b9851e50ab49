"""What the adapters of haptic devices with motors share: the newest state, kept between the
device's 1 kHz servo thread and the console's loop, the axes from the device's frame to the
console's, and the force made safe before it reaches the motors.

The console's device frame: x away from the operator, y to the operator's left, z up [m].
A device's own frame differs (:data:`AXES_FORCE_DIMENSION`, :data:`AXES_OPENHAPTICS`); an
:class:`AxisMap` is a rotation, so a force goes back by its transpose.

The force sent to the motors is the newest :meth:`ServoState.want` asked for, clamped in
magnitude to the device's ``max_force``; a force that is not finite becomes zero (never a
NaN on a motor). Once the console stops asking (closed, or its loop stalled for longer than
``force_timeout``), the servo thread sends zero.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import numpy.typing as npt

from lagless.devices.base import DeviceSample
from lagless.errors import ConfigError

__all__ = ["AXES_FORCE_DIMENSION", "AXES_OPENHAPTICS", "AxisMap", "ServoState"]

FloatArray = npt.NDArray[np.float64]

AXES_FORCE_DIMENSION = ((-1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))
"""Force Dimension's frame (x toward the operator, y to the right, z up) to the console's."""
AXES_OPENHAPTICS = ((0.0, 0.0, -1.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
"""OpenHaptics' frame (x to the right, y up, z toward the operator) to the console's."""


class AxisMap:
    """A rotation from a device's frame to the console's (rows: the console's axes in the
    device's); refused unless it is one (orthonormal, determinant +1)."""

    def __init__(self, rows: tuple[tuple[float, float, float], ...]) -> None:
        m = np.array(rows, dtype=float)
        if m.shape != (3, 3) or not np.allclose(m @ m.T, np.eye(3)) or not np.isclose(np.linalg.det(m), 1.0):
            raise ConfigError(f"an axis map must be a rotation (3 × 3, orthonormal, det +1), got {rows!r}")
        self.matrix = m

    def to_console(self, vector: npt.ArrayLike) -> FloatArray:
        """A device-frame vector in the console's frame."""
        out: FloatArray = self.matrix @ np.asarray(vector, dtype=float)
        return out

    def to_device(self, vector: npt.ArrayLike) -> FloatArray:
        """A console-frame vector (a force) in the device's frame."""
        out: FloatArray = self.matrix.T @ np.asarray(vector, dtype=float)
        return out


class ServoState:
    """The newest reading and the wanted force, between two threads (module notes).

    max_force: the largest force magnitude the motors get [N]
    force_timeout: how long a wanted force lasts without a newer one [s]
    stale_after: how old a reading may be and still count as fresh [s]
    """

    def __init__(self, max_force: float, force_timeout: float = 0.05, stale_after: float = 0.1) -> None:
        if not (math.isfinite(max_force) and max_force > 0):
            raise ConfigError(f"max_force must be a finite force > 0 [N], got {max_force!r}")
        self.max_force = float(max_force)
        self.force_timeout, self.stale_after = force_timeout, stale_after
        self._lock = threading.Lock()
        self._sample = DeviceSample(np.zeros(3), np.zeros(3), (), fresh=False)
        self._read_at = -math.inf
        self._force = np.zeros(3)
        self._wanted_at = -math.inf
        self.errors = 0  # servo cycles the device's library reported an error in

    def put(self, position: FloatArray, velocity: FloatArray, buttons: tuple[bool, ...]) -> None:
        """The servo thread's newest reading (console frame)."""
        sample = DeviceSample(position, velocity, buttons)
        with self._lock:
            self._sample, self._read_at = sample, time.monotonic()

    def sample(self) -> DeviceSample:
        """The newest reading; not fresh once older than ``stale_after``."""
        with self._lock:
            sample, age = self._sample, time.monotonic() - self._read_at
        if age > self.stale_after and sample.fresh:
            return DeviceSample(sample.position, sample.velocity, (), fresh=False)
        return sample

    def want(self, force: npt.ArrayLike) -> None:
        """The console's force (console frame) [N], made safe (module notes)."""
        f = np.asarray(force, dtype=float).reshape(-1)
        if f.shape != (3,) or not np.isfinite(f).all():
            f = np.zeros(3)
        largest = float(np.max(np.abs(f)))
        norm = largest * float(np.linalg.norm(f / largest)) if largest > 0 else 0.0  # no overflow
        if norm > self.max_force:
            f = (f / largest) * (self.max_force / (norm / largest))
        with self._lock:
            self._force, self._wanted_at = f, time.monotonic()

    def force(self) -> FloatArray:
        """What the servo thread sends now (console frame) [N]: zero once the console has
        stopped asking."""
        with self._lock:
            if time.monotonic() - self._wanted_at > self.force_timeout:
                return np.zeros(3)
            return self._force.copy()

    def stop(self) -> None:
        """Ask for no force from now on."""
        with self._lock:
            self._force, self._wanted_at = np.zeros(3), -math.inf
