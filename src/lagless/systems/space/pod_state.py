"""The free-floating pod's state from fiducial readings: two estimators, one interface.

Both take :class:`~lagless.systems.space.fiducial.FiducialReading` s one at a time and return a
:class:`PodStateEstimate` at the reading's capture time: position, yaw, world-frame
velocity and yaw rate. Neither propagates to "now": that is the propagated model's job.

- :class:`ButterworthVelocity` is the space-moving-objects paper's method (Sec. III-C.5):
  position and yaw are the vision readings themselves; the velocities are their finite
  difference, low-passed by a first-order Butterworth filter with a 0.75 Hz cut-off.
- :class:`PodUKF` is an unscented Kalman filter (filterpy) whose process model is the
  pod's nonlinear model, eq. (1) of the same paper, as the paper suggests ("an extended or
  unscented Kalman filter", Sec. III-A).

Bad input never changes an estimator's state: a reading that is None (a dropout), not
finite, or not later than the previous one returns the last estimate unchanged.
:func:`~.estimator_check.compare_estimators` runs both estimators on the same readings and
reports their errors against the ground truth after convergence.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np
import numpy.typing as npt
import scipy.linalg
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.systems.space.fiducial import FiducialParams, FiducialReading, wrap_angle
from lagless.systems.space.pod import PodParams, free_pod_dynamics, pod_dynamics

__all__ = [
    "ButterworthParams",
    "ButterworthVelocity",
    "PodStateEstimate",
    "PodStateEstimator",
    "PodUKF",
    "PodUKFParams",
    "body_to_world",
    "butterworth_coefficients",
    "model_state",
]

FloatArray = npt.NDArray[np.float64]


class PodStateEstimate(NamedTuple):
    """The pod's estimated planar state at time ``t``.

    t: the time the estimate holds for [s] (the capture time of the last reading used)
    x, y: position, world frame [m]; yaw: heading θ [rad], in [-π, π)
    vx, vy: velocity, world frame [m/s]; yaw_rate: ω_z [rad/s]
    valid: the estimate may be used (see each estimator for when it becomes valid)
    """

    t: float
    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    yaw_rate: float
    valid: bool

    @property
    def position(self) -> FloatArray:
        """(x, y), world frame [m]."""
        return np.array((self.x, self.y))

    @property
    def velocity(self) -> FloatArray:
        """(vx, vy), world frame [m/s]."""
        return np.array((self.vx, self.vy))


NO_ESTIMATE = PodStateEstimate(math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, False)


class PodStateEstimator(Protocol):
    """What the remote side needs of a pod state estimator."""

    def update(self, reading: FiducialReading | None) -> PodStateEstimate:
        """Take one reading (None for a dropout); return the estimate at its time."""
        ...

    def reset(self) -> None:
        """Forget everything seen so far."""
        ...

    @property
    def estimate(self) -> PodStateEstimate:
        """The last estimate (``valid`` false before the first)."""
        ...


def _usable(reading: FiducialReading | None, last_t: float) -> bool:
    """Whether a reading may be used: finite numbers, later than ``last_t`` [s]."""
    if reading is None:
        return False
    values = (reading.t, reading.x, reading.y, reading.yaw)
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
        return False
    return not (math.isfinite(last_t) and reading.t <= last_t)


# --- the paper's estimator -------------------------------------------------------------


@dataclass(frozen=True)
class ButterworthParams:
    """The finite-difference + Butterworth velocity estimator (Sec. III-C.5)."""

    cutoff: float = param(
        0.75, "Hz", "cut-off (-3 dB) of the first-order Butterworth low-pass", low=0.01, high=100.0
    )
    max_gap: float = param(
        1.0, "s", "a longer gap between readings restarts the estimator", low=0.01, high=60.0
    )
    start_at_rest: bool = param(
        True, "-", "the filter starts at zero velocity (False: at the first finite difference)"
    )

    def __post_init__(self) -> None:
        check(self)


def butterworth_coefficients(dt: float, cutoff: float) -> tuple[FloatArray, FloatArray]:
    """The digital first-order Butterworth low-pass for the interval ``dt`` [s]: ``(b, a)``.

    The analogue filter is H(s) = ω_c / (s + ω_c), ω_c = 2π·cutoff [Hz] (the first-order
    Butterworth prototype). Its input here is a finite difference, the mean velocity over the
    last interval, so the input is held over the interval and the exact (zero-order-hold,
    step-invariant) discretisation applies: y_k = a·y_{k-1} + (1 - a)·u_k, a = exp(-ω_c·dt)
    (Franklin, Powell and Workman, Digital Control of Dynamic Systems, 3rd ed., Sec. 6.2).
    Exact for any ``dt``, so irregular intervals and dropouts need no special case. Returned
    as scipy.signal's (b, a) for ``freqz`` and ``lfilter``.

    Simplification: this is not scipy.signal.butter's bilinear design, which needs a fixed
    rate; at 30.3 Hz the two differ by 0.01 dB at 0.75 Hz and under 0.1 dB up to 1.5 Hz.
    """
    if not (math.isfinite(dt) and dt > 0.0 and math.isfinite(cutoff) and cutoff > 0.0):
        raise ConfigError(f"dt [s] and cutoff [Hz] must be > 0, got dt={dt!r}, cutoff={cutoff!r}")
    a = math.exp(-2.0 * math.pi * cutoff * dt)
    return np.array([1.0 - a]), np.array([1.0, -a])


class ButterworthVelocity:
    """Velocities by finite difference and a first-order Butterworth low-pass (Sec. III-C.5).

    Position and yaw are the last reading's. Velocity and yaw rate are the finite
    differences of successive readings (the yaw difference wrapped to [-π, π), so a turn
    across ±π is no jump) filtered by :func:`butterworth_coefficients` for the actual
    interval between the two readings. A dropout makes that interval longer; the difference
    is then the mean velocity over the gap and the filter is exact for it. The filter's state
    starts at zero velocity, as a digital filter's does (``start_at_rest``; the experiments'
    pods start at rest): a first difference of noisy positions is off by about
    sqrt(2) · noise / interval, 85 mm/s for 2 mm at 30 Hz, which propagated over a round trip
    puts the pod centimetres off; with ``start_at_rest=False`` the filter starts at the first
    difference instead (no lag for a pod already moving). The estimate is valid from the second
    reading on. A gap longer than ``max_gap`` restarts it.

    Simplification: a yaw change of more than π between two readings (a spin faster than
    π / gap) aliases; at 30 Hz that is 95 rad/s, far above the pod's.
    """

    def __init__(self, params: ButterworthParams | None = None) -> None:
        self.params = ButterworthParams() if params is None else params
        self._omega_c = 2.0 * math.pi * self.params.cutoff  # [rad/s]
        self.rejected = 0
        """Readings refused (not finite, or not later than the previous one)."""
        self.reset()

    def reset(self) -> None:
        """Forget all readings."""
        self._last: FiducialReading | None = None
        self._rate: FloatArray | None = None  # filtered (vx, vy, ω) [m/s, m/s, rad/s]
        self._estimate = NO_ESTIMATE

    @property
    def estimate(self) -> PodStateEstimate:
        """The last estimate."""
        return self._estimate

    def update(self, reading: FiducialReading | None) -> PodStateEstimate:
        """Take one reading (None for a dropout: no change); return the estimate at its time."""
        last = self._last
        if not _usable(reading, -math.inf if last is None else last.t):
            if reading is not None:
                self.rejected += 1
            return self._estimate
        assert reading is not None
        if last is None or reading.t - last.t > self.params.max_gap:
            self._last, self._rate = reading, None
            self._estimate = PodStateEstimate(
                reading.t, reading.x, reading.y, wrap_angle(reading.yaw), math.nan, math.nan, math.nan, False
            )
            return self._estimate
        dt = reading.t - last.t
        raw = np.array(
            ((reading.x - last.x) / dt, (reading.y - last.y) / dt, wrap_angle(reading.yaw - last.yaw) / dt)
        )  # finite difference: the mean rates over the interval
        if self._rate is None and not self.params.start_at_rest:
            self._rate = raw
        else:
            if self._rate is None:
                self._rate = np.zeros(3)
            a = math.exp(-self._omega_c * dt)  # butterworth_coefficients(dt, cutoff), inlined
            self._rate = a * self._rate + (1.0 - a) * raw
        self._last = reading
        vx, vy, w = (float(v) for v in self._rate)
        yaw = wrap_angle(reading.yaw)
        self._estimate = PodStateEstimate(reading.t, reading.x, reading.y, yaw, vx, vy, w, True)
        return self._estimate


# --- the process model's integrator ----------------------------------------------------


def _rk4(f: Callable[[FloatArray], FloatArray], x: FloatArray, dt: float, max_step: float) -> FloatArray:
    """``x`` integrated over ``dt`` [s] by classic RK4 in equal steps of at most ``max_step`` [s]."""
    n = max(1, math.ceil(dt / max_step - 1e-9))
    h = dt / n
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def body_to_world(theta: float, pod: PodParams) -> FloatArray:
    """The (2, 2) map from body-frame to world-frame velocity at yaw θ [rad] that eq. (1)'s
    kinematics use (read off :func:`pod_dynamics` itself, so it follows ``pod.convention``)."""
    base = pod_dynamics(np.array((0.0, 0.0, theta, 0.0, 0.0, 0.0)), pod)[:2]
    ex = pod_dynamics(np.array((0.0, 0.0, theta, 1.0, 0.0, 0.0)), pod)[:2] - base
    ey = pod_dynamics(np.array((0.0, 0.0, theta, 0.0, 1.0, 0.0)), pod)[:2] - base
    return np.column_stack((ex, ey))


def model_state(estimate: PodStateEstimate, pod: PodParams | None = None) -> FloatArray:
    """The estimate as eq. (1)'s state (x, y, θ, v_x', v_y', ω_z) (6,) [m, m, rad, m/s, m/s,
    rad/s]: the world velocity turned into the body frame, the propagated model's start."""
    rot = body_to_world(estimate.yaw, PodParams() if pod is None else pod)
    vb = np.linalg.solve(rot, estimate.velocity)
    return np.array((estimate.x, estimate.y, estimate.yaw, vb[0], vb[1], estimate.yaw_rate))


