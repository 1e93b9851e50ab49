"""Tests of the fiducial tracker (the space-moving-objects paper's overhead camera with
reacTIVision, Sec. III-C.5): noise statistics, the Gilbert dropout chain, latency,
determinism by seed and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.clock import NAMED_RATES, TICK
from lagless.errors import ConfigError
from lagless.systems.space.fiducial import FiducialParams, FiducialReading, FiducialTracker, wrap_angle

POSE = (0.4, -0.25, 0.7)


def _run(
    params: FiducialParams, seed: int, frames: int, pose: tuple[float, float, float] = POSE
) -> list[FiducialReading | None]:
    tracker = FiducialTracker(lambda: pose, params, np.random.default_rng(seed))
    period = params.period * TICK
    return [tracker.sample(k * period) for k in range(frames)]


def _runs_of_losses(readings: list[FiducialReading | None]) -> list[int]:
    lengths, run = [], 0
    for r in readings:
        if r is None:
            run += 1
        elif run:
            lengths.append(run)
            run = 0
    return lengths


def test_default_rate_is_the_named_fiducial_rate() -> None:
    p = FiducialParams()
    assert p.period == NAMED_RATES["fiducial"].period == 33
    assert p.rate.hz == pytest.approx(30.3, abs=0.01)


def test_noise_statistics_match_the_parameters() -> None:
    params = FiducialParams(position_noise=0.003, yaw_noise=0.015, dropout=0.0, latency=0.0)
    readings = _run(params, seed=1, frames=20_000)
    assert all(r is not None for r in readings)
    a = np.array([(r.x, r.y, r.yaw) for r in readings if r is not None])
    err = a - np.array(POSE)
    n = len(a)
    for i, std in enumerate((0.003, 0.003, 0.015)):
        assert abs(err[:, i].mean()) < 4 * std / math.sqrt(n)  # zero mean
        assert err[:, i].std() == pytest.approx(std, rel=0.03)  # 3 % is > 4 sigma of the std estimate
    assert abs(np.corrcoef(err[:, 0], err[:, 1])[0, 1]) < 0.03  # independent axes


def test_yaw_is_wrapped_and_its_noise_is_unbiased_across_pi() -> None:
    params = FiducialParams(yaw_noise=0.05, dropout=0.0, latency=0.0)
    readings = _run(params, seed=2, frames=5_000, pose=(0.0, 0.0, math.pi - 0.01))
    yaw = np.array([r.yaw for r in readings if r is not None])
    assert len(yaw) == 5_000
    assert np.all((yaw >= -math.pi) & (yaw < math.pi))
    assert np.any(yaw < 0) and np.any(yaw > 0)  # the noise crosses ±π
    err = np.array([wrap_angle(y - (math.pi - 0.01)) for y in yaw])
    assert abs(err.mean()) < 4 * 0.05 / math.sqrt(len(err))
    assert err.std() == pytest.approx(0.05, rel=0.05)


@pytest.mark.parametrize(("dropout", "burst"), [(0.1, 3.0), (0.3, 1.5), (0.05, 1.0)])
def test_dropout_rate_and_burst_length_match_the_parameters(dropout: float, burst: float) -> None:
    params = FiducialParams(dropout=dropout, burst_length=burst, latency=0.0)
    readings = _run(params, seed=3, frames=60_000)
    lost = sum(r is None for r in readings) / len(readings)
    runs = _runs_of_losses(readings)
    assert lost == pytest.approx(dropout, abs=0.01)
    assert np.mean(runs) == pytest.approx(burst, rel=0.05)


def test_no_dropout_loses_nothing() -> None:
    readings = _run(FiducialParams(dropout=0.0, latency=0.0), seed=4, frames=3_000)
    assert all(r is not None for r in readings)


def test_same_seed_same_readings_and_another_seed_others() -> None:
    params = FiducialParams(dropout=0.2, burst_length=2.0)
    a, b, c = _run(params, 7, 500), _run(params, 7, 500), _run(params, 8, 500)
    assert a == b
    assert a != c


def test_dropouts_do_not_shift_the_noise_of_kept_frames() -> None:
    clean = _run(FiducialParams(dropout=0.0, latency=0.0), 9, 2_000)
    lossy = _run(FiducialParams(dropout=0.3, burst_length=2.0, latency=0.0), 9, 2_000)
    kept = [(c, r) for c, r in zip(clean, lossy, strict=True) if r is not None]
    assert 0.6 * len(clean) < len(kept) < 0.8 * len(clean)
    assert all(c == r for c, r in kept)


def test_latency_delays_readings_by_whole_frames_and_keeps_capture_time() -> None:
    params = FiducialParams(dropout=0.0, latency=0.05)  # 0.05 s: out at the 2nd frame after capture
    tracker = FiducialTracker(lambda: POSE, params, np.random.default_rng(0))
    period = params.period * TICK
    out = [tracker.sample(k * period) for k in range(10)]
    assert out[0] is None and out[1] is None  # nothing is out yet
    for k in range(2, 10):
        r = out[k]
        assert r is not None
        assert r.t == pytest.approx((k - 2) * period)
        assert r.t_out == pytest.approx(k * period)
        assert r.t_out - r.t >= params.latency


def test_pose_is_read_at_capture_time() -> None:
    t_now = [0.0]
    params = FiducialParams(position_noise=0.0, yaw_noise=0.0, dropout=0.0, latency=0.07)
    tracker = FiducialTracker(lambda: (t_now[0], 2.0 * t_now[0], 0.0), params, np.random.default_rng(0))
    for k in range(20):
        t_now[0] = k * 0.033
        r = tracker.sample(t_now[0])
        if r is not None:
            assert r.x == pytest.approx(r.t) and r.y == pytest.approx(2.0 * r.t)


def test_a_pose_that_is_not_finite_is_a_lost_frame() -> None:
    tracker = FiducialTracker(
        lambda: (math.nan, 0.0, 0.0), FiducialParams(latency=0.0), np.random.default_rng(0)
    )
    assert all(tracker.sample(k * 0.033) is None for k in range(10))
    assert tracker.dropped == tracker.frames == 10


def test_reset_forgets_frames_in_flight() -> None:
    params = FiducialParams(dropout=0.0, latency=0.05)
    tracker = FiducialTracker(lambda: POSE, params, np.random.default_rng(0))
    for k in range(3):
        tracker.sample(k * 0.033)
    tracker.reset()
    assert tracker.sample(0.1) is None and tracker.frames == 1


def test_bad_configuration_is_refused_in_one_line() -> None:
    with pytest.raises(ConfigError, match="burst_length"):
        FiducialParams(dropout=0.8, burst_length=2.0)  # needs >= 0.8 / 0.2 = 4 frames
    with pytest.raises(ConfigError, match="position_noise"):
        FiducialParams(position_noise=-0.001)
    with pytest.raises(ConfigError, match="period"):
        FiducialParams(period=0)
    with pytest.raises(ConfigError, match="rng"):
        FiducialTracker(lambda: POSE, FiducialParams(), np.random.RandomState(0))  # type: ignore[arg-type]
    tracker = FiducialTracker(lambda: (1.0, 2.0), FiducialParams(dropout=0.0), np.random.default_rng(0))  # type: ignore[arg-type,return-value]
    with pytest.raises(ConfigError, match="3 numbers"):
        tracker.sample(0.0)
    with pytest.raises(ConfigError, match="finite"):
        tracker.sample(math.nan)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    position_noise=st.floats(0.0, 0.1),
    yaw_noise=st.floats(0.0, 0.5),
    dropout=st.floats(0.0, 0.5),
    latency=st.floats(0.0, 0.3),
    yaw=st.floats(-100.0, 100.0),
)
def test_readings_are_finite_wrapped_and_ordered(
    seed: int, position_noise: float, yaw_noise: float, dropout: float, latency: float, yaw: float
) -> None:
    params = FiducialParams(
        position_noise=position_noise, yaw_noise=yaw_noise, dropout=dropout, burst_length=2.0, latency=latency
    )
    readings = [r for r in _run(params, seed, 200, pose=(0.1, 0.2, yaw)) if r is not None]
    assert all(isinstance(r, FiducialReading) for r in readings)
    assert all(math.isfinite(v) for r in readings for v in r)
    assert all(-math.pi <= r.yaw < math.pi for r in readings)
    times = [r.t for r in readings]
    assert times == sorted(times) and len(set(times)) == len(times)
