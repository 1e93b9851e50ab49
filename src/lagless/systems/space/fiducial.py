"""A ceiling camera tracking a fiducial on a planar body: timestamped noisy poses at ~30 Hz.

The space-moving-objects paper (Sec. III-C.5) tracks its air-bearing pod with an overhead
web camera and reacTIVision, a 2-D fiducial tracker, "at approximately 30 Hz". This
sensor models that chain. Each camera frame reads the body's true planar pose
(x, y, θ) through a callable (the scenario passes one that reads the MuJoCo world; the
sensor itself knows nothing of MuJoCo) and then:

- adds zero-mean Gaussian noise to x, y [m] and θ [rad] (θ wrapped to [-π, π));
- loses whole frames by a two-state Markov chain (Gilbert model): a frame taken in the
  "lost" state is dropped. The chain is set by the long-run fraction of lost frames
  ``dropout`` and the mean length of a run of lost frames ``burst_length`` [frames];
- delivers a reading ``latency`` [s] after its capture (exposure, transfer, processing).
  The reading keeps its capture time ``t``, the instant its pose is true, so an estimator
  uses the right time; ``t_out`` says when it left the tracker.

Every random number comes from the generator handed in, four per frame whatever
happens to the frame, so the noise of frame k is the same with any dropout setting.

Simplifications: the noise is white, Gaussian and independent per axis (no pixel
quantisation, calibration bias or lens distortion); dropouts do not depend on the body's
speed (no motion blur model); the latency is constant, and since readings leave at frame
times its effect is rounded up to whole frames.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from lagless.clock import NAMED_RATES, Rate
from lagless.config import check, param
from lagless.errors import ConfigError

__all__ = ["FiducialParams", "FiducialReading", "FiducialTracker", "wrap_angle"]

_EPS_T = 1e-9  # [s] tolerance when comparing times built from whole ticks


def wrap_angle(angle: float) -> float:
    """``angle`` [rad] wrapped to [-π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class FiducialReading(NamedTuple):
    """One pose reported by the tracker.

    t: capture time [s], the instant at which the pose was true
    x, y: position of the fiducial, world frame [m]
    yaw: heading θ about the world z axis [rad], in [-π, π)
    t_out: time the reading left the tracker [s] (>= t + latency)
    """

    t: float
    x: float
    y: float
    yaw: float
    t_out: float


@dataclass(frozen=True)
class FiducialParams:
    """The fiducial tracker's knobs.

    Noise defaults, reasoned (the paper gives no figures): a 640x480 web camera over a
    floor field of about 2.0 m x 1.5 m sees about 3 mm per pixel. reacTIVision locates a
    fiducial from the centroid of its many leaf blobs, sub-pixel (Bencina, Kaltenbrunner and
    Jordà, "Improved topological fiducial tracking in the reacTIVision system", PROCAMS
    2005), about 0.3-0.5 px, i.e. 1-1.5 mm; calibration scaling and lens distortion add to
    that, hence 2 mm. The heading comes from the vector between two centroids a few pixels
    apart on a fiducial of about 25 px, which gives about one degree of jitter: 0.02 rad.
    Dropouts (motion blur, occlusion by the arm, glare): 2 % of frames in bursts of 2 frames
    on average. Latency: a web camera's exposure and USB transfer plus the tracker's
    processing, about 50 ms.
    """

    period: int = param(
        NAMED_RATES["fiducial"].period,
        "ticks",
        "ticks of 1 ms between two camera frames (33 ticks = 30.3 Hz)",
        low=1,
        high=10_000,
    )
    position_noise: float = param(0.002, "m", "std of the Gaussian noise on x and y", low=0.0, high=0.1)
    yaw_noise: float = param(0.02, "rad", "std of the Gaussian noise on the heading", low=0.0, high=0.5)
    dropout: float = param(0.02, "-", "long-run fraction of camera frames lost", low=0.0, high=0.95)
    burst_length: float = param(
        2.0, "frames", "mean number of consecutive frames lost in one dropout burst", low=1.0, high=1000.0
    )
    latency: float = param(
        0.05, "s", "from a frame's capture to its reading leaving the tracker", low=0.0, high=2.0
    )

    def __post_init__(self) -> None:
        check(self)
        if self.dropout > 0.0 and self._p_lose() > 1.0:
            shortest = self.dropout / (1.0 - self.dropout)
            raise ConfigError(
                f"burst_length={self.burst_length:g} frames is too short for dropout={self.dropout:g}: "
                f"it must be >= dropout / (1 - dropout) = {shortest:.4g} frames"
            )

    def _p_lose(self) -> float:
        """P(frame lost | previous frame kept) of the Gilbert chain [-]."""
        p_recover = 1.0 / self.burst_length  # P(kept | previous lost): mean burst = 1 / p_recover
        # stationary loss fraction p = p_lose / (p_lose + p_recover), solved for p_lose
        return self.dropout * p_recover / (1.0 - self.dropout)

    @property
    def rate(self) -> Rate:
        """The camera's frame rate."""
        return Rate(int(self.period))


class FiducialTracker:
    """Noisy, lossy, late planar poses of one body, one camera frame per :meth:`sample`.

    read_pose: returns the body's true pose (x [m], y [m], θ [rad]), world frame, now
    params: the tracker's knobs; rng: the source of its noise and dropouts

    Call :meth:`sample` once per camera frame, every ``params.period`` ticks (the scheduler
    does this at ``params.rate``).
    """

    def __init__(
        self,
        read_pose: Callable[[], tuple[float, float, float] | np.ndarray],
        params: FiducialParams,
        rng: np.random.Generator,
    ) -> None:
        if not isinstance(params, FiducialParams):
            raise ConfigError(f"params must be a FiducialParams, got {type(params).__name__}")
        if not isinstance(rng, np.random.Generator):
            raise ConfigError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._read_pose = read_pose
        self.params = params
        self._rng = rng
        self._p_lose = self.params._p_lose()
        self._p_recover = 1.0 / self.params.burst_length
        self._lost = False  # the Gilbert chain's state: the previous frame was lost
        self._pending: deque[FiducialReading] = deque()  # captured, not yet out (latency)
        self.frames = 0
        """Camera frames taken so far."""
        self.dropped = 0
        """Frames lost so far (dropouts, and poses that were not finite)."""

    @property
    def rate(self) -> Rate:
        """The camera's frame rate."""
        return self.params.rate

    def _capture(self, t: float) -> FiducialReading | None:
        """Take one frame at ``t`` [s]: the noisy reading, or None if the frame is lost."""
        p = self.params
        u = float(self._rng.random())
        noise = self._rng.standard_normal(3)  # always drawn: keeps the stream aligned
        self.frames += 1
        # Gilbert chain: the state of this frame depends on the previous frame's state
        self._lost = (u >= self._p_recover) if self._lost else (u < self._p_lose)
        if self._lost:
            self.dropped += 1
            return None
        pose = np.asarray(self._read_pose(), dtype=float)
        if pose.shape != (3,):
            raise ConfigError(f"read_pose must return (x, y, yaw), 3 numbers, got shape {pose.shape}")
        if not np.isfinite(pose).all():
            self.dropped += 1  # a pose the tracker cannot see is a lost frame
            return None
        x = float(pose[0] + p.position_noise * noise[0])
        y = float(pose[1] + p.position_noise * noise[1])
        yaw = wrap_angle(float(pose[2] + p.yaw_noise * noise[2]))
        return FiducialReading(t, x, y, yaw, t + p.latency)

    def sample(self, t: float) -> FiducialReading | None:
        """Take a camera frame at time ``t`` [s] and return the newest reading that is out.

        A reading is out once ``latency`` has passed since its capture, so with a latency
        of L the reading returned at ``t`` was captured ceil(L / period) frames earlier.
        Returns None when that frame was lost (or nothing is out yet). Should calls come
        less often than frames are due, older readings that are out are dropped in favour
        of the newest, as a camera driver does.
        """
        if not math.isfinite(t):
            raise ConfigError(f"sample time must be a finite number of seconds, got {t!r}")
        captured = self._capture(float(t))
        if captured is not None:
            self._pending.append(captured)
        out: FiducialReading | None = None
        while self._pending and self._pending[0].t_out <= t + _EPS_T:
            ready = self._pending.popleft()
            out = ready._replace(t_out=float(t))
        return out

    def reset(self) -> None:
        """Forget the frames in flight and the dropout chain's state (counters too)."""
        self._pending.clear()
        self._lost = False
        self.frames = 0
        self.dropped = 0