# --- the unscented Kalman filter -------------------------------------------------------

_YAW = 2  # index of θ in the state and in the measurement
_DEFAULT_TRACKER = FiducialParams()


@dataclass(frozen=True)
class PodUKFParams:
    """The pod UKF's noise model and safeguards.

    The measurement noise defaults to the fiducial tracker's (:class:`FiducialParams`).
    The process noise is white acceleration of spectral density q (given as its square
    root): the floor's unevenness and the air tubing's pull that the paper names as its
    unmodelled accelerations (Sec. IV-C).
    """

    position_noise: float = param(
        _DEFAULT_TRACKER.position_noise, "m", "std of a reading's x and y", low=1e-6, high=0.1
    )
    yaw_noise: float = param(
        _DEFAULT_TRACKER.yaw_noise, "rad", "std of a reading's heading", low=1e-6, high=0.5
    )
    accel_noise: float = param(
        0.01, "m/s^1.5", "sqrt of the unmodelled acceleration's spectral density", low=1e-6, high=10.0
    )
    yaw_accel_noise: float = param(
        0.05,
        "rad/s^1.5",
        "sqrt of the unmodelled angular acceleration's spectral density",
        low=1e-6,
        high=100.0,
    )
    initial_velocity_std: float = param(
        1.0, "m/s", "prior std of the velocity at start", low=1e-3, high=100.0
    )
    initial_yaw_rate_std: float = param(
        3.0, "rad/s", "prior std of the yaw rate at start", low=1e-3, high=100.0
    )
    valid_velocity_std: float = param(
        0.05, "m/s", "the estimate is valid once the velocity std is below this", low=1e-6, high=100.0
    )
    max_gap: float = param(1.0, "s", "a longer gap between readings restarts the filter", low=0.01, high=60.0)
    nis_reset: float = param(
        16.27, "-", "normalised innovation squared (χ², 3 dof; 16.27 = 99.9 %) counted as a surprise", low=1.0
    )
    surprises_to_reset: int = param(
        2, "readings", "consecutive surprises that reopen the velocity covariance (a push)", low=1, high=1000
    )
    max_step: float = param(0.025, "s", "longest RK4 step of the process model", low=1e-4, high=1.0)

    def __post_init__(self) -> None:
        check(self)

    @classmethod
    def for_tracker(cls, tracker: FiducialParams, noise_scale: float = 1.0, **overrides: Any) -> PodUKFParams:
        """The parameters with the measurement noise of ``tracker`` times ``noise_scale`` (a
        filter that assumes its tracker noisier or quieter than it is), and ``overrides``."""
        noise: dict[str, Any] = {
            "position_noise": max(noise_scale * tracker.position_noise, 1e-6),
            "yaw_noise": max(noise_scale * tracker.yaw_noise, 1e-6),
        }
        return dataclasses.replace(cls(), **{**noise, **overrides})


