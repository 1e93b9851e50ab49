"""The propagated model of the space paper (Sec. III-A and III-C.3): the pod's delayed
vision state, integrated forward over the round-trip delay, and predicted between the
vision packets.

The paper, every controller sample (T_s = 2 ms): take the newest vision state, or if none
came, the one-sample-ahead prediction recorded at the previous sample, as the initial
value; run T_d / T_s Ralston steps of eq. (1) from it (the prediction shown to the
operator); record one Ralston step from it (the one-sample-ahead prediction).
:func:`propagate_reference` is that straightforward method: T_d / T_s steps per sample,
25-50 ms of Python at T_d = 10 s (5000 steps), far over the 2 ms budget.

:class:`PodPropagator` gives the same predictions (to rounding) at a cost that does not
grow with the number of steps (except as its logarithm, on a packet):

- Between packets the model is autonomous, so the T_d-ahead prediction of the next sample
  is one Ralston step of the current one: each sample costs two steps (the prediction and
  the one-sample-ahead), whatever the delay.
- On a packet the T_d / T_s steps are replaced by the exact composition of the Ralston
  step map. Without force and moment (the propagated model has no contact mechanics,
  Sec. III-A) ω_z is constant and θ advances by T_s ω_z per step, and in complex numbers
  (p = x + iy, z = v_x' + i v_y', a = a_x + i a_y, E = e^{iσθ}, σ = +1 physical, −1
  printed reading of eq. (1)) one Ralston step is exactly

      θ ← θ + Δ,   z ← M z + B a conj(E),   p ← p + K E z + C a,

  with coefficients (Δ, M, B, K, C) that depend on ω_z and T_s only. Such maps are
  closed under composition, so the N = T_d / T_s steps are the N-th power of the one-step
  map, found by repeated squaring: ⌊log2 N⌋ squarings and popcount(N) − 1 compositions
  (at most 2 log2 N) of seven complex products each, then one application.

Simplification: the propagated model is force-free (F' = 0, M_z = 0), as in the paper;
a pod pushed during the delay is the local model's business (Sec. III-A).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.config import check_range
from lagless.errors import ConfigError
from lagless.systems.space.integrators import ralston_step
from lagless.systems.space.pod import PodParams, pod_dynamics

__all__ = [
    "CONTROL_STEP",
    "MAX_DELAY",
    "PaperLoopPropagator",
    "PodMeasurement",
    "PodPrediction",
    "PodPropagator",
    "delay_steps",
    "propagate",
    "propagate_reference",
]

FloatArray = npt.NDArray[np.float64]

CONTROL_STEP = 0.002
"""The local bilateral controller's sample time T_s, and the propagation step [s] (500 Hz)."""
_GRID_TOLERANCE = 1e-6
"""Fraction of a sample by which a call may come early and still count as on the grid."""
MAX_DELAY = 3600.0
"""The longest round-trip delay a propagator accepts [s]."""


def delay_steps(delay: float, step: float) -> int:
    """N = T_d / T_s: the Ralston steps that span ``delay`` [s] with ``step`` [s]; a delay that
    is not a whole number of steps is refused."""
    check_range("delay [s]", delay, 0.0, MAX_DELAY)
    check_range("step [s]", step, 0.0, 1.0, low_open=True)
    n = round(delay / step)
    if abs(n * step - delay) > 1e-9 * max(1.0, delay):
        raise ConfigError(
            f"delay={delay:g} s must be a whole number of steps of {step:g} s (nearest: {n * step:g} s)"
        )
    return n


def _values(x: npt.ArrayLike, what: str) -> list[float]:
    """``x`` as 6 finite floats, or a one-line ConfigError."""
    try:
        values = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{what} must be 6 numbers (x, y, θ, v_x', v_y', ω_z), got {x!r}") from None
    if values.shape != (6,):
        raise ConfigError(f"{what} must be 6 numbers (x, y, θ, v_x', v_y', ω_z), got shape {values.shape}")
    floats: list[float] = values.tolist()
    if not math.isfinite(sum(floats)):  # NaN and inf propagate into the sum
        raise ConfigError(f"{what} must be finite, got {floats}")
    return floats


