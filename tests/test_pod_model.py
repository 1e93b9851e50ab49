import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.config import describe
from lagless.errors import ConfigError
from lagless.systems.space.integrators import bogacki_shampine_fsal, bogacki_shampine_step, ralston_step
from lagless.systems.space.pod import PodParams, pod_dynamics

PHYSICAL = PodParams()
PRINTED = PodParams(convention="printed")
NO_TILT = PodParams(ax=0.0, ay=0.0)

finite = st.floats(-2.0, 2.0, allow_nan=False)
states = st.tuples(finite, finite, st.floats(-7.0, 7.0), finite, finite, finite).map(np.array)


def rotation(theta):
    c, s = math.cos(theta), math.sin(theta)
    return np.array(((c, -s), (s, c)))


def exact(x0, t, params):
    """The force-free pod after ``t`` [s], physical reading: uniform rotation, world velocity
    u = u0 + a t, position p0 + u0 t + a t²/2, body velocity R(θ)ᵀ u."""
    a = np.array((params.ax, params.ay))
    u0 = rotation(x0[2]) @ x0[3:5]
    theta = x0[2] + x0[5] * t
    p = x0[:2] + u0 * t + 0.5 * a * t**2
    v = rotation(theta).T @ (u0 + a * t)
    return np.array((p[0], p[1], theta, v[0], v[1], x0[5]))


def run(step, f, x, h, n):
    for _ in range(n):
        x = step(f, x, h)
    return x


def bs3(f, x, h):
    return bogacki_shampine_step(f, x, h)[0]


# --- parameters ---------------------------------------------------------------------------


def test_params_are_the_papers_in_si():
    assert PHYSICAL.mass == 1.3 and PHYSICAL.izz == 0.0026
    assert PHYSICAL.ax == pytest.approx(-0.035e-2) and PHYSICAL.ay == pytest.approx(0.06e-2)  # cm/s² -> m/s²
    assert PHYSICAL.convention == "physical"
    units = {info.name: info.unit for info in describe(PHYSICAL)}
    assert units["ax"] == "m/s²" and units["izz"] == "kg·m²"


@pytest.mark.parametrize(
    "change", [{"mass": 0.0}, {"izz": -1.0}, {"ax": math.nan}, {"ay": 1e3}, {"convention": "transposed"}]
)
def test_bad_params_are_refused(change):
    with pytest.raises(ConfigError):
        dataclasses.replace(PHYSICAL, **change)


# --- eq. (1) ------------------------------------------------------------------------------


def test_at_rest_the_pod_accelerates_with_the_tilt():
    dx = pod_dynamics(np.zeros(6), PHYSICAL)
    np.testing.assert_array_equal(dx, (0.0, 0.0, 0.0, PHYSICAL.ax, PHYSICAL.ay, 0.0))
    # the printed minus sign accelerates it against (a_x, a_y)
    np.testing.assert_array_equal(
        pod_dynamics(np.zeros(6), PRINTED), (0.0, 0.0, 0.0, -PHYSICAL.ax, -PHYSICAL.ay, 0.0)
    )


def test_force_and_moment_enter_as_in_eq_1():
    x = np.array((0.0, 0.0, 0.3, 0.0, 0.0, 0.0))
    dx = pod_dynamics(x, NO_TILT, force=(1.3, -2.6), moment=0.0052)
    np.testing.assert_allclose(dx, (0.0, 0.0, 0.0, 1.0, -2.0, 2.0), atol=1e-15)


@given(states)
def test_physical_reading_sees_a_constant_world_acceleration(x):
    """d/dt (R(θ) v') = R(θ) θ̇ S v' + R(θ) v̇' must be the world-frame tilt acceleration."""
    dx = pod_dynamics(x, PHYSICAL)
    r = rotation(x[2])
    spin = np.array(((0.0, -1.0), (1.0, 0.0)))
    world_acceleration = r @ (dx[2] * spin @ x[3:5] + dx[3:5])
    np.testing.assert_allclose(world_acceleration, (PHYSICAL.ax, PHYSICAL.ay), atol=1e-12)
    np.testing.assert_allclose(dx[:2], r @ x[3:5], atol=1e-15)  # position rate = world velocity