def _residual(a: FloatArray, b: FloatArray) -> FloatArray:
    """a - b with the yaw difference wrapped to [-π, π) (state or measurement vectors)."""
    d = np.subtract(a, b)
    d[_YAW] = (d[_YAW] + math.pi) % (2.0 * math.pi) - math.pi
    return d


def _mean(sigmas: FloatArray, weights: FloatArray) -> FloatArray:
    """Weighted mean of sigma points; the yaw averaged as offsets from the central point's.

    The weights sum to 1, so this is exact for sigma points within ±π of the centre, and
    unlike the mean of (sin, cos) it is unaffected by negative weights.
    """
    m: FloatArray = np.dot(weights, sigmas)
    ref = float(sigmas[0, _YAW])
    offsets = (sigmas[:, _YAW] - ref + math.pi) % (2.0 * math.pi) - math.pi
    m[_YAW] = wrap_angle(ref + float(np.dot(weights, offsets)))
    return m


def _sqrt(p: FloatArray) -> FloatArray:
    """An upper square root U (UᵀU = P) of a covariance, by Cholesky or, should rounding
    have made P indefinite, by its eigen-decomposition with negative eigenvalues clipped."""
    sym = 0.5 * (p + p.T)
    try:
        u: FloatArray = scipy.linalg.cholesky(sym, lower=False)
        return u
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(sym)
        root: FloatArray = np.sqrt(np.clip(w, 0.0, None))[:, None] * v.T
        return root


