"""Tests of the point-cloud system's update controllers (Sec. III-F of the point-cloud paper:
eqs. (4), (8), (9) and the 500 ms parameter blend) and of its force protection (Sec. IV:
eq. (13) and the model shift)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.errors import ConfigError
from lagless.systems.pointcloud.blend import ParameterBlend, Properties
from lagless.systems.pointcloud.force_protection import (
    ModelShift,
    ModelShiftParams,
    position_error_case,
    protect_velocity,
)
from lagless.systems.pointcloud.jnd import JndTrigger
from lagless.systems.pointcloud.transmission import GeometryRateLimiter, geometry_rate_hz, transmission_mode

# --- eq. (9): the JND trigger -------------------------------------------------------------


def test_jnd_defaults_compare_with_the_initial_values() -> None:
    trigger = JndTrigger()
    assert (trigger.k_jnd, trigger.mu_jnd) == (0.23, 0.10)
    assert trigger.last_sent == (2000.0, 0.15)
    assert not trigger.should_send(2000.0, 0.15)
    assert trigger.should_send(1410.0, 0.15)  # object 1 of Tab. II: |1410 - 2000| / 1410 = 42 %


def test_jnd_threshold_is_exact_and_strict_relative_to_the_new_value() -> None:
    trigger = JndTrigger(k0=77.0, mu0=9.0)
    assert not trigger.should_send(100.0, 9.0)  # |100 - 77| / 100 = 0.23: not more than Δk
    assert trigger.should_send(100.001, 9.0)
    assert not trigger.should_send(99.999, 9.0)  # 22.999 / 99.999 < 0.23
    assert trigger.should_send(62.5, 9.0)  # 14.5 / 62.5 = 0.232: a decrease counts too
    assert not trigger.should_send(77.0, 10.0)  # |10 - 9| / 10 = 0.10: not more than Δµ
    assert trigger.should_send(77.0, 10.001)
    # eq. (9) divides by the new value: +23 % of the *last* value is less than 23 % of the new
    trigger = JndTrigger(k0=100.0, mu0=1.0)
    assert not trigger.should_send(123.0, 1.0)  # 23 / 123 = 18.7 %
    assert trigger.should_send(77.0, 1.0)  # 23 / 77 = 29.9 %


def test_jnd_is_relative_to_the_last_sent_values() -> None:
    trigger = JndTrigger(k0=1000.0, mu0=0.2)
    k = 1000.0
    sends = []
    for _ in range(20):  # a slow drift of +5 % per estimate, never sent until it adds up
        k *= 1.05
        if trigger.should_send(k, 0.2):
            trigger.sent(k, 0.2)
            sends.append(k)
    assert len(sends) >= 2
    previous = 1000.0
    for value in sends:
        assert abs(value - previous) / value > 0.23
        assert abs(value / 1.05 - previous) / (value / 1.05) <= 0.23  # not one estimate earlier
        previous = value
    assert trigger.last_sent == (sends[-1], 0.2)


def test_jnd_zero_friction_and_invalid_estimates() -> None:
    trigger = JndTrigger(k0=1000.0, mu0=0.0)
    assert not trigger.should_send(1000.0, 0.0)
    assert trigger.should_send(1000.0, 0.01)
    trigger.sent(1000.0, 0.2)
    assert trigger.should_send(1000.0, 0.0)  # a change to 0 is infinitely large
    for k, mu in ((math.nan, 0.2), (0.0, 0.2), (-5.0, 0.2), (1000.0, -0.1), (math.inf, 0.2)):
        assert not trigger.should_send(k, mu)
    with pytest.raises(ConfigError, match="stiffness"):
        trigger.sent(0.0, 0.2)
    with pytest.raises(ConfigError, match="k_jnd"):
        JndTrigger(k_jnd=-0.1)


# --- eq. (8) and eq. (4): transmission mode and geometry rate --------------------------------


def test_transmission_mode_eq8() -> None:
    assert transmission_mode(0.0) == "geometry"
    assert transmission_mode(0.299) == "geometry"
    assert transmission_mode(0.3) == "properties"  # |f_s| >= f_thres: contact
    assert transmission_mode(5.0) == "properties"
    assert transmission_mode(-0.1) == "geometry"
    assert transmission_mode(math.nan) == "properties"
    assert transmission_mode(0.5, f_thres=1.0) == "geometry"


def test_geometry_rate_eq4() -> None:
    assert geometry_rate_hz(0.0) == 2.0
    assert geometry_rate_hz(0.05) == pytest.approx(7.0)  # the paper's example: 5 cm/s -> 7 Hz
    assert geometry_rate_hz(0.1) == pytest.approx(12.0)
    assert geometry_rate_hz(0.23) == pytest.approx(25.0)
    assert geometry_rate_hz(1.0) == 25.0
    assert geometry_rate_hz(math.inf) == 25.0
    assert geometry_rate_hz(math.nan) == 2.0


def _due_ticks(limiter: GeometryRateLimiter, speed: float, ticks: int) -> list[int]:
    due = []
    for tick in range(ticks):
        if limiter.is_due(tick, speed):
            limiter.sent(tick)
            due.append(tick)
    return due


def test_geometry_rate_limiter_intervals() -> None:
    assert _due_ticks(GeometryRateLimiter(), 0.0, 1501) == [0, 500, 1000, 1500]  # 2 Hz
    assert _due_ticks(GeometryRateLimiter(), 1.0, 121) == [0, 40, 80, 120]  # 25 Hz
    limiter = GeometryRateLimiter()
    assert limiter.interval_ticks(0.1) == 83  # 12 Hz: 83.3 ms to the nearest tick
    assert limiter.interval_ticks(0.05) == 143  # 7 Hz


def test_geometry_rate_limiter_follows_the_current_speed() -> None:
    limiter = GeometryRateLimiter()
    limiter.sent(0)
    assert not limiter.is_due(100, 0.0)
    assert limiter.is_due(100, 1.0)  # sped up: the 40-tick interval has passed
    assert not limiter.is_due(100, 0.0)  # asking does not send
    limiter.sent(100)
    assert limiter.last_sent == 100
    with pytest.raises(ConfigError, match="before"):
        limiter.is_due(99, 0.0)
    limiter.reset()
    assert limiter.is_due(0, 0.0)


# --- the master's 500 ms blend ----------------------------------------------------------------


def test_blend_single_update() -> None:
    blend = ParameterBlend()
    assert blend.value(0.0) == (2000.0, 0.15)
    assert blend.receive(1.0, 1000.0, 0.35)
    assert blend.value(1.0) == (2000.0, 0.15)  # no step at receive
    assert blend.value(1.25) == (pytest.approx(1500.0), pytest.approx(0.25))  # linear
    assert blend.blending(1.4999) and not blend.blending(1.5)
    assert blend.value(1.5) == (1000.0, 0.35)  # exactly the target after 500 ms
    assert blend.value(10.0) == (1000.0, 0.35)
    values = [blend.value(1.0 + i * 1e-3) for i in range(501)]
    ks, mus = [v.k for v in values], [v.mu for v in values]
    assert (np.diff(ks) <= 0).all() and (np.diff(mus) >= 0).all()


def test_blend_overlap_restarts_from_the_blended_value() -> None:
    blend = ParameterBlend(k0=1000.0, mu0=0.1)
    blend.receive(0.0, 2000.0, 0.1)
    blend.receive(0.25, 500.0, 0.3)  # updating overlap, halfway: applied k is 1500
    assert blend.value(0.25) == (pytest.approx(1500.0), pytest.approx(0.1))
    assert blend.value(0.5) == (pytest.approx(1000.0), pytest.approx(0.2))
    assert blend.value(0.7) != (500.0, 0.3)  # another full 500 ms, not the first blend's end
    assert blend.value(0.75) == (500.0, 0.3)


def test_blend_rejects_bad_updates_and_time_going_back() -> None:
    blend = ParameterBlend()
    blend.receive(1.0, 1000.0, 0.2)
    before = blend.value(1.1)
    for k, mu in ((math.nan, 0.2), (-1.0, 0.2), (0.0, 0.2), (1000.0, math.inf), (1000.0, -0.5)):
        assert not blend.receive(1.1, k, mu)
    assert blend.value(1.1) == before and blend.target == (1000.0, 0.2)
    with pytest.raises(ConfigError, match="before"):
        blend.receive(0.5, 1000.0, 0.2)
    with pytest.raises(ConfigError, match="period"):
        ParameterBlend(period=0.0)


_k = st.floats(10.0, 1e5)
_mu = st.floats(0.0, 2.0)


def _replay(
    updates: list[tuple[float, float, float]],
    times: list[float],
    period: float,
    t: float,
    *,
    before: bool = False,
) -> Properties:
    """The blend's value at t from a fresh blend given the updates received up to t (before t)."""
    blend = ParameterBlend(period, k0=2000.0, mu0=0.15)
    for (_, k, mu), tr in zip(updates, times, strict=True):
        if tr < t or (tr == t and not before):
            blend.receive(tr, k, mu)
    return blend.value(t)


