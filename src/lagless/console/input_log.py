"""The person's input, tick by tick: recorded in a console run, replayed by ``lagless replay``.

:class:`InputLog` keeps every reading the operator's loop took of the person's device
(:class:`~lagless.devices.DeviceSample`: position [m], velocity [m/s], buttons, fresh), one
per haptic tick, and writes them to ``input.npz``. :class:`RecordedDevice` gives them back,
one per :meth:`~RecordedDevice.read`, in the same order: put in the person's place, the
same ticks read the same samples, so the run repeats bit for bit (the halves are
deterministic given the seed; only the person is not).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lagless.devices import DeviceSample
from lagless.errors import ConfigError

__all__ = ["INPUT_FILE", "InputLog", "RecordedDevice"]

INPUT_FILE = "input.npz"
"""The input stream's file in a console run's folder."""

MAX_BUTTONS = 8
"""Buttons an input log keeps per reading (a device's further buttons are dropped)."""


class InputLog:
    """Every reading of the person's device, in order (module notes)."""

    def __init__(self) -> None:
        self._rows: list[list[float]] = []

    def __len__(self) -> int:
        return len(self._rows)

    def add(self, sample: DeviceSample) -> None:
        """Keep ``sample`` (as float64: a NaN reading stays NaN, for the mapping to refuse)."""
        buttons = [float(b) for b in sample.buttons[:MAX_BUTTONS]]
        buttons += [-1.0] * (MAX_BUTTONS - len(buttons))  # -1: no such button
        position = np.asarray(sample.position, dtype=float).reshape(-1)[:3].tolist()
        velocity = np.asarray(sample.velocity, dtype=float).reshape(-1)[:3].tolist()
        position += [np.nan] * (3 - len(position))
        velocity += [np.nan] * (3 - len(velocity))
        self._rows.append([*position, *velocity, *buttons, float(sample.fresh)])

    def table(self) -> np.ndarray:
        """The readings as an (N, 15) table: position, velocity, buttons (-1: none), fresh."""
        return np.array(self._rows, dtype=float).reshape(-1, 7 + MAX_BUTTONS)

    def save(self, folder: Path) -> Path:
        """Write :data:`INPUT_FILE` into ``folder``; returns its path."""
        path = folder / INPUT_FILE
        np.savez_compressed(path, readings=self.table())
        return path


class RecordedDevice:
    """A device that gives back an input log's readings, one per read.

    readings: an :meth:`InputLog.table`
    """

    name = "recorded"
    has_motors = False

    def __init__(self, readings: np.ndarray) -> None:
        table = np.asarray(readings, dtype=float)
        if table.ndim != 2 or table.shape[1] != 7 + MAX_BUTTONS:
            raise ConfigError(f"an input log is an (N, {7 + MAX_BUTTONS}) table, got shape {table.shape}")
        self._samples = [_sample(row) for row in table]
        self._next = 0

    def __len__(self) -> int:
        return len(self._samples)

    @classmethod
    def load(cls, folder: Path) -> RecordedDevice:
        """The input log in ``folder``; a missing or unreadable one is refused in one line."""
        path = folder / INPUT_FILE
        try:
            with np.load(path) as data:
                return cls(data["readings"])
        except (OSError, KeyError, ValueError) as e:
            raise ConfigError(f"cannot read the input log {path}: {e}") from None

    def read(self, now: float) -> DeviceSample:
        """The next recorded reading (``now`` is ignored); past the end, a released deadman."""
        if self._next >= len(self._samples):
            return DeviceSample(np.zeros(3), np.zeros(3), (), fresh=False)
        sample = self._samples[self._next]
        self._next += 1
        return sample

    def send_force(self, force: np.ndarray) -> None:
        """No motors."""

    def close(self) -> None:
        """Nothing to release."""


def _sample(row: np.ndarray) -> DeviceSample:
    buttons = tuple(bool(b > 0.5) for b in row[6 : 6 + MAX_BUTTONS] if b >= 0.0)
    return DeviceSample(row[0:3].copy(), row[3:6].copy(), buttons, fresh=bool(row[-1] > 0.5))