def propagate_reference(x0: npt.ArrayLike, t_d: float, t_s: float, params: PodParams) -> FloatArray:
    """The straightforward propagation: T_d / T_s Ralston steps of eq. (1) (no force, no
    moment) from the state ``x0`` (6,) [SI], as the paper runs it every controller sample.

    t_d: round-trip delay T_d [s]; t_s: step T_s [s]
    """
    n = delay_steps(t_d, t_s)
    x = np.array(_values(x0, "initial state"))

    def f(state: FloatArray) -> FloatArray:
        return pod_dynamics(state, params)

    for _ in range(n):
        x = ralston_step(f, x, t_s)
    return x


# A pod state in complex form, (p, θ, z, ω_z): p = x + iy [m], θ [rad], z = v_x' + i v_y' [m/s],
# ω_z [rad/s]. Plain tuples (not NamedTuples) in the kernel below: it runs every sample.
_Pose = tuple[complex, float, complex, float]
# n Ralston steps of the force-free pod at a fixed ω_z (module docstring), (Δ, D, M, B, K, C):
# θ ← θ + Δ, z ← M z + B a conj(E), p ← p + K E z + C a, with E = e^{iσθ} and D = e^{iσΔ}.
_StepMap = tuple[float, complex, complex, complex, complex, complex]
_IDENTITY: _StepMap = (0.0, 1 + 0j, 1 + 0j, 0j, 0j, 0j)  # zero steps


def _pose(values: list[float]) -> _Pose:
    x, y, theta, vx, vy, omega = values
    return complex(x, y), theta, complex(vx, vy), omega


def _array(pose: _Pose) -> FloatArray:
    p, theta, z, omega = pose
    return np.array((p.real, p.imag, theta, z.real, z.imag, omega))


def _finite(pose: _Pose) -> bool:
    p, theta, z, _ = pose
    return math.isfinite(p.real + p.imag + theta + z.real + z.imag)  # NaN and inf propagate into the sum


def _one_step(omega: float, h: float, sigma: float) -> _StepMap:
    """One Ralston step (k1 at θ, k2 at θ + 2/3 h ω) of eq. (1) without force and moment, as
    a :data:`_StepMap`: the exact algebra of the Ralston formulas in complex form."""
    g = 2.0 / 3.0 * h  # where Ralston's second stage sits
    q = complex(math.cos(g * omega), sigma * math.sin(g * omega))  # e^{iσgω}: E at the second stage / E
    wh = h * omega
    return (
        wh,
        complex(math.cos(wh), sigma * math.sin(wh)),
        complex(1.0 - 0.5 * wh * wh, -wh),  # 1 − iωh − (ωh)²/2: the Coriolis terms, Ralston
        sigma * complex(0.25 * h + 0.75 * h * q.real, -0.5 * h * wh - 0.75 * h * q.imag),  # tilt into z
        0.25 * h + 0.75 * h * q * complex(1.0, -g * omega),  # z into p
        sigma * 0.5 * h * h * q,  # tilt into p
    )


def _then(first: _StepMap, second: _StepMap) -> _StepMap:
    """The map ``second`` after ``first``."""
    delta1, d1, m1, b1, k1, c1 = first
    delta2, d2, m2, b2, k2, c2 = second
    dk = d1 * k2
    return delta1 + delta2, d1 * d2, m2 * m1, m2 * b1 + b2 * d1.conjugate(), k1 + dk * m1, c1 + c2 + dk * b1


def _square(step: _StepMap) -> _StepMap:
    """``_then(step, step)``, with the shared products once."""
    delta, d, m, b, k, c = step
    dk = d * k
    return delta + delta, d * d, m * m, m * b + b * d.conjugate(), k + dk * m, c + c + dk * b


