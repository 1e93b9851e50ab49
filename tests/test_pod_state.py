"""Tests of the pod state estimators: the space-moving-objects paper's finite difference +
first-order Butterworth low-pass at 0.75 Hz (Sec. III-C.5), and the UKF on the pod model of
eq. (1). The truth is the model integrated here by scipy (DOP853, tight tolerances), with
the paper's floor tilt and its pushes (35-50 cm/s, 50-55° off the x axis, Sec. IV-A)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import UnscentedKalmanFilter
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal
from scipy.integrate import solve_ivp

from lagless.clock import TICK
from lagless.errors import ConfigError
from lagless.systems.space.estimator_check import PodTruth, compare_estimators
from lagless.systems.space.fiducial import FiducialParams, FiducialReading, FiducialTracker, wrap_angle
from lagless.systems.space.pod import PodParams, free_pod_dynamics, pod_dynamics
from lagless.systems.space.pod_state import (
    ButterworthParams,
    ButterworthVelocity,
    PodStateEstimate,
    PodStateEstimator,
    PodUKF,
    PodUKFParams,
    _SigmaBatchUKF,
    butterworth_coefficients,
    model_state,
)

POD = PodParams()  # m = 1.3 kg, I_zz = 0.0026 kg·m², a = (-0.035, 0.06) cm/s²
NOMINAL_DT = 33 * TICK


def _trajectory(
    speed: float, heading: float, yaw0: float, yaw_rate: float, duration: float
) -> tuple[np.ndarray, np.ndarray]:
    """Times (N,) [s] at 1 ms and states (N, 6) of a pod pushed at ``speed`` [m/s] toward
    ``heading`` [rad] in the world frame, then floating free under the floor tilt."""
    world = speed * np.array((math.cos(heading), math.sin(heading)))
    x0 = np.array((0.0, 0.0, yaw0, 0.0, 0.0, yaw_rate))

    # the body velocity whose world velocity (the model's own position rate) is ``world``
    def position_rate(vb: tuple[float, float]) -> np.ndarray:
        return pod_dynamics(np.array((0.0, 0.0, yaw0, vb[0], vb[1], 0.0)), POD)[:2]

    base = position_rate((0.0, 0.0))
    basis = np.column_stack((position_rate((1.0, 0.0)) - base, position_rate((0.0, 1.0)) - base))
    x0[3:5] = np.linalg.solve(basis, world)
    t = np.arange(round(duration / TICK) + 1) * TICK
    sol = solve_ivp(
        lambda _t, x: pod_dynamics(x, POD),
        (0.0, t[-1]),
        x0,
        t_eval=t,
        rtol=1e-10,
        atol=1e-12,
        method="DOP853",
    )
    assert sol.success
    return t, sol.y.T


def _truth(t: np.ndarray, states: np.ndarray) -> PodTruth:
    velocity = np.array([pod_dynamics(x, POD)[:2] for x in states])  # the model's own ẋ, ẏ
    return PodTruth(t, states[:, :2], states[:, 2], velocity)


def _readings(states: np.ndarray, params: FiducialParams, seed: int) -> list[FiducialReading | None]:
    k = [0]
    tracker = FiducialTracker(lambda: states[k[0], :3], params, np.random.default_rng(seed))
    out = []
    for i in range(0, len(states), params.period):
        k[0] = i
        out.append(tracker.sample(i * TICK))
    return out


def _pushed_pod(
    seed: int, duration: float = 6.0, yaw_rate: float | None = None
) -> tuple[PodTruth, list[FiducialReading | None]]:
    rng = np.random.default_rng(seed)
    speed = rng.uniform(0.35, 0.50)
    heading = math.radians(rng.uniform(50.0, 55.0))
    w = rng.uniform(-0.5, 0.5) if yaw_rate is None else yaw_rate
    t, states = _trajectory(speed, heading, rng.uniform(-math.pi, math.pi), w, duration)
    return _truth(t, states), _readings(states, FiducialParams(), seed + 1)


# --- the Butterworth filter ------------------------------------------------------------


def test_butterworth_is_minus_3_db_at_0_75_hz() -> None:
    b, a = butterworth_coefficients(NOMINAL_DT, 0.75)
    _, h = signal.freqz(b, a, worN=[0.0, 0.75, 7.5], fs=1.0 / NOMINAL_DT)
    gain_db = 20.0 * np.log10(np.abs(h))
    assert gain_db[0] == pytest.approx(0.0, abs=1e-9)
    assert gain_db[1] == pytest.approx(-3.01, abs=0.02)  # -3 dB: |H| = 1/√2 at the cut-off
    assert gain_db[2] < -19.0  # a decade above: first order, about -20 dB/decade
    # the same as scipy's first-order Butterworth design (bilinear) at the nominal rate, to
    # 0.1 dB up to twice the cut-off (above, the bilinear design's zero at Nyquist shows)
    bb, ab = signal.butter(1, 0.75, fs=1.0 / NOMINAL_DT)
    f = np.linspace(0.01, 1.5, 50)
    _, h_ours = signal.freqz(b, a, worN=f, fs=1.0 / NOMINAL_DT)
    _, h_scipy = signal.freqz(bb, ab, worN=f, fs=1.0 / NOMINAL_DT)
    assert np.max(np.abs(20 * np.log10(np.abs(h_ours) / np.abs(h_scipy)))) < 0.1


@settings(max_examples=50, deadline=None)
@given(dt=st.floats(0.001, 0.1), fraction=st.floats(0.01, 1.0))
def test_butterworth_discretisation_keeps_dc_and_cutoff(dt: float, fraction: float) -> None:
    """Exact DC gain for any interval; -3 dB at the cut-off to 0.04 dB while there are at
    least 20 readings per period of the cut-off (30 Hz and 0.75 Hz give 40)."""
    cutoff = fraction * 0.05 / dt
    b, a = butterworth_coefficients(dt, cutoff)
    _, h = signal.freqz(b, a, worN=[0.0, cutoff], fs=1.0 / dt)
    assert abs(h[0]) == pytest.approx(1.0, abs=1e-12)
    assert 20 * np.log10(abs(h[1])) == pytest.approx(-3.01, abs=0.04)


def _reading(t: float, x: float, y: float, yaw: float) -> FiducialReading:
    return FiducialReading(t, x, y, yaw, t)


def test_butterworth_velocity_is_minus_3_db_at_0_75_hz_end_to_end() -> None:
    """Finite difference and filter together, on a pod whose velocity is a sinusoid."""
    amplitude, f = 0.1, 0.75  # [m/s], [Hz]
    w = 2.0 * math.pi * f
    est = ButterworthVelocity()
    out = []
    for k in range(int(20.0 / NOMINAL_DT)):
        t = k * NOMINAL_DT
        x = amplitude / w * math.sin(w * t)  # velocity amplitude·cos(w t)
        out.append((t, est.update(_reading(t, x, 0.0, 0.0)).vx))
    tv = np.array(out)
    late = tv[tv[:, 0] > 10.0]  # past the transient
    # least-squares amplitude of the output at f
    basis = np.column_stack((np.cos(w * late[:, 0]), np.sin(w * late[:, 0])))
    coef = np.linalg.lstsq(basis, late[:, 1], rcond=None)[0]
    gain = math.hypot(*coef) / amplitude
    assert 20 * math.log10(gain) == pytest.approx(-3.01, abs=0.05)


def test_butterworth_steady_state_on_constant_velocity_with_irregular_intervals() -> None:
    rng = np.random.default_rng(0)
    v, w = np.array((0.44 * math.cos(0.9), 0.44 * math.sin(0.9))), 0.8
    est = ButterworthVelocity()
    t = 0.0
    for _ in range(300):
        t += rng.choice([0.033, 0.034, 0.066, 0.1])  # jitter and dropouts
        e = est.update(_reading(t, v[0] * t, v[1] * t, wrap_angle(3.0 + w * t)))
    assert e.valid
    assert e.vx == pytest.approx(v[0], abs=1e-9) and e.vy == pytest.approx(v[1], abs=1e-9)
    assert e.yaw_rate == pytest.approx(w, abs=1e-9)  # across many ±π crossings


def test_butterworth_is_valid_from_the_second_reading_and_restarts_after_a_long_gap() -> None:
    est = ButterworthVelocity(ButterworthParams(max_gap=0.5))
    assert not est.update(_reading(0.0, 0.0, 0.0, 0.0)).valid
    assert est.update(_reading(0.033, 0.01, 0.0, 0.0)).valid
    e = est.update(_reading(1.0, 0.1, 0.0, 0.0))  # a gap of 0.967 s > 0.5 s
    assert not e.valid and e.x == 0.1
    # the filter restarts at rest: the first difference enters through one filter step
    a = math.exp(-2 * math.pi * 0.75 * 0.033)
    assert est.update(_reading(1.033, 0.11, 0.0, 0.0)).vx == pytest.approx((1 - a) * 0.01 / 0.033)


def test_butterworth_can_start_at_the_first_difference() -> None:
    est = ButterworthVelocity(ButterworthParams(start_at_rest=False))
    est.update(_reading(0.0, 0.0, 0.0, 0.0))
    assert est.update(_reading(0.033, 0.01, 0.0, 0.0)).vx == pytest.approx(0.01 / 0.033)


# --- both estimators on a pushed pod ---------------------------------------------------

SEEDS = (11, 12, 13)


@pytest.fixture(scope="module")
def pushed_results() -> list[dict[str, float]]:
    results = []
    for seed in SEEDS:
        truth, readings = _pushed_pod(seed)
        results.append(compare_estimators(readings, truth))
    return results


def test_both_estimators_track_a_pushed_pod(pushed_results: list[dict[str, float]]) -> None:
    for m in pushed_results:
        assert m["samples"] > 130  # 5 s after convergence at 30 Hz, less the dropouts
        # the paper's method: positions are the raw readings (2 mm per axis: 2.8 mm in 2-D)
        assert m["butterworth_position_rmse"] < 0.004
        assert m["butterworth_velocity_rmse"] < 0.02  # measured about 0.013 m/s
        assert m["butterworth_yaw_rmse"] < 0.03
        assert m["ukf_position_rmse"] < 0.002  # measured about 1.2 mm
        assert m["ukf_velocity_rmse"] < 0.006  # measured about 0.0035 m/s
        assert m["ukf_yaw_rmse"] < 0.01


def test_ukf_velocity_is_better_than_the_butterworth(pushed_results: list[dict[str, float]]) -> None:
    for m in pushed_results:
        assert m["ukf_velocity_rmse"] < 0.6 * m["butterworth_velocity_rmse"]
        assert m["ukf_position_rmse"] < m["butterworth_position_rmse"]


@pytest.mark.parametrize("make", [ButterworthVelocity, PodUKF])
def test_yaw_wraparound_does_not_break_the_estimate(make: type) -> None:
    """A pod spinning at 2.5 rad/s crosses ±π every 2.5 s."""
    _, states = _trajectory(0.4, math.radians(52.0), 3.0, 2.5, 6.0)
    readings = _readings(states, FiducialParams(), seed=5)
    est: PodStateEstimator = make()
    yaw_err, rate_err, speed_err = [], [], []
    for r in readings:
        e = est.update(r)
        if r is None or not e.valid or r.t < 1.0:
            continue
        i = round(r.t / TICK)
        yaw_err.append(wrap_angle(e.yaw - states[i, 2]))
        rate_err.append(e.yaw_rate - states[i, 5])
        speed_err.append(np.linalg.norm(e.velocity - pod_dynamics(states[i], POD)[:2]))
    assert len(yaw_err) > 120
    assert np.sqrt(np.mean(np.square(yaw_err))) < 0.03
    assert np.sqrt(np.mean(np.square(rate_err))) < 0.3  # no 2π/dt spikes (190 rad/s)
    assert np.max(np.abs(rate_err)) < 1.0
    assert np.sqrt(np.mean(np.square(speed_err))) < 0.03


def test_ukf_predicts_across_a_dropout_burst() -> None:
    truth, readings = _pushed_pod(21)
    gapped = [None if r is not None and 3.0 < r.t < 3.5 else r for r in readings]
    ukf = PodUKF()
    for r in gapped:
        e = ukf.update(r)
        if r is not None and r.t > 3.5:
            break
    pos, _, vel = truth.at(np.array([e.t]))
    assert e.valid and ukf.restarts == 0
    assert np.linalg.norm(e.position - pos[0]) < 0.005
    assert np.linalg.norm(e.velocity - vel[0]) < 0.01


def test_ukf_restarts_after_a_gap_longer_than_max_gap() -> None:
    _, readings = _pushed_pod(22)
    ukf = PodUKF(PodUKFParams(max_gap=0.5))
    gapped = [None if r is not None and 2.0 < r.t < 3.0 else r for r in readings]
    seen = []
    for r in gapped:
        e = ukf.update(r)
        if r is not None:
            seen.append((r.t, e.valid))
    assert ukf.restarts == 1
    after = [valid for t, valid in seen if t >= 3.0]
    assert not after[0] and after[-1]  # invalid at the restart, valid again later


def test_ukf_recovers_from_a_push() -> None:
    """An unmodelled velocity change (the robot pushes the pod) reopens the covariance."""
    _, states = _trajectory(0.4, math.radians(52.0), 0.5, 0.2, 3.0)
    kick = states[-1].copy()
    kick[3:5] += (-0.5, 0.3)
    t2 = np.arange(1, 3001) * TICK
    sol = solve_ivp(
        lambda _t, x: pod_dynamics(x, POD), (0.0, t2[-1]), kick, t_eval=t2, rtol=1e-10, atol=1e-12
    )
    states = np.vstack((states, sol.y.T))
    readings = _readings(states, FiducialParams(dropout=0.0), seed=6)
    ukf = PodUKF()
    for r in readings:
        e = ukf.update(r)
        if r is not None and r.t >= 3.6:
            break
    true_velocity = pod_dynamics(states[round(e.t / TICK)], POD)[:2]
    assert ukf.covariance_resets >= 1
    assert np.linalg.norm(e.velocity - true_velocity) < 0.02


def test_model_state_matches_the_ukf_state() -> None:
    _, readings = _pushed_pod(23, duration=2.0)
    ukf = PodUKF()
    for r in readings:
        e = ukf.update(r)
    np.testing.assert_allclose(model_state(e, POD), ukf.state, atol=1e-12)


# --- bad input -------------------------------------------------------------------------


@pytest.mark.parametrize("make", [ButterworthVelocity, PodUKF])
def test_bad_readings_change_nothing(make: type) -> None:
    _, readings = _pushed_pod(31, duration=1.0)
    est: PodStateEstimator = make()
    for r in readings:
        good = est.update(r)
    last = next(r for r in reversed(readings) if r is not None)
    state = est.state.copy() if isinstance(est, PodUKF) else None
    bad = [
        None,
        last._replace(x=math.nan),
        last._replace(yaw=math.inf),
        last._replace(t=math.nan),
        last,  # the same time again
        last._replace(t=last.t - 0.033),  # out of order
    ]
    for r in bad:
        assert est.update(r) == good
    assert getattr(est, "rejected", 0) == len(bad) - 1
    if isinstance(est, PodUKF):
        np.testing.assert_array_equal(est.state, state)


@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0.001, 2.0),
            st.floats(allow_nan=True, allow_infinity=True, width=32),
            st.floats(-5.0, 5.0),
            st.floats(allow_nan=True, allow_infinity=True, width=32),
        ),
        min_size=1,
        max_size=30,
    )
)
def test_arbitrary_readings_never_crash_or_give_nan(rows: list[tuple[float, float, float, float]]) -> None:
    estimators: list[PodStateEstimator] = [ButterworthVelocity(), PodUKF()]
    t = 0.0
    for dt, x, y, yaw in rows:
        t += dt
        reading = FiducialReading(t, x, y, yaw, t)
        for est in estimators:
            e = est.update(reading)
            assert isinstance(e, PodStateEstimate)
            if e.valid:
                assert all(math.isfinite(v) for v in e[:7])
                assert -math.pi <= e.yaw < math.pi


def test_compare_estimators_rejects_bad_truth_and_settle() -> None:
    t = np.array([0.0, 1.0])
    with pytest.raises(ConfigError, match="increasing"):
        PodTruth(np.array([0.0, 0.0]), np.zeros((2, 2)), np.zeros(2), np.zeros((2, 2)))
    with pytest.raises(ConfigError, match="velocity"):
        PodTruth(t, np.zeros((2, 2)), np.zeros(2), np.zeros((3, 2)))
    with pytest.raises(ConfigError, match="position"):
        PodTruth(t, np.full((2, 2), math.nan), np.zeros(2), np.zeros((2, 2)))
    truth = PodTruth(t, np.zeros((2, 2)), np.zeros(2), np.zeros((2, 2)))
    with pytest.raises(ConfigError, match="settle"):
        compare_estimators([], truth, settle=-1.0)
    empty = compare_estimators([None, None], truth)
    assert empty["samples"] == 0 and math.isnan(empty["ukf_velocity_rmse"])


def test_compare_estimators_is_deterministic() -> None:
    truth, readings = _pushed_pod(41, duration=2.0)
    assert compare_estimators(readings, truth) == compare_estimators(readings, truth)


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ConfigError, match="cutoff"):
        ButterworthParams(cutoff=0.0)
    with pytest.raises(ConfigError, match="accel_noise"):
        PodUKFParams(accel_noise=-1.0)
    with pytest.raises(ConfigError, match="dt"):
        butterworth_coefficients(0.0, 0.75)
    tracker_params = FiducialParams(position_noise=0.004, yaw_noise=0.0)
    p = PodUKFParams.for_tracker(tracker_params, accel_noise=0.02)
    assert (p.position_noise, p.yaw_noise, p.accel_noise) == (0.004, 1e-6, 0.02)


# --- the sigma points propagated together equal filterpy's one-by-one loop ---------------


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.tuples(*(st.floats(-50.0, 50.0) for _ in range(6))), min_size=1, max_size=13),
    st.sampled_from(("physical", "printed")),
)
def test_free_pod_dynamics_is_pod_dynamics_row_by_row(rows: list[tuple[float, ...]], convention: str) -> None:
    pod = PodParams(convention=convention)
    states = np.array(rows)
    expected = np.array([pod_dynamics(x, pod) for x in states])
    np.testing.assert_allclose(free_pod_dynamics(states, pod), expected, rtol=1e-13, atol=1e-15)


def test_ukf_with_sigma_points_propagated_together_equals_filterpys_loop(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _, readings = _pushed_pod(11)

    def run() -> np.ndarray:
        ukf = PodUKF()
        out = []
        for r in readings:
            e = ukf.update(r)
            out.append((e.t, e.x, e.y, e.yaw, e.vx, e.vy, e.yaw_rate))
        return np.array(out)

    batched = run()
    monkeypatch.setattr(
        _SigmaBatchUKF, "compute_process_sigmas", UnscentedKalmanFilter.compute_process_sigmas
    )
    plain = run()
    assert np.isfinite(batched[-50:]).all()
    np.testing.assert_allclose(batched, plain, rtol=1e-9, atol=1e-12, equal_nan=True)


def test_the_ukf_assumes_the_tracker_noise_the_cad_declares() -> None:
    """``cad.tracker_noise`` scales the measurement noise the UKF assumes (the tracker's own is
    unchanged): a filter tuned to ×0.5 or ×2 the truth, for the mismatch study."""
    from lagless.config import apply_overrides
    from lagless.scenarios import get_scenario
    from lagless.systems.space.setup import make_estimator

    catching = get_scenario("catching")
    for factor in (0.5, 1.0, 2.0):
        config = apply_overrides(catching.default_config(), ["estimator=ukf", f"cad.tracker_noise={factor}"])
        setup = config.setup()
        ukf = make_estimator("ukf", setup)
        assert ukf.params.position_noise == pytest.approx(factor * setup.tracker.position_noise)
        assert ukf.params.yaw_noise == pytest.approx(factor * setup.tracker.yaw_noise)
        assert setup.tracker.position_noise == catching.default_config().setup().tracker.position_noise