@settings(max_examples=150, deadline=None)
@given(
    updates=st.lists(st.tuples(st.floats(0.0, 0.8), _k, _mu), min_size=1, max_size=8),
    period=st.sampled_from([0.5, 0.1, 1.0]),
)
def test_blend_is_continuous_monotone_and_ends_at_the_target(
    updates: list[tuple[float, float, float]], period: float
) -> None:
    blend = ParameterBlend(period, k0=2000.0, mu0=0.15)
    t = 0.0
    times = []
    for gap, k, mu in updates:  # receive times from random gaps, many within a blend (overlap)
        t += gap
        before = blend.value(t)
        assert blend.receive(t, k, mu)
        assert blend.value(t) == before  # no step at any receive
        times.append(t)
    # between two receives (and after the last): monotone, within [start, target]
    ends = [*times[1:], times[-1] + period]
    for t0, t1, (_, k, mu) in zip(times, ends, updates, strict=True):
        start = _replay(updates, times, period, t0, before=True)
        values = [_replay(updates, times, period, float(s)) for s in np.linspace(t0, t1, 40)[:-1]]
        for name, target in (("k", k), ("mu", mu)):
            series = np.array([getattr(v, name) for v in values])
            diffs = np.diff(series)
            assert (diffs >= 0).all() or (diffs <= 0).all()
            low, high = sorted((getattr(start, name), target))
            assert (series >= low).all() and (series <= high).all()
    last = (updates[-1][1], updates[-1][2])
    assert blend.value(times[-1] + period) == last  # exactly the target after the period
    assert blend.value(times[-1] + 10 * period) == last
    assert _replay(updates, times, period, times[-1] + period) == last