def test_a_spinning_free_pod_moves_on_a_straight_line_only_in_the_physical_reading():
    """The printed rotations turn the world velocity at −2 ω_z: the pod circles."""
    x0 = np.array((0.0, 0.0, 0.0, 0.1, 0.0, 1.0))  # 10 cm/s along x', 1 rad/s
    t, n = math.pi / 2, 2000

    def f_physical(x):
        return pod_dynamics(x, NO_TILT)

    def f_printed(x):
        return pod_dynamics(x, dataclasses.replace(NO_TILT, convention="printed"))

    physical = run(bs3, f_physical, x0, t / n, n)
    printed = run(bs3, f_printed, x0, t / n, n)
    np.testing.assert_allclose(physical[:2], (0.1 * t, 0.0), atol=1e-9)  # straight on
    # printed: world velocity 0.1 (cos 2t, −sin 2t): a circle of radius 5 cm, half round at t = π/2
    np.testing.assert_allclose(printed[:2], (0.0, -0.1), atol=1e-9)
    assert np.linalg.norm(physical[:2] - printed[:2]) > 0.1


def test_bad_state_or_force_is_a_config_error():
    with pytest.raises(ConfigError, match="6 values"):
        pod_dynamics(np.zeros(5), PHYSICAL)
    with pytest.raises(ConfigError, match="F_x'"):
        pod_dynamics(np.zeros(6), PHYSICAL, force=(1.0, 2.0, 3.0))


# --- integrators --------------------------------------------------------------------------


def f_of(params):
    return lambda x: pod_dynamics(x, params)


@pytest.mark.parametrize("step", [ralston_step, bs3])
@given(x=states, h=st.floats(1e-4, 0.5))
@settings(max_examples=30)
def test_one_step_is_exact_where_the_solution_is_a_polynomial(step, x, h):
    # without spin: straight lines, and with the tilt the parabola; with spin and no velocity:
    # uniform rotation. Polynomials of degree <= 2 in t: the methods are exact.
    line = x.copy()
    line[5] = 0.0
    np.testing.assert_allclose(step(f_of(NO_TILT), line, h), exact(line, h, NO_TILT), atol=1e-13)
    np.testing.assert_allclose(step(f_of(PHYSICAL), line, h), exact(line, h, PHYSICAL), atol=1e-13)
    spin = x.copy()
    spin[3:5] = 0.0
    np.testing.assert_allclose(step(f_of(NO_TILT), spin, h), exact(spin, h, NO_TILT), atol=1e-13)


@pytest.mark.parametrize("step", [ralston_step, bs3])
def test_many_steps_follow_the_parabola(step):
    x0 = np.array((0.1, 0.2, 0.4, 0.05, -0.03, 0.0))
    params = PodParams(ax=0.2, ay=-0.1)
    np.testing.assert_allclose(run(step, f_of(params), x0, 0.01, 300), exact(x0, 3.0, params), atol=1e-12)


@pytest.mark.parametrize(("step", "ratio"), [(ralston_step, 4.0), (bs3, 8.0)])
def test_convergence_order(step, ratio):
    """Halving h divides the global error by 2^order: 4 for Ralston, 8 for Bogacki-Shampine."""
    x0 = np.array((0.0, 0.0, 0.3, 0.1, 0.05, 2.0))
    params = PodParams(ax=0.3, ay=0.2)
    target = exact(x0, 1.0, params)
    errors = [np.max(np.abs(run(step, f_of(params), x0, 1.0 / n, n) - target)) for n in (20, 40, 80)]
    assert errors[0] / errors[1] == pytest.approx(ratio, rel=0.1)
    assert errors[1] / errors[2] == pytest.approx(ratio, rel=0.1)


def test_bogacki_shampine_error_estimate_and_fsal():
    x0 = np.array((0.0, 0.0, 0.3, 0.1, 0.05, 2.0))
    f = f_of(PodParams(ax=0.3, ay=0.2))
    errors = [float(np.max(np.abs(bogacki_shampine_step(f, x0, h)[1]))) for h in (0.04, 0.02)]
    assert errors[0] / errors[1] == pytest.approx(8.0, rel=0.15)  # the local error of order 2: O(h³)
    step = bogacki_shampine_fsal(f, x0, 0.02, f(x0))
    np.testing.assert_array_equal(step.derivative, f(step.x))  # first same as last
    x_new, error = bogacki_shampine_step(f, x0, 0.02)
    np.testing.assert_array_equal(x_new, step.x)
    np.testing.assert_array_equal(error, step.error)


@pytest.mark.parametrize("step", [ralston_step, bs3])
def test_steps_are_pure(step):
    x0 = np.array((0.0, 0.0, 0.3, 0.1, 0.05, 2.0))
    before = x0.copy()
    first = step(f_of(PHYSICAL), x0, 0.01)
    np.testing.assert_array_equal(x0, before)
    np.testing.assert_array_equal(step(f_of(PHYSICAL), x0, 0.01), first)