def _measure(x: FloatArray) -> FloatArray:
    """The fiducial measures (x, y, θ)."""
    return x[:3].copy()


class PodUKF:
    """An unscented Kalman filter of the pod's state on its nonlinear model, eq. (1).

    State (x, y, θ, v_x', v_y', ω_z) [m, m, rad, m/s, m/s, rad/s], as eq. (1) writes it,
    with the body velocities in the body frame; measurement (x, y, θ). The process model
    integrates eq. (1) with no force or moment (the pod floats free) by RK4 over the actual
    interval between readings; a dropout lengthens the interval (prediction only). The
    yaw is wrapped in the sigma points, the means (:func:`_mean`) and the residuals.

    Process noise: white acceleration in the body frame, discretised for the interval dt:
    Q_pp = q·dt³/3·I, Q_pv = q·dt²/2·M(θ), Q_vv = q·dt·I, with M(θ) the body-to-world map of
    eq. (1)'s kinematics (:func:`body_to_world`), and the same for (θ, ω) with q_α.
    Simplification: M is taken at the yaw at the start of the interval (the pod turns by
    ω·dt, a few degrees, within one), and the free-floating pod has no force or moment.

    It starts at the first reading with zero velocity of std ``initial_velocity_std``. The
    estimate is valid once the velocity std is below ``valid_velocity_std``. A push (an
    unmodelled force: contact with the robot) shows as consecutive large innovations; after
    ``surprises_to_reset`` of them the velocity covariance is reopened. A gap longer than
    ``max_gap``, or a numerical failure, restarts the filter at the next reading.

    Sigma points: van der Merwe's scaled set with α = 1, β = 2, κ = 0 (no negative weights).
    """

    def __init__(self, params: PodUKFParams | None = None, pod: PodParams | None = None) -> None:
        self.params = PodUKFParams() if params is None else params
        self.pod = PodParams() if pod is None else pod
        p = self.params
        self._r = np.diag([p.position_noise**2, p.position_noise**2, p.yaw_noise**2])
        self.rejected = 0
        """Readings refused (not finite, or not later than the previous one)."""
        self.restarts = 0
        """Times the filter restarted (a long gap or a numerical failure)."""
        self.covariance_resets = 0
        """Times the velocity covariance was reopened after surprising readings (pushes)."""
        self.reset()

    def reset(self) -> None:
        """Forget all readings."""
        self._ukf: UnscentedKalmanFilter | None = None
        self._t = -math.inf
        self._surprises = 0
        self._estimate = NO_ESTIMATE

    @property
    def estimate(self) -> PodStateEstimate:
        """The last estimate."""
        return self._estimate

    @property
    def state(self) -> FloatArray:
        """The filter's state (x, y, θ, v_x', v_y', ω_z) (6,) after the last reading, as eq. (1)
        writes it (NaN before the first)."""
        return np.full(6, math.nan) if self._ukf is None else np.array(self._ukf.x, copy=True)

    @property
    def covariance(self) -> FloatArray:
        """The state covariance (6, 6) after the last reading (NaN before the first)."""
        return np.full((6, 6), math.nan) if self._ukf is None else np.array(self._ukf.P, copy=True)

    def _dynamics(self, x: FloatArray) -> FloatArray:
        return pod_dynamics(x, self.pod)  # eq. (1), space paper (no force, no moment)

    def _fx(self, x: FloatArray, dt: float) -> FloatArray:
        """The process model: eq. (1) with no force or moment, integrated over dt [s]."""
        out = _rk4(self._dynamics, np.asarray(x, dtype=float), dt, self.params.max_step)
        out[_YAW] = wrap_angle(float(out[_YAW]))
        return out

    def _fx_many(self, sigmas: FloatArray, dt: float) -> FloatArray:
        """:meth:`_fx` of every row of ``sigmas`` (N, 6), in one vectorised pass."""
        out = _rk4(lambda x: free_pod_dynamics(x, self.pod), sigmas, dt, self.params.max_step)
        out[:, _YAW] = np.mod(out[:, _YAW] + math.pi, 2.0 * math.pi) - math.pi  # wrap_angle, on a column
        return out

    def _q(self, dt: float, theta: float) -> FloatArray:
        """The process noise covariance (6, 6) over dt [s] (see the class docstring).

        Simplification: the body-to-world map is held at ``theta`` over the interval."""
        qa, qw = self.params.accel_noise**2, self.params.yaw_accel_noise**2
        rot = body_to_world(theta, self.pod)
        q = np.zeros((6, 6))
        q[:2, :2] = qa * dt**3 / 3.0 * np.eye(2)
        q[:2, 3:5] = qa * dt**2 / 2.0 * rot
        q[3:5, :2] = q[:2, 3:5].T
        q[3:5, 3:5] = qa * dt * np.eye(2)
        q[2, 2] = qw * dt**3 / 3.0
        q[2, 5] = q[5, 2] = qw * dt**2 / 2.0
        q[5, 5] = qw * dt
        return q

    def _start(self, reading: FiducialReading) -> None:
        p = self.params
        points = MerweScaledSigmaPoints(
            6, alpha=1.0, beta=2.0, kappa=0.0, sqrt_method=_sqrt, subtract=_residual
        )
        ukf = _SigmaBatchUKF(
            self._fx_many,
            dim_x=6,
            dim_z=3,
            dt=0.0,
            hx=_measure,
            fx=self._fx,
            points=points,
            x_mean_fn=_mean,
            z_mean_fn=_mean,
            residual_x=_residual,
            residual_z=_residual,
        )  # no state_add (filterpy >= 2 only): the yaw is wrapped after each update instead
        ukf.x = np.array((reading.x, reading.y, wrap_angle(reading.yaw), 0.0, 0.0, 0.0))
        ukf.P = np.diag(
            [
                p.position_noise**2,
                p.position_noise**2,
                p.yaw_noise**2,
                p.initial_velocity_std**2,
                p.initial_velocity_std**2,
                p.initial_yaw_rate_std**2,
            ]
        )
        ukf.R = self._r
        self._ukf = ukf
        self._surprises = 0

    def _reopen_velocity(self) -> None:
        """Reset the velocity and yaw-rate covariance to the prior (after a push)."""
        assert self._ukf is not None
        p = self.params
        cov = self._ukf.P
        cov[3:, :] = 0.0
        cov[:, 3:] = 0.0
        cov[3, 3] = cov[4, 4] = p.initial_velocity_std**2
        cov[5, 5] = p.initial_yaw_rate_std**2
        self.covariance_resets += 1

    def update(self, reading: FiducialReading | None) -> PodStateEstimate:
        """Take one reading (None for a dropout: no change); return the estimate at its time."""
        if not _usable(reading, self._t):
            if reading is not None:
                self.rejected += 1
            return self._estimate
        assert reading is not None
        if self._ukf is None or reading.t - self._t > self.params.max_gap:
            if self._ukf is not None:
                self.restarts += 1
            self._start(reading)
        else:
            ukf = self._ukf
            dt = reading.t - self._t
            try:
                with np.errstate(over="ignore", invalid="ignore"):  # overflow is caught just below
                    ukf.Q = self._q(dt, float(ukf.x[_YAW]))
                    ukf.predict(dt=dt)
                    ukf.update(np.array((reading.x, reading.y, reading.yaw)))
                    ukf.x[_YAW] = wrap_angle(float(ukf.x[_YAW]))
                    ukf.P = 0.5 * (ukf.P + ukf.P.T)
                    nis = float(ukf.y @ ukf.SI @ ukf.y)
                ok = bool(np.isfinite(ukf.x).all() and np.isfinite(ukf.P).all() and math.isfinite(nis))
            except (np.linalg.LinAlgError, ValueError):
                ok, nis = False, math.nan
            if not ok:  # a numerical failure: start again from this reading
                self.restarts += 1
                self._start(reading)
            else:
                self._surprises = self._surprises + 1 if nis > self.params.nis_reset else 0
                if self._surprises >= self.params.surprises_to_reset:
                    self._reopen_velocity()
                    self._surprises = 0
        self._t = reading.t
        self._estimate = self._current(reading.t)
        return self._estimate

    def _current(self, t: float) -> PodStateEstimate:
        assert self._ukf is not None
        x, cov = self._ukf.x, self._ukf.P
        theta = float(x[_YAW])
        vw = body_to_world(theta, self.pod) @ x[3:5]
        velocity_std = math.sqrt(max(0.0, 0.5 * float(cov[3, 3] + cov[4, 4])))
        valid = velocity_std < self.params.valid_velocity_std
        return PodStateEstimate(
            t, float(x[0]), float(x[1]), theta, float(vw[0]), float(vw[1]), float(x[5]), valid
        )


class _SigmaBatchUKF(UnscentedKalmanFilter):  # type: ignore[misc]
    """filterpy's filter with its sigma points propagated all at once by ``fx_many(sigmas
    (N, n), dt) -> (N, n)`` rather than one ``fx`` call each (filterpy's loop; an ``fx``
    given to ``predict`` is not used). The same process model; measured in a ``catching``
    trial, one reading's predict and update take 0.41 ms instead of 0.63 ms."""

    def __init__(self, fx_many: Callable[[FloatArray, float], FloatArray], **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._fx_many = fx_many

    def compute_process_sigmas(self, dt: float, fx: Any = None, **fx_args: Any) -> None:
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        self.sigmas_f = self._fx_many(sigmas, dt)