# --- eq. (13): force protection ---------------------------------------------------------------

_N = np.array([0.0, 0.0, 1.0])


@pytest.mark.parametrize(
    ("f_s_n", "f_m_n", "v_n", "allow_retreat", "active", "v_out_n"),
    [
        (0.0, 0.0, -0.1, True, False, -0.1),  # free: follow the master
        (2.0, 2.0, -0.1, True, False, -0.1),  # equal forces: follow
        (2.3, 2.0, -0.1, True, False, -0.1),  # exactly f_thres more: follow (strict >)
        (2.31, 2.0, -0.1, True, True, 0.0),  # more: stop pressing in
        (1.0, 0.0, -0.1, True, True, 0.0),  # under-estimation, master free: stop
        (1.0, 0.0, 0.1, True, True, 0.1),  # ... but the slave may retreat (our deviation)
        (1.0, 0.0, 0.1, False, True, 0.0),  # eq. (13) as written: no normal motion at all
        (1.0, 0.0, -0.1, False, True, 0.0),
        (0.2, 5.0, -0.1, True, False, -0.1),  # master presses harder: follow
    ],
)
def test_force_protection_truth_table(
    f_s_n: float, f_m_n: float, v_n: float, allow_retreat: bool, active: bool, v_out_n: float
) -> None:
    v_m = np.array([0.03, -0.02, v_n])
    out = protect_velocity(v_m, [0.5, 0.0, f_s_n], [-0.2, 0.1, f_m_n], _N, 0.3, allow_retreat=allow_retreat)
    assert out.active is active
    assert out.velocity[2] == pytest.approx(v_out_n)
    assert np.allclose(out.velocity[:2], v_m[:2])  # the tangential motion always passes


