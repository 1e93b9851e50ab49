import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.errors import ConfigError
from lagless.systems.space.integrators import ralston_step
from lagless.systems.space.pod import PodParams, pod_dynamics
from lagless.systems.space.propagation import (
    CONTROL_STEP,
    PaperLoopPropagator,
    PodMeasurement,
    PodPropagator,
    delay_steps,
    propagate,
    propagate_reference,
)

STEP = CONTROL_STEP  # T_s = 2 ms, 500 Hz
PHYSICAL = PodParams()
PRINTED = PodParams(convention="printed")
NOISE = np.array((1e-3, 1e-3, 0.01, 2e-3, 2e-3, 0.02))  # vision noise [SI]


def truth(t):
    """A drifting, spinning pod (1 rad/s, 5 cm/s) [SI] at ``t`` [s]: ω constant, world velocity
    constant plus the tilt."""
    a = np.array((PHYSICAL.ax, PHYSICAL.ay))
    theta = 0.2 + 1.0 * t
    u = np.array((0.05, -0.02)) + a * t
    p = np.array((0.1, 0.2)) + np.array((0.05, -0.02)) * t + 0.5 * a * t**2
    c, s = math.cos(theta), math.sin(theta)
    return np.array((p[0], p[1], theta, c * u[0] + s * u[1], -s * u[0] + c * u[1], 1.0))


def vision_stream(samples, seed, first=3):
    """Per controller sample, the vision packet (30 Hz, noisy) that arrives in it, or None;
    the first packet arrives at sample ``first``."""
    rng = np.random.default_rng(seed)
    stream = [None] * samples
    j = 0
    while (k := first + math.ceil(j / 30.0 / STEP - 1e-9)) < samples:
        stamp = k * STEP
        stream[k] = PodMeasurement(stamp, truth(stamp) + rng.normal(0.0, NOISE))
        j += 1
    return stream


def paper_loop(params, delay, stream):
    """The propagated model as Sec. III-C.3 describes it, one controller sample at a time:
    the initial value is the new vision state, or if none came, the one-sample-ahead
    prediction recorded at the previous sample; T_d / T_s Ralston iterations of eq. (1) from
    it give the prediction; one Ralston step from it is recorded as the one-sample-ahead."""

    def f(x):
        return pod_dynamics(x, params)

    ahead = None
    out = []
    for packet in stream:
        if packet is not None:
            initial = np.asarray(packet.state, dtype=float)
        elif ahead is not None:
            initial = ahead
        else:
            out.append(None)
            continue
        prediction = propagate_reference(initial, delay, STEP, params)
        ahead = ralston_step(f, initial, STEP)
        out.append((prediction, ahead, initial))
    return out


def run_fast(propagator, stream):
    return [propagator.update(k * STEP, packet) for k, packet in enumerate(stream)]


# --- the efficient propagator gives the paper's predictions -------------------------------


@pytest.mark.parametrize(("delay", "samples"), [(0.5, 400), (1.0, 300), (2.0, 200), (10.0, 100)])
def test_propagator_equals_the_papers_loop(delay, samples):
    stream = vision_stream(samples, seed=int(delay * 10))
    assert sum(p is not None for p in stream) >= 6
    reference = paper_loop(PHYSICAL, delay, stream)
    fast = run_fast(PodPropagator(PHYSICAL, delay, STEP), stream)
    worst = 0.0
    for ref, got in zip(reference, fast, strict=True):
        assert (ref is None) == (got is None)
        if ref is None:
            continue
        for want, have in zip(ref, (got.state, got.ahead, got.initial), strict=True):
            worst = max(worst, float(np.max(np.abs(want - have))))
    assert worst <= 1e-9


@pytest.mark.parametrize("delay", [0.0, 0.5, 2.0])
def test_the_paper_loop_class_is_the_papers_loop_and_equals_the_propagator(delay):
    """The baseline class gives the oracle's predictions, and the fast propagator equals it,
    also with samples missed and with a caller at twice the sample rate."""
    stream = vision_stream(150, seed=7)
    reference = paper_loop(PHYSICAL, delay, stream)
    slow = run_fast(PaperLoopPropagator(PHYSICAL, delay, STEP), stream)
    for ref, got in zip(reference, slow, strict=True):
        assert (ref is None) == (got is None)
        if ref is not None:
            np.testing.assert_allclose(got.state, ref[0], rtol=0, atol=1e-12)
    fast, loop = PodPropagator(PHYSICAL, delay, STEP), PaperLoopPropagator(PHYSICAL, delay, STEP)
    for k in [*range(0, 40), *range(45, 150, 3)]:  # every sample, then every third
        for t in (k * STEP, k * STEP + STEP / 2):
            a, b = (
                fast.update(t, stream[k] if t == k * STEP else None),
                loop.update(t, stream[k] if t == k * STEP else None),
            )
            assert (a is None) == (b is None)
            if a is not None:
                np.testing.assert_allclose(a.state, b.state, rtol=0, atol=1e-9)
                assert a.time == pytest.approx(b.time, abs=1e-12)


