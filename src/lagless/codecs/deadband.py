"""Perceptual (Weber) deadband coding of a sampled vector signal.

The perceptual deadband of Hinterseer, Hirche, Chaudhuri, Steinbach and Buss ("Perception-based
data reduction and transmission of haptic data in telepresence and teleaction systems", IEEE
Trans. Signal Processing 56(2), 2008) sends a sample only when it differs from the last one
sent by more than a Weber fraction k of that sample's magnitude::

    send x[n]  iff  |x[n] - x_sent| > k |x_sent|        (isotropic, for a vector x)

and the receiver holds the last value it received (zero-order hold) until the next one.
Vittorias, Kammerl, Hirche and Steinbach ("Perceptual coding of haptic data in time-delayed
teleoperation", World Haptics 2009) apply it to the locally computed wave variables of a
wave-variable teleoperator, in both directions (see :mod:`lagless.couplings.wave`).

Our addition: an optional absolute ``floor`` [same unit as x]: a change smaller than it is
never sent (Weber's law fails near zero, where any change is a large fraction of the
magnitude: a signal decaying to zero, or noise around zero, would be sent at every sample).
With ``floor = 0`` the rule is the published one.

Both ends start from zero: the coder's last sent value and the receiver's held value are
zero before the first packet, so a signal that stays at zero sends nothing.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError

__all__ = ["DeadbandCoder", "deadband_exceeded"]

FloatArray = npt.NDArray[np.float64]


def deadband_exceeded(value: npt.ArrayLike, last: npt.ArrayLike, weber: float, floor: float = 0.0) -> bool:
    """Whether ``value`` leaves the deadband around the last sent value ``last``.

    True iff ``|value - last| > max(weber |last|, floor)`` (Euclidean norms; strict, so a
    change exactly at the threshold is not sent). weber: the Weber fraction k [-];
    floor: the absolute threshold [unit of the values].
    """
    x = np.asarray(value, dtype=float)
    s = np.asarray(last, dtype=float)
    change = float(np.linalg.norm(x - s))
    return change > max(weber * float(np.linalg.norm(s)), floor)


class DeadbandCoder:
    """The sender's half of the deadband: decides, sample by sample, what to send.

    weber: Weber fraction k, in [0, 1) [-] (0 sends every change); floor: absolute threshold
    [unit of the signal] (>= 0); size: the signal's length (3 for a 3-D wave variable).
    """

    def __init__(self, weber: float, floor: float = 0.0, size: int = 3) -> None:
        if not (isinstance(weber, int | float) and math.isfinite(weber) and 0.0 <= weber < 1.0):
            raise ConfigError(f"weber fraction must be in [0, 1), got {weber!r}")
        if not (isinstance(floor, int | float) and math.isfinite(floor) and floor >= 0.0):
            raise ConfigError(f"deadband floor must be a finite number >= 0, got {floor!r}")
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise ConfigError(f"size must be a whole number >= 1, got {size!r}")
        self.weber = float(weber)
        self.floor = float(floor)
        self._last = [0.0] * size  # what the receiver holds now (zero before the first packet)
        self._threshold = self.floor  # max(k |last|, floor), kept with last
        self.sent = 0  # samples sent so far
        self.offered = 0  # samples offered so far

    @property
    def last(self) -> FloatArray:
        """The last value sent, which the receiver holds (zeros before the first) (a copy)."""
        return np.array(self._last)

    def update_inplace(self, value: npt.ArrayLike) -> bool:
        """Offer the next sample (changes the coder's state): True if it must be sent, and then
        it becomes the last sent value; False if the receiver's held value stands for it.

        A sample with a non-finite entry is never sent (the receiver keeps its value).
        """
        x = np.asarray(value, dtype=float).tolist()
        if len(x) != len(self._last):
            raise ConfigError(f"expected {len(self._last)} values, got {len(x)}")
        self.offered += 1
        change = math.sqrt(sum((a - b) * (a - b) for a, b in zip(x, self._last, strict=True)))
        if not change > self._threshold:  # also False for NaN
            return False
        if not all(map(math.isfinite, x)):
            return False
        self._last = x
        self._threshold = max(self.weber * math.sqrt(sum(a * a for a in x)), self.floor)
        self.sent += 1
        return True