def test_force_protection_on_a_tilted_surface_and_bad_input() -> None:
    n = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)
    out = protect_velocity([0.0, 0.0, -0.1], 2.0 * n, [0.0, 0.0, 0.0], n * 3.0)  # normal is normalised
    assert out.active and abs(float(out.velocity @ n)) < 1e-15
    assert np.allclose(out.velocity, [0.05, 0.0, -0.05])  # the tangential part of v_m
    nan_force = protect_velocity([0.0, 0.0, -0.1], [math.nan, 0.0, 1.0], [0.0, 0.0, 0.0], _N)
    assert nan_force.active and nan_force.velocity[2] == 0.0
    no_normal = protect_velocity([0.1, 0.0, -0.1], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert no_normal.active and not no_normal.velocity.any()
    with pytest.raises(ConfigError, match="shape"):
        protect_velocity([0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], _N)


# --- Sec. IV: position error cases and the model shift ----------------------------------------


def test_position_error_cases() -> None:
    assert position_error_case(1.0, 0.0) == "under"  # slave touches, master free
    assert position_error_case(0.3, 0.0) == "none"  # at f_thres: not in contact
    assert position_error_case(0.0, 1.0) == "over"  # slave free, master touches
    assert position_error_case(0.3, 1.0) == "over"
    assert position_error_case(1.0, 1.0) == "none"  # both in contact
    assert position_error_case(0.0, 0.0) == "none"  # both free
    assert position_error_case(1.0, 5e-4) == "under"  # f_m ≈ 0
    assert position_error_case(math.nan, 0.0) == "none"


def test_under_estimation_shifts_the_model_to_just_below_the_hip() -> None:
    shift = ModelShift()
    margin = shift.params.hip_margin
    hip = np.array([0.0, 0.0, 0.010])  # the HIP 10 mm above the model surface z = 0
    step = shift.step_inplace("under", hip, [0.0, 0.0, -0.05], [0.0, 0.0, 0.0], _N)
    assert np.allclose(step.shift, [0.0, 0.0, 0.010 - margin])  # opposite to v_m (down): up
    assert np.allclose(step.offset, step.shift)
    # not past the real surface, found by the slave 4 mm above the model
    step = ModelShift().step_inplace("under", hip, [0.0, 0.0, -0.05], [0.0, 0.0, 0.0], _N, [0.1, 0.0, 0.004])
    assert np.allclose(step.shift, [0.0, 0.0, 0.004])


def test_under_estimation_shift_is_opposite_to_an_oblique_master_velocity() -> None:
    v = np.array([0.03, 0.0, -0.04])  # into the surface at an angle
    step = ModelShift().step_inplace("under", [0.0, 0.0, 0.01], v, [0.0, 0.0, 0.0], _N)
    v_hat = v / np.linalg.norm(v)
    assert np.allclose(np.cross(step.shift, v_hat), 0.0) and float(step.shift @ v_hat) < 0.0
    assert step.shift[2] == pytest.approx(0.01 - 1e-4)  # the surface ends just below the HIP


def test_under_estimation_follows_the_master_up_until_the_real_surface() -> None:
    shift = ModelShift(ModelShiftParams(hip_margin=0.0))
    surface = np.zeros(3)  # the shifted model's surface point, as the scenario keeps it
    real = np.array([0.0, 0.0, 0.006])
    rises = []
    for i in range(10):  # the master moves up 1 mm per tick
        hip = np.array([0.0, 0.0, 0.001 * (i + 1)])
        step = shift.step_inplace("under", hip, [0.0, 0.0, 1.0], surface, _N, real)
        assert step.shift[0] == step.shift[1] == 0.0 and step.shift[2] >= 0.0  # along +n, never down
        surface = surface + step.shift
        rises.append(surface[2])
    assert rises[:6] == pytest.approx([0.001, 0.002, 0.003, 0.004, 0.005, 0.006])
    assert rises[6:] == pytest.approx([0.006] * 4)  # the correct position reached: no more shift
    assert shift.offset == pytest.approx(real)


def test_under_estimation_with_the_hip_at_the_surface_does_not_shift() -> None:
    step = ModelShift().step_inplace("under", [0.0, 0.0, 5e-5], [0.0, 0.0, -0.1], [0.0, 0.0, 0.0], _N)
    assert not step.shift.any()


def test_over_estimation_steps_along_the_master_velocity() -> None:
    params = ModelShiftParams(over_step=1e-5)
    shift = ModelShift(params)
    v = np.array([0.0, 0.02, -0.02])
    for _ in range(3):
        step = shift.step_inplace("over", [0.0, 0.0, -0.001], v, [0.0, 0.0, 0.0], _N)
    assert np.allclose(step.shift, 1e-5 * v / np.linalg.norm(v))  # Δx2 along v_m
    assert np.allclose(shift.offset, 3 * step.shift)
    # the master at rest or sliding along the model: step down along -n
    for v_m in ([0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.0, 0.05]):
        step = ModelShift(params).step_inplace("over", [0.0, 0.0, -0.001], v_m, [0.0, 0.0, 0.0], _N)
        assert np.allclose(step.shift, [0.0, 0.0, -1e-5])


def test_no_shift_without_a_case_or_on_bad_input() -> None:
    shift = ModelShift()
    assert not shift.step_inplace("none", [0.0, 0.0, 0.01], [0.0, 0.0, -0.1], [0.0, 0.0, 0.0], _N).shift.any()
    for hip, normal in (([math.nan, 0.0, 0.01], _N), ([0.0, 0.0, 0.01], [0.0, 0.0, 0.0])):
        assert not shift.step_inplace("under", hip, [0.0, 0.0, -0.1], [0.0, 0.0, 0.0], normal).shift.any()
    assert not shift.offset.any()
    with pytest.raises(ConfigError, match="case"):
        shift.step_inplace("sideways", [0.0] * 3, [0.0] * 3, [0.0] * 3, _N)  # type: ignore[arg-type]
