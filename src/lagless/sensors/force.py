"""A force sensor on the tool: the world's force/torque reading with bias, noise and tare.

The knobs follow dm_control's sensor model: a constant ``bias`` and Gaussian ``noise_std``
per axis (a delay and a sample rate may come later). The noise comes from the generator
passed in, so a seeded run is reproducible.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError

__all__ = ["ForceSensor"]

FloatArray = npt.NDArray[np.float64]
_BLOCK = 1024


class ForceSensor:
    """The force on the tool as the remote side measures it, world frame [N].

    read_raw: returns the true force on the tool (3,) [N], world frame, for example
    ``World.tool_force_raw`` or ``ArmWorld.tip_force_raw``; noise_std: standard deviation of
    the Gaussian noise added to each axis of each reading [N] (0 for none: then the generator
    is not drawn from); rng: the noise source; bias: a constant offset added to every
    reading (3,) [N].

    A reading is ``read_raw() + bias + noise - tare_offset``. For the wall world that is the
    force the tool's surroundings exert on it (contact, its weight, its d'Alembert inertia;
    see :meth:`World.tool_wrench_raw`), evaluated at the start of the last physics step. Pressing
    the tool into a wall in +x reads a force in -x. Until :meth:`tare`, the tool's weight
    shows as ``(0, 0, -m g)``. A freshly built or reset world holds the tool at rest, so a
    tare straight after construction removes exactly the weight.
    """

    def __init__(
        self,
        read_raw: Callable[[], FloatArray],
        noise_std: float,
        rng: np.random.Generator,
        bias: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        if not (math.isfinite(noise_std) and 0.0 <= noise_std <= 1e3):
            raise ConfigError(f"noise_std [N] must be in [0, 1000], got {noise_std!r}")
        b = np.array(bias, dtype=float)
        if b.shape != (3,) or not np.isfinite(b).all():
            raise ConfigError(f"bias [N] must be 3 finite numbers, got {bias!r}")
        self._read_raw = read_raw
        self._rng = rng
        self.noise_std = float(noise_std)
        b.flags.writeable = False
        self.bias: FloatArray = b
        """The constant offset added to every reading (3,) [N] (read-only)."""
        self._tare: FloatArray = np.zeros(3)
        self._offset: FloatArray = b.copy()  # bias - tare, added to every reading
        self._noise = np.zeros((0, 3))  # noise drawn ahead, in blocks, for speed [N]
        self._next = 0

    @property
    def tare_offset(self) -> FloatArray:
        """The reading remembered as zero by :meth:`tare` (3,) [N] (zeros before any tare)."""
        return self._tare.copy()

    def _draw_noise(self) -> FloatArray:
        """The next noise sample (3,) [N]; drawn from the generator 1024 readings at a time,
        which gives the same numbers as drawing them one by one."""
        if self._next >= len(self._noise):
            self._noise = self.noise_std * self._rng.standard_normal((_BLOCK, 3))
            self._next = 0
        sample: FloatArray = self._noise[self._next]
        self._next += 1
        return sample

    def _reading(self, offset: FloatArray) -> FloatArray:
        """The raw force plus ``offset`` plus noise (3,) [N]."""
        f = self._read_raw() + offset  # a new array: never change the source's
        if self.noise_std > 0.0:
            f += self._draw_noise()
        return f

    def read(self) -> FloatArray:
        """The measured force on the tool (3,) [N], world frame, minus the tare offset."""
        return self._reading(self._offset)

    def tare(self, samples: int = 1) -> None:
        """Remember the current reading as zero (changes the sensor's state).

        Call it with the tool in free space and at rest, so that its weight is removed from
        later readings. The world is not stepped: ``samples`` readings of the same instant are
        averaged, which averages out the noise (1 to 100000).
        """
        if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= 100_000:
            raise ConfigError(f"samples must be a whole number in [1, 100000], got {samples!r}")
        total = np.zeros(3)
        for _ in range(samples):
            total += self._reading(self.bias)
        self._tare = total / samples
        self._offset = self.bias - self._tare

    def clear_tare(self) -> None:
        """Forget the tare offset (changes the sensor's state)."""
        self._tare = np.zeros(3)
        self._offset = self.bias.copy()