def _power(one: _StepMap, n: int) -> _StepMap:
    """``one`` applied ``n`` >= 0 times, by repeated squaring (powers of one map commute):
    ⌊log2 n⌋ squarings and popcount(n) − 1 compositions."""
    result: _StepMap | None = None
    base = one
    while True:
        if n & 1:
            result = base if result is None else _then(result, base)
        n >>= 1
        if not n:
            return _IDENTITY if result is None else result
        base = _square(base)


def _apply(step: _StepMap, pose: _Pose, a: complex, sigma: float) -> _Pose:
    delta, _, m, b, k, c = step
    p, theta, z, omega = pose
    e = complex(math.cos(theta), sigma * math.sin(theta))  # e^{iσθ}
    return p + k * e * z + c * a, theta + delta, m * z + b * a * e.conjugate(), omega


def _sigma(params: PodParams) -> float:
    return -1.0 if params.convention == "printed" else 1.0


def propagate(x0: npt.ArrayLike, t_d: float, t_s: float, params: PodParams) -> FloatArray:
    """The same as :func:`propagate_reference` (to rounding) in O(log(T_d / T_s)): the
    composed Ralston step map (module docstring) applied to ``x0`` (6,) [SI]."""
    n = delay_steps(t_d, t_s)
    pose = _pose(_values(x0, "initial state"))
    sigma = _sigma(params)
    step = _power(_one_step(pose[3], t_s, sigma), n)
    return _array(_apply(step, pose, complex(params.ax, params.ay), sigma))


def _samples_since(t: float, last: float | None, step: float) -> int:
    """Whole samples of ``step`` [s] from the last sample taken at ``last`` to ``t`` [s] (0 for
    the first). A caller at a higher rate (the 1 kHz haptic loop) gets 0 between samples and
    so advances the model every other call, on the samples' own grid. A non-finite ``t``, or
    one before ``last``, is a :class:`ConfigError`."""
    if not math.isfinite(t):
        raise ConfigError(f"sample time t must be finite, got {t!r}")
    if last is None:
        return 0
    steps = math.floor((t - last) / step + _GRID_TOLERANCE)
    if steps < 0:
        raise ConfigError(f"sample time t={t:g} s is before the last sample's {last:g} s")
    return steps


class PodMeasurement(NamedTuple):
    """A vision state of the pod."""

    time: float  # when the remote pod had this state (the frame's time stamp) [s]
    state: npt.ArrayLike  # (x, y, θ, v_x', v_y', ω_z) (6,) [m, m, rad, m/s, m/s, rad/s]


class PodPrediction(NamedTuple):
    """What the propagated model gives at one controller sample; states (6,) [SI]."""

    state: FloatArray  # the prediction T_d ahead of the initial value: the predicted present
    ahead: FloatArray  # the one-sample-ahead prediction: the next sample's initial value without a packet
    initial: FloatArray  # this sample's initial value: the new measurement, or the last sample's ``ahead``
    time: float  # the time ``state`` is for: measurement time + T_d + the samples since [s]
    fresh: bool  # this sample started from a new measurement


