"""How well the pod-state estimators do: both run on the same fiducial readings, their errors
against the true trajectory after convergence (:func:`compare_estimators`, against a
:class:`PodTruth`). Evaluation only: no trial uses it."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError
from lagless.systems.space.fiducial import FiducialReading
from lagless.systems.space.pod_state import (
    ButterworthVelocity,
    PodStateEstimate,
    PodStateEstimator,
    PodUKF,
)

__all__ = ["PodTruth", "compare_estimators"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PodTruth:
    """The pod's true trajectory, sampled densely (the scenario reads it from the world).

    t: sample times (N,) [s], increasing; position: (N, 2) world [m]; yaw: (N,) [rad] (any
    branch: unwrapped here); velocity: (N, 2) world [m/s].
    """

    t: FloatArray
    position: FloatArray
    yaw: FloatArray
    velocity: FloatArray
    _unwrapped: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        arrays = {
            "position": np.asarray(self.position, dtype=float),
            "yaw": np.asarray(self.yaw, dtype=float),
            "velocity": np.asarray(self.velocity, dtype=float),
        }
        n = t.shape[0] if t.ndim == 1 else -1
        if n < 2 or not np.all(np.diff(t) > 0):
            raise ConfigError("truth.t must hold at least 2 increasing times [s]")
        shapes = {"position": (n, 2), "yaw": (n,), "velocity": (n, 2)}
        for name, array in arrays.items():
            if array.shape != shapes[name] or not np.isfinite(array).all():
                raise ConfigError(f"truth.{name} must be finite with shape {shapes[name]}, got {array.shape}")
        object.__setattr__(self, "t", t)
        for name, array in arrays.items():
            object.__setattr__(self, name, array)
        object.__setattr__(self, "_unwrapped", np.unwrap(arrays["yaw"]))

    def at(self, times: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position (M, 2) [m], yaw (M,) [rad] and velocity (M, 2) [m/s] at ``times``
        (linear interpolation)."""
        pos = np.column_stack([np.interp(times, self.t, self.position[:, i]) for i in range(2)])
        vel = np.column_stack([np.interp(times, self.t, self.velocity[:, i]) for i in range(2)])
        return pos, np.interp(times, self.t, self._unwrapped), vel


def compare_estimators(
    readings: Sequence[FiducialReading | None],
    truth: PodTruth,
    *,
    settle: float = 1.0,
    butterworth: ButterworthVelocity | None = None,
    ukf: PodUKF | None = None,
) -> dict[str, float]:
    """Run both estimators on ``readings`` and return their errors after convergence.

    readings: the tracker's output in order (None for dropouts); truth: the true trajectory
    covering the readings' times; settle: the time after the first reading before errors
    count [s] (1 s is 4.7 time constants of the 0.75 Hz filter); butterworth, ukf: fresh
    estimators to use (default parameters if None).

    Errors are taken at each reading's capture time where both estimates are valid, as the
    RMS of the 2-D error norm. Returns ``butterworth_position_rmse``, ``ukf_position_rmse``
    [m], ``butterworth_velocity_rmse``, ``ukf_velocity_rmse`` [m/s], ``butterworth_yaw_rmse``,
    ``ukf_yaw_rmse`` [rad] and ``samples`` (how many readings were compared); the errors are
    NaN when no reading qualifies.
    """
    if not (math.isfinite(settle) and settle >= 0.0):
        raise ConfigError(f"settle must be a finite number of seconds >= 0, got {settle!r}")
    estimators: dict[str, PodStateEstimator] = {
        "butterworth": ButterworthVelocity() if butterworth is None else butterworth,
        "ukf": PodUKF() if ukf is None else ukf,
    }
    rows: dict[str, list[PodStateEstimate]] = {name: [] for name in estimators}
    t_first = math.nan
    for reading in readings:
        outs = {name: est.update(reading) for name, est in estimators.items()}
        if reading is None or not all(o.valid and o.t == reading.t for o in outs.values()):
            continue
        if math.isnan(t_first):
            t_first = reading.t
        if reading.t - t_first >= settle and truth.t[0] <= reading.t <= truth.t[-1]:
            for name, out in outs.items():
                rows[name].append(out)
    metrics: dict[str, float] = {}
    for name, ests in rows.items():
        if not ests:
            metrics.update({f"{name}_{q}_rmse": math.nan for q in ("position", "velocity", "yaw")})
            continue
        e = np.array([(o.t, o.x, o.y, o.yaw, o.vx, o.vy) for o in ests])
        pos, yaw, vel = truth.at(e[:, 0])
        yaw_err = (e[:, 3] - yaw + math.pi) % (2.0 * math.pi) - math.pi
        metrics[f"{name}_position_rmse"] = float(np.sqrt(np.mean(np.sum((e[:, 1:3] - pos) ** 2, axis=1))))
        metrics[f"{name}_velocity_rmse"] = float(np.sqrt(np.mean(np.sum((e[:, 4:6] - vel) ** 2, axis=1))))
        metrics[f"{name}_yaw_rmse"] = float(np.sqrt(np.mean(yaw_err**2)))
    metrics["samples"] = float(len(rows["ukf"]))
    return metrics
