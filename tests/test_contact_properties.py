"""Tests of lagless.systems.pointcloud.contact_properties: least-squares stiffness and friction
estimation (Sec. III-E.2 of the point-cloud paper, eqs. (5)-(7))."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.config import apply_overrides
from lagless.errors import ConfigError
from lagless.systems.pointcloud.contact_properties import (
    DEPTH_METHODS,
    ContactPropertyEstimator,
    ContactPropertyParams,
    FrictionEstimator,
    StiffnessEstimator,
    contact_depth,
    decompose_force,
    penetration_depth,
)


def _frame(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random outward unit normal and a unit sliding direction perpendicular to it."""
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    t = np.cross(n, rng.normal(size=3))
    return n, t / np.linalg.norm(t)


def _sample(
    rng: np.random.Generator,
    n: np.ndarray,
    t: np.ndarray,
    k: float,
    mu: float,
    *,
    force_noise: float = 0.02,
    position_noise: float = 1e-6,
    speed: float = 0.02,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """One sliding contact sample: a spring k·d along n, Coulomb friction µ·f_n against the
    sliding direction t, Gaussian sensor noise; returns force [N], velocity [m/s], n, d [m]."""
    f_n = rng.uniform(2.0, 10.0)
    d = f_n / k
    force = f_n * n - mu * f_n * t + rng.normal(0.0, force_noise, size=3)
    velocity = speed * t + rng.normal(0.0, 1e-4, size=3)
    return force, velocity, n, d + rng.normal(0.0, position_noise)


@settings(max_examples=30, deadline=None)
@given(
    k=st.floats(300.0, 30000.0),
    mu=st.floats(0.05, 1.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_recovers_k_and_mu_from_noisy_sliding_contact(k: float, mu: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, t = _frame(rng)
    est = ContactPropertyEstimator()
    for _ in range(300):
        out = est.step_inplace(*_sample(rng, n, t, k, mu))
    assert out.k_valid and out.mu_valid
    assert out.k_samples == out.mu_samples == 100
    assert out.k == pytest.approx(k, rel=0.10)
    assert out.mu == pytest.approx(mu, rel=0.10)


def test_initial_values_until_enough_effective_samples() -> None:
    rng = np.random.default_rng(1)
    n, t = _frame(rng)
    est = ContactPropertyEstimator()
    first = est.estimate
    assert (first.k, first.mu, first.k_valid, first.mu_valid) == (2000.0, 0.15, False, False)
    for i in range(99):
        out = est.step_inplace(*_sample(rng, n, t, 800.0, 0.4))
        assert (out.k, out.mu) == (2000.0, 0.15)  # k0, µ0 of Sec. III-E
        assert out.k_samples == out.mu_samples == i + 1
    out = est.step_inplace(*_sample(rng, n, t, 800.0, 0.4))
    assert out.k_valid and out.mu_valid and out.k == pytest.approx(800.0, rel=0.1)


def test_min_samples_can_be_lowered() -> None:
    est = StiffnessEstimator(ContactPropertyParams(min_samples=3))
    for _ in range(2):
        est.add_inplace(2.0, 0.001)
    assert not est.estimate.valid
    est.add_inplace(2.0, 0.001)
    assert est.estimate == (2000.0, True, 3)  # exact: f_n / d = 2000 N/m


def test_friction_ignores_samples_at_or_below_the_speed_threshold() -> None:
    params = ContactPropertyParams(min_samples=10, window=10)
    est = FrictionEstimator(params)
    for _ in range(10):
        assert est.add_inplace(5.0, 1.0, 0.05)  # µ = 0.2 while sliding
    for speed in (0.0, 0.001, params.friction_speed_threshold):  # sticking: f_t is not µ f_n
        assert not est.add_inplace(5.0, 0.3, speed)
    assert est.estimate.value == pytest.approx(0.2) and est.estimate.samples == 10
    assert est.add_inplace(5.0, 0.3, params.friction_speed_threshold * 1.01)
    assert est.estimate.value < 0.2


def test_friction_ignores_samples_out_of_contact() -> None:
    est = FrictionEstimator(ContactPropertyParams(min_samples=1))
    assert not est.add_inplace(0.3, 0.2, 0.05)  # f_n at f_thres: not in contact
    assert not est.add_inplace(-1.0, 0.2, 0.05)
    assert not est.add_inplace(2.0, -0.1, 0.05)
    assert est.estimate == (0.15, False, 0)


def test_stiffness_ignores_samples_at_or_below_the_force_threshold() -> None:
    params = ContactPropertyParams(min_samples=5, window=5)
    est = StiffnessEstimator(params)
    for _ in range(5):
        assert est.add_inplace(3.0, 0.002)  # k = 1500 N/m
    for f_n in (0.0, 0.5, params.stiffness_force_threshold):  # not a stable contact
        assert not est.add_inplace(f_n, 0.0001)
    assert not est.add_inplace(3.0, 0.0)  # no penetration
    assert not est.add_inplace(3.0, -0.001)  # command outside the object
    assert est.estimate == (pytest.approx(1500.0), True, 5)


def test_combined_estimator_gates_each_property_separately() -> None:
    est = ContactPropertyEstimator(ContactPropertyParams(min_samples=1))
    n = np.array([0.0, 0.0, 1.0])
    out = est.step_inplace([0.3, 0.0, 3.0], [0.0, 0.0, 0.0], n, 0.002)  # pressing, not sliding
    assert (out.k_samples, out.mu_samples) == (1, 0)
    assert out.k == pytest.approx(1500.0) and out.mu == 0.15
    out = est.step_inplace([0.0, 0.0, 0.5], [0.02, 0.0, 0.0], n, 0.0002)  # sliding lightly
    assert (out.k_samples, out.mu_samples) == (1, 1)
    assert out.mu == 0.0
    out = est.step_inplace([0.0, 0.0, 0.2], [0.02, 0.0, 0.0], n, 0.0002)  # free space
    assert (out.k_samples, out.mu_samples) == (1, 1)


def test_normal_velocity_is_not_sliding() -> None:
    est = ContactPropertyEstimator(ContactPropertyParams(min_samples=1))
    out = est.step_inplace([0.5, 0.0, 3.0], [0.0, 0.0, -0.1], [0.0, 0.0, 1.0], 0.002)  # pressing in fast
    assert out.mu_samples == 0


def test_window_tracks_a_change_after_100_samples() -> None:
    rng = np.random.default_rng(7)
    n, t = _frame(rng)
    est = ContactPropertyEstimator()
    for _ in range(150):
        est.step_inplace(*_sample(rng, n, t, 3000.0, 0.1, force_noise=0.0, position_noise=0.0))
    assert est.estimate.k == pytest.approx(3000.0) and est.estimate.mu == pytest.approx(0.1)
    for _ in range(50):
        out = est.step_inplace(*_sample(rng, n, t, 1000.0, 0.4, force_noise=0.0, position_noise=0.0))
    assert 1000.0 < out.k < 3000.0 and 0.1 < out.mu < 0.4  # half the window is new
    for _ in range(50):
        out = est.step_inplace(*_sample(rng, n, t, 1000.0, 0.4, force_noise=0.0, position_noise=0.0))
    assert out.k == pytest.approx(1000.0) and out.mu == pytest.approx(0.4)  # only the last 100 count
    assert out.k_samples == out.mu_samples == 100


def test_reset_returns_to_initial_values() -> None:
    est = ContactPropertyEstimator(ContactPropertyParams(min_samples=1, k0=500.0, mu0=0.3))
    est.step_inplace([0.2, 0.0, 2.0], [0.01, 0.0, 0.0], [0.0, 0.0, 1.0], 0.001)
    assert est.estimate.k_valid and est.estimate.mu_valid
    est.reset()
    assert est.estimate == (500.0, 0.3, False, False, 0, 0)


_odd = st.sampled_from([0.0, -0.0, 1e-300, -1.0, 1e300, math.inf, -math.inf, math.nan, 2.0, 0.001])


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.lists(_odd, min_size=3, max_size=3),
            st.lists(_odd, min_size=3, max_size=3),
            st.lists(_odd, min_size=3, max_size=3),
            _odd,
        ),
        min_size=1,
        max_size=30,
    )
)
def test_never_nan_on_degenerate_input(
    samples: list[tuple[list[float], list[float], list[float], float]],
) -> None:
    est = ContactPropertyEstimator(ContactPropertyParams(min_samples=1))
    for force, velocity, normal, d in samples:
        out = est.step_inplace(force, velocity, normal, d)
        assert math.isfinite(out.k) and out.k > 0.0
        assert math.isfinite(out.mu) and out.mu >= 0.0


def test_nan_samples_are_rejected_and_change_nothing() -> None:
    est = ContactPropertyEstimator(ContactPropertyParams(min_samples=1))
    n = [0.0, 0.0, 1.0]
    good = est.step_inplace([0.4, 0.0, 2.0], [0.02, 0.0, 0.0], n, 0.001)
    for force, velocity, normal, d in (
        ([math.nan, 0.0, 2.0], [0.02, 0.0, 0.0], n, 0.001),
        ([0.4, 0.0, 2.0], [math.nan, 0.0, 0.0], n, 0.001),
        ([0.4, 0.0, 2.0], [0.02, 0.0, 0.0], [math.nan, 0.0, 1.0], 0.001),
        ([0.4, 0.0, 2.0], [0.02, 0.0, 0.0], [0.0, 0.0, 0.0], 0.001),
        ([0.4, 0.0, math.inf], [0.02, 0.0, 0.0], n, 0.001),
    ):
        assert est.step_inplace(force, velocity, normal, d) == good
    out = est.step_inplace([0.4, 0.0, 2.0], [0.02, 0.0, 0.0], n, math.nan)  # d only affects k
    assert (out.k_samples, out.mu_samples) == (1, 2)


def test_absurd_samples_do_not_block_the_window() -> None:
    est = ContactPropertyEstimator(ContactPropertyParams(min_samples=1, window=3))
    n = [0.0, 0.0, 1.0]
    out = est.step_inplace([1e300, 0.0, 1e300], [1e300, 0.0, 0.0], n, 1e300)
    assert (out.k_samples, out.mu_samples) == (0, 0)
    out = est.step_inplace([0.4, 0.0, 2.0], [0.02, 0.0, 0.0], n, 0.001)
    assert out.k == pytest.approx(2000.0) and out.mu == pytest.approx(0.2)


def test_zero_velocity_and_zero_penetration_keep_initial_values() -> None:
    est = ContactPropertyEstimator()
    for _ in range(500):
        out = est.step_inplace([0.5, 0.0, 3.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.0)
    assert out == (2000.0, 0.15, False, False, 0, 0)


def test_eq5_and_eq6_helpers() -> None:
    f_n, f_t = decompose_force([1.0, 2.0, 3.0], [0.0, 0.0, 2.0])  # the normal is normalised
    assert f_n == 3.0 and np.allclose(f_t, [1.0, 2.0, 0.0])
    assert penetration_depth([0.0, 0.0, 0.0], [0.1, 0.0, -0.002], [0.0, 0.0, 1.0]) == pytest.approx(0.002)
    with pytest.raises(ConfigError, match="normal"):
        decompose_force([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match="shape"):
        penetration_depth([0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])


def test_params_validate_and_override() -> None:
    p = ContactPropertyParams()
    assert (p.window, p.min_samples, p.k0, p.mu0) == (100, 100, 2000.0, 0.15)
    with pytest.raises(ConfigError, match="min_samples"):
        ContactPropertyParams(window=50)
    with pytest.raises(ConfigError, match="k0"):
        ContactPropertyParams(k0=-1.0)
    q = apply_overrides(p, ["window=200", "stiffness_force_threshold=2"])
    assert q.window == 200 and q.stiffness_force_threshold == 2.0


def test_the_depth_methods_measure_the_servo_the_series_or_the_object() -> None:
    # a compliant object (k_object) pressed by an impedance-controlled slave (k_servo): the
    # object gives f / k_object under the tool, the servo lets the tool lag f / k_servo behind
    # its command; the model's surface is z = 0, outward normal +z, the tool radius r
    k_object, k_servo, r = 870.0, 20000.0, 0.01
    n, p = np.array((0.0, 0.0, 1.0)), np.array((0.03, -0.02, 0.0))
    fits = {method: StiffnessEstimator() for method in DEPTH_METHODS}
    for f in np.linspace(1.5, 6.0, 100):
        tool = np.array((0.001, 0.0, r - f / k_object))
        command = tool - (f / k_servo) * n
        for method, fit in fits.items():
            assert fit.add_inplace(f, contact_depth(method, tool, command, p, n, r))
    assert fits["paper"].estimate.value == pytest.approx(k_servo)  # eq. (6) as printed
    assert fits["model"].estimate.value == pytest.approx(1.0 / (1.0 / k_object + 1.0 / k_servo))
    assert fits["contact"].estimate.value == pytest.approx(k_object)


def test_the_depth_methods_agree_with_eq6_on_a_rigid_object() -> None:
    # the tool rests on the surface (its centre r above it) while the command is 2 mm inside
    n = np.array((0.0, 0.6, 0.8))
    p = np.array((0.1, 0.2, 0.3))
    tool = p + 0.01 * n + np.array((0.0, 0.8, -0.6)) * 0.004  # beside p, on the surface
    command = tool - 0.002 * n
    assert contact_depth("paper", tool, command, p, 2 * n, 0.01) == pytest.approx(0.002)
    assert contact_depth("model", tool, command, p, 2 * n, 0.01) == pytest.approx(0.002)
    assert contact_depth("contact", tool, command, p, 2 * n, 0.01) == pytest.approx(0.0, abs=1e-15)


def test_the_depth_method_is_validated() -> None:
    assert ContactPropertyParams().method == "model"
    with pytest.raises(ConfigError, match="method"):
        ContactPropertyParams(method="guess")
    with pytest.raises(ConfigError, match="paper, model, contact"):
        contact_depth("guess", np.zeros(3), np.zeros(3), np.zeros(3), (0.0, 0.0, 1.0), 0.01)
    with pytest.raises(ConfigError, match="normal"):
        contact_depth("model", np.zeros(3), np.zeros(3), np.zeros(3), (0.0, 0.0, 0.0), 0.01)