class PodPropagator:
    """The propagated model (Sec. III-A, III-C.3 of the space paper), one :meth:`update` per
    controller sample; it gives the predictions of the paper's loop (module docstring).

    params: the pod, eq. (1)
    delay: round-trip delay T_d [s], a whole number of steps; 0 shows the measurement
    step: controller sample time T_s, also the Ralston step [s]

    Cost. Per sample without a packet: two applications of the one-step map (one cos, one
    sin and a few complex products each) and three (6,) arrays, whatever the delay. Per
    sample with a packet, in addition: checking the measurement, the one-step map at its
    ω_z (two cos, two sin), and its N-th power (N = T_d / T_s) by repeated squaring:
    ⌊log2 N⌋ squarings and popcount(N) − 1 compositions of seven complex products each,
    12 at T_d = 0.5 s, 14 at 2 s, 16 at 10 s, 30 at the longest delay (MAX_DELAY, N = 1.8
    million), at most 2 log2 N in general. Nothing else grows with the delay. A call after
    missed samples adds one such power (of the samples missed).
    """

    def __init__(self, params: PodParams, delay: float, step: float = CONTROL_STEP) -> None:
        self.n_steps = delay_steps(delay, step)
        self.params = params
        self.delay = float(delay)
        self.step = float(step)
        self.ignored = 0
        """Measurements not newer than the newest one taken: ignored (arrived out of order)."""
        self._sigma = _sigma(params)
        self._a = complex(params.ax, params.ay)
        self._t: float | None = None  # the last sample's time [s]
        self._newest = -math.inf  # the newest measurement's time stamp [s]
        self._since = 0  # samples since the newest measurement
        self._one = _IDENTITY  # one Ralston step at the newest measurement's ω_z
        self._initial: _Pose | None = None
        self._prediction: _Pose | None = None
        self._ahead: _Pose | None = None
        self._last: PodPrediction | None = None

    @property
    def last(self) -> PodPrediction | None:
        """The last sample's prediction; None before the first measurement."""
        return self._last

    def update(
        self, t: float, measurement: PodMeasurement | npt.ArrayLike | None = None
    ) -> PodPrediction | None:
        """Advance to the controller sample at ``t`` [s], taking ``measurement`` if it is newer
        than the newest one taken, and return the prediction (None before the first one).

        measurement: a :class:`PodMeasurement`, or a bare state (6,) stamped ``t``, or None.
        The prediction advances by the whole samples elapsed since the last call (one, in a
        loop that calls every sample). A measurement that is not 6 finite numbers, or whose
        prediction is not finite, raises :class:`ConfigError` and leaves the propagator as it
        was (the next call catches up); one not newer than the newest is counted in
        :attr:`ignored`, and the sample goes on without it.
        """
        t = float(t)
        steps = _samples_since(t, self._t, self.step)
        taken = self._taken(t, measurement)
        restart = taken is not None and taken[0] > self._newest
        if taken is not None and restart:
            self._restart(*taken)
        else:
            if taken is not None:
                self.ignored += 1
            if steps > 0 and self._prediction is not None:
                self._advance(steps)
        if self._t is None or restart:
            self._t = t  # the samples' grid starts at the first call and at each measurement
        else:
            self._t += steps * self.step
        return self._last

    def _taken(
        self, t: float, measurement: PodMeasurement | npt.ArrayLike | None
    ) -> tuple[float, list[float]] | None:
        """(time stamp [s], state) of a well-formed measurement; ConfigError for a bad one."""
        if measurement is None:
            return None
        if isinstance(measurement, PodMeasurement):
            stamp = measurement.time
            if isinstance(stamp, bool) or not isinstance(stamp, int | float) or not math.isfinite(stamp):
                raise ConfigError(f"pod measurement time must be a finite number [s], got {stamp!r}")
            return float(stamp), _values(measurement.state, "pod measurement")
        return t, _values(measurement, "pod measurement")

    def _restart(self, stamp: float, values: list[float]) -> None:
        """Start the paper's loop again from a new measurement: N steps for the prediction,
        one for the one-sample-ahead."""
        pose = _pose(values)
        one = _one_step(pose[3], self.step, self._sigma)
        prediction = _apply(_power(one, self.n_steps), pose, self._a, self._sigma)
        ahead = _apply(one, pose, self._a, self._sigma)
        # simplification: no plausibility gate (largest speed, yaw rate) beyond a finite prediction
        if not (_finite(prediction) and _finite(ahead)):
            raise ConfigError(
                f"pod measurement {values} gives no finite prediction over {self.delay:g} s "
                f"(yaw rate too large for the step {self.step:g} s); ignored"
            )
        self._one, self._initial, self._prediction, self._ahead = one, pose, prediction, ahead
        self._newest, self._since = stamp, 0
        self._emit()

    def _advance(self, steps: int) -> None:
        """``steps`` samples without a measurement. The model is autonomous, so the prediction
        moves on by the same steps as the initial value (one each in the paper's loop)."""
        assert self._initial is not None and self._prediction is not None and self._ahead is not None
        if steps == 1:
            initial = self._ahead  # the paper: the recorded one-sample-ahead prediction
            prediction = _apply(self._one, self._prediction, self._a, self._sigma)
        else:
            jump = _power(self._one, steps)
            initial = _apply(jump, self._initial, self._a, self._sigma)
            prediction = _apply(jump, self._prediction, self._a, self._sigma)
        ahead = _apply(self._one, initial, self._a, self._sigma)
        if not (_finite(prediction) and _finite(ahead)):
            return  # safe fallback: hold the last prediction (unbounded growth over a long gap)
        self._initial, self._prediction, self._ahead = initial, prediction, ahead
        self._since += steps
        self._emit()

    def _emit(self) -> None:
        assert self._initial is not None and self._prediction is not None and self._ahead is not None
        self._last = PodPrediction(
            _array(self._prediction),
            _array(self._ahead),
            _array(self._initial),
            self._newest + self.delay + self._since * self.step,
            self._since == 0,
        )


