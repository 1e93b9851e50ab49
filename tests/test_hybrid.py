import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lagless.systems.planar.hybrid import HybridGains, hybrid_force

GAINS = HybridGains(stiffness=600.0, damping=25.0, force_limit=1e4)
finite = st.floats(-1.0, 1.0)
vec2 = st.tuples(finite, finite).map(np.array)
unit2 = st.floats(-np.pi, np.pi).map(lambda a: np.array([np.cos(a), np.sin(a)]))


@given(vec2, vec2, vec2, vec2, unit2)
def test_force_along_the_normal_is_the_task_force_and_position_control_is_tangent(x_task, f_task, x, v, n):
    force = hybrid_force(GAINS, x_task, f_task, x, v, n)
    # eq. (4): along n, the magnitude of the operator's force, whatever the position error
    assert force @ n == pytest.approx(np.linalg.norm(f_task), abs=1e-9)
    # tangent to the plane, the PD law projected on the tangent
    tangent = np.array([-n[1], n[0]])
    pd = 600.0 * (x_task - x) - 25.0 * v
    assert force @ tangent == pytest.approx(pd @ tangent, abs=1e-9)


@given(vec2, vec2, vec2, vec2)
def test_without_a_model_it_is_plain_position_control(x_task, f_task, x, v):
    np.testing.assert_allclose(
        hybrid_force(GAINS, x_task, f_task, x, v, None), 600.0 * (x_task - x) - 25.0 * v
    )


@given(vec2, vec2, vec2, vec2, st.one_of(st.none(), unit2))
def test_the_force_is_bounded(x_task, f_task, x, v, n):
    gains = HybridGains(force_limit=5.0)
    assert np.linalg.norm(hybrid_force(gains, 10 * x_task, 10 * f_task, x, v, n)) <= 5.0 + 1e-9


def test_non_finite_input_gives_zero_force():
    nan = np.array([np.nan, 0.0])
    out = hybrid_force(GAINS, nan, np.zeros(2), np.zeros(2), np.zeros(2), np.array([1.0, 0.0]))
    assert np.array_equal(out, np.zeros(2))