def test_propagator_equals_the_papers_loop_in_the_printed_reading():
    stream = vision_stream(200, seed=5)
    reference = paper_loop(PRINTED, 1.0, stream)
    fast = run_fast(PodPropagator(PRINTED, 1.0, STEP), stream)
    for ref, got in zip(reference[3:], fast[3:], strict=True):
        np.testing.assert_allclose(got.state, ref[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.ahead, ref[1], rtol=0, atol=1e-9)


@given(
    x=st.tuples(*[st.floats(-3.0, 3.0)] * 5, st.floats(-5.0, 5.0)).map(np.array),
    n=st.integers(0, 150),
    printed=st.booleans(),
)
@settings(max_examples=40, deadline=None)
def test_composed_steps_equal_the_step_by_step_loop(x, n, printed):
    params = PodParams(ax=0.01, ay=-0.02, convention="printed" if printed else "physical")
    np.testing.assert_allclose(
        propagate(x, n * STEP, STEP, params),
        propagate_reference(x, n * STEP, STEP, params),
        rtol=0,
        atol=1e-9,
    )


def test_one_step_delay_is_one_ralston_step():
    x = truth(0.3)
    expected = ralston_step(lambda s: pod_dynamics(s, PHYSICAL), x, STEP)
    np.testing.assert_allclose(propagate(x, STEP, STEP, PHYSICAL), expected, rtol=0, atol=1e-15)
    prediction = PodPropagator(PHYSICAL, STEP, STEP).update(0.0, x)
    np.testing.assert_allclose(prediction.state, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(prediction.ahead, expected, rtol=0, atol=1e-15)


def test_propagation_follows_the_analytic_parabola():
    # no spin: the pod's motion is a parabola, which Ralston's method integrates exactly
    x = truth(0.0)
    x[5] = 0.0
    prediction = propagate(x, 2.0, STEP, PHYSICAL)
    a = np.array((PHYSICAL.ax, PHYSICAL.ay))
    c, s = math.cos(x[2]), math.sin(x[2])
    u0 = np.array((c * x[3] - s * x[4], s * x[3] + c * x[4]))
    np.testing.assert_allclose(prediction[:2], x[:2] + 2.0 * u0 + 2.0 * a, rtol=0, atol=1e-12)
    np.testing.assert_allclose(prediction[2], x[2], rtol=0, atol=0)


# --- behaviour between packets --------------------------------------------------------------


def test_between_packets_the_one_sample_ahead_is_the_next_initial_value():
    delay = 0.5
    stream = vision_stream(120, seed=1)
    fast = run_fast(PodPropagator(PHYSICAL, delay, STEP), stream)

    def f(x):
        return pod_dynamics(x, PHYSICAL)

    for k in range(3, len(stream)):
        got, before, packet = fast[k], fast[k - 1], stream[k]
        if packet is not None:
            assert got.fresh
            np.testing.assert_array_equal(got.initial, packet.state)
            assert got.time == pytest.approx(packet.time + delay)
            last_packet = packet
            since = 0
            continue
        since += 1
        assert not got.fresh
        np.testing.assert_array_equal(got.initial, before.ahead)  # the paper's initial value
        np.testing.assert_allclose(got.ahead, ralston_step(f, got.initial, STEP), rtol=0, atol=1e-15)
        # the model is autonomous: the delayed prediction advances by one step per sample
        np.testing.assert_allclose(got.state, ralston_step(f, before.state, STEP), rtol=0, atol=1e-13)
        assert got.time == pytest.approx(last_packet.time + delay + since * STEP)


def test_missed_samples_are_caught_up():
    stream = vision_stream(60, seed=2)
    every = run_fast(PodPropagator(PHYSICAL, 1.0, STEP), stream)
    skipping = PodPropagator(PHYSICAL, 1.0, STEP)
    for k in (3, 4, 9, 20):  # a packet at 3, then no calls in between
        got = skipping.update(k * STEP, stream[k])
        np.testing.assert_allclose(got.state, every[k].state, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.initial, every[k].initial, rtol=0, atol=1e-12)
    assert skipping.update(20 * STEP) is skipping.last  # the same sample again: no change


def test_a_caller_at_twice_the_rate_advances_on_the_samples_grid():
    """The 1 kHz haptic loop calls every 1 ms: the model moves on every other call, and each
    sample's prediction is the one of a 500 Hz caller."""
    stream = vision_stream(60, seed=4)
    every = run_fast(PodPropagator(PHYSICAL, 1.0, STEP), stream)
    fast = PodPropagator(PHYSICAL, 1.0, STEP)
    for k in range(60):
        got = fast.update(k * STEP, stream[k])
        between = fast.update(k * STEP + STEP / 2)  # the haptic tick in between: no step
        if every[k] is None:
            assert got is None and between is None
            continue
        np.testing.assert_allclose(got.state, every[k].state, rtol=0, atol=1e-12)
        assert between is got


def test_delay_zero_shows_the_measurement():
    stream = vision_stream(60, seed=3)
    for got, packet in zip(run_fast(PodPropagator(PHYSICAL, 0.0, STEP), stream)[3:], stream[3:], strict=True):
        np.testing.assert_array_equal(got.state, got.initial)
        if packet is not None:
            np.testing.assert_array_equal(got.state, packet.state)


def test_determinism():
    first = run_fast(PodPropagator(PHYSICAL, 2.0, STEP), vision_stream(150, seed=4))
    second = run_fast(PodPropagator(PHYSICAL, 2.0, STEP), vision_stream(150, seed=4))
    for a, b in zip(first, second, strict=True):
        if a is None:
            assert b is None
            continue
        for x, y in zip(a[:3], b[:3], strict=True):
            np.testing.assert_array_equal(x, y)
        assert a[3:] == b[3:]


# --- bad input ----------------------------------------------------------------------------


def twin_runs(bad, at=10, retry_same_sample=True):
    """A propagator fed ``bad`` at sample ``at`` beside one that never saw it."""
    stream = vision_stream(40, seed=6)
    clean, hit = PodPropagator(PHYSICAL, 1.0, STEP), PodPropagator(PHYSICAL, 1.0, STEP)
    out = []
    for k, packet in enumerate(stream):
        expected = clean.update(k * STEP, packet)
        if k == at:
            with pytest.raises(ConfigError):
                hit.update(k * STEP, bad)
            if not retry_same_sample:
                continue
        got = hit.update(k * STEP, packet)
        assert (expected is None) == (got is None)
        if expected is not None:
            out.append((expected, got))
    assert len(out) > 20
    return out, hit


@pytest.mark.parametrize(
    "bad",
    [
        np.array((0.0, 0.0, math.nan, 0.0, 0.0, 0.0)),
        np.array((0.0, 0.0, 0.0, math.inf, 0.0, 0.0)),
        np.zeros(5),
        np.zeros((2, 3)),
        ["a"] * 6,
        PodMeasurement(math.nan, np.zeros(6)),
        PodMeasurement(1.0, np.zeros(7)),
        np.array((0.0, 0.0, 0.0, 0.0, 0.0, 1e6)),  # a yaw rate that gives no finite prediction
    ],
)
def test_a_bad_measurement_is_refused_and_changes_nothing(bad):
    pairs, _ = twin_runs(bad)
    for expected, got in pairs:
        for x, y in zip(expected[:3], got[:3], strict=True):
            np.testing.assert_array_equal(x, y)


def test_after_a_refused_call_the_next_sample_catches_up():
    pairs, _ = twin_runs(np.zeros(4), retry_same_sample=False)
    for expected, got in pairs:
        np.testing.assert_allclose(got.state, expected.state, rtol=0, atol=1e-12)


@given(shape=st.lists(st.integers(0, 7), min_size=0, max_size=3).filter(lambda s: s != [6]))
@settings(max_examples=20, deadline=None)
def test_any_wrong_shape_is_a_config_error(shape):
    propagator = PodPropagator(PHYSICAL, 0.5, STEP)
    with pytest.raises(ConfigError, match="6 numbers"):
        propagator.update(0.0, np.zeros(shape))
    assert propagator.last is None


def test_out_of_order_measurements_are_ignored():
    stream = vision_stream(60, seed=7)
    clean, late = PodPropagator(PHYSICAL, 1.0, STEP), PodPropagator(PHYSICAL, 1.0, STEP)
    for k, packet in enumerate(stream):
        expected = clean.update(k * STEP, packet)
        if k == 30:  # an older frame arrives after a newer one; then one with the newest stamp again
            got = late.update(k * STEP, PodMeasurement(stream[20].time, truth(0.0)))
        elif k == 31:
            got = late.update(k * STEP, PodMeasurement(stream[20].time, truth(0.0)))
        else:
            got = late.update(k * STEP, packet)
        if expected is not None:
            np.testing.assert_array_equal(got.state, expected.state)
    assert late.ignored == 2 and clean.ignored == 0


def test_no_prediction_before_the_first_measurement():
    propagator = PodPropagator(PHYSICAL, 1.0, STEP)
    assert propagator.update(0.0) is None
    assert propagator.update(STEP) is None
    assert propagator.update(2 * STEP, truth(0.0)).fresh


def test_bad_construction_and_time():
    with pytest.raises(ConfigError, match="whole number of steps"):
        PodPropagator(PHYSICAL, 0.003, STEP)
    with pytest.raises(ConfigError):
        PodPropagator(PHYSICAL, -1.0, STEP)
    with pytest.raises(ConfigError):
        PodPropagator(PHYSICAL, 1.0, 0.0)
    assert delay_steps(10.0, STEP) == 5000
    propagator = PodPropagator(PHYSICAL, 1.0, STEP)
    propagator.update(1.0, truth(0.0))
    with pytest.raises(ConfigError, match="before"):
        propagator.update(0.5)
    with pytest.raises(ConfigError, match="finite"):
        propagator.update(math.nan)
    with pytest.raises(ConfigError, match="6 numbers"):
        propagate_reference(np.zeros(3), 1.0, STEP, PHYSICAL)