class PaperLoopPropagator:
    """The paper's loop itself (Sec. III-C.3), with :class:`PodPropagator`'s interface: every
    sample, T_d / T_s Ralston steps of eq. (1) from the initial value (the new measurement,
    else the one-sample-ahead prediction recorded at the previous sample), and one step for
    the next one-sample-ahead. Its cost grows with the delay (about 1 ms per 100 steps in
    pure Python); it is the baseline ``lagless bench`` compares :class:`PodPropagator` with,
    selectable in the space scenarios (``link.propagation=paper_loop``).
    """

    def __init__(self, params: PodParams, delay: float, step: float = CONTROL_STEP) -> None:
        self.n_steps = delay_steps(delay, step)
        self.params = params
        self.delay = float(delay)
        self.step = float(step)
        self.ignored = 0
        self._t: float | None = None
        self._newest = -math.inf
        self._since = 0
        self._ahead: FloatArray | None = None
        self._last: PodPrediction | None = None

    @property
    def last(self) -> PodPrediction | None:
        """The last sample's prediction; None before the first measurement."""
        return self._last

    def _f(self, x: FloatArray) -> FloatArray:
        return pod_dynamics(x, self.params)

    def update(
        self, t: float, measurement: PodMeasurement | npt.ArrayLike | None = None
    ) -> PodPrediction | None:
        """As :meth:`PodPropagator.update`."""
        t = float(t)
        steps = _samples_since(t, self._t, self.step)
        taken = None
        if isinstance(measurement, PodMeasurement):
            taken = (float(measurement.time), _values(measurement.state, "pod measurement"))
        elif measurement is not None:
            taken = (t, _values(measurement, "pod measurement"))
        if taken is not None and taken[0] <= self._newest:
            self.ignored += 1
            taken = None
        if taken is not None:
            initial = np.array(taken[1])
            self._newest, self._since = taken[0], 0
            self._t = t
            self._emit(initial)
        elif steps > 0 and self._ahead is not None:
            initial = self._ahead
            for _ in range(steps - 1):  # samples missed: their one-sample-ahead chain
                initial = ralston_step(self._f, initial, self.step)
            self._since += steps
            self._t = (self._t if self._t is not None else t) + steps * self.step
            self._emit(initial)
        elif self._t is None:
            self._t = t
        return self._last

    def _emit(self, initial: FloatArray) -> None:
        prediction = propagate_reference(initial, self.delay, self.step, self.params)
        self._ahead = ralston_step(self._f, initial, self.step)
        self._last = PodPrediction(
            prediction,
            self._ahead,
            initial,
            self._newest + self.delay + self._since * self.step,
            self._since == 0,
        )
