"""Virtual fixtures on the device workspace: properties of the one-sided, bounded walls."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.clock import TICK
from lagless.errors import ConfigError
from lagless.operators import HapticDevice, device_preset
from lagless.systems.space.fixtures import FixtureParams, FixturePlane, VirtualFixtures, catching_fixtures

coord = st.floats(-0.5, 0.5)
vec = st.tuples(coord, coord, coord)
speed = st.tuples(*(st.floats(-5.0, 5.0),) * 3)
anything = st.floats(allow_nan=True, allow_infinity=True)
huge = st.floats(-1e300, 1e300)
unit = st.tuples(*(st.floats(-1.0, 1.0),) * 3).filter(lambda n: math.hypot(*n) > 0.1)


def _plane(point, normal, k=800.0, b=2.0, limit=3.3):
    return VirtualFixtures([FixturePlane(point, normal, k, b)], max_force=limit)


@settings(max_examples=200, deadline=None)
@given(point=vec, normal=unit, x=vec, v=speed)
def test_no_force_on_the_allowed_side(point, normal, x, v):
    fixture = _plane(point, normal)
    n = np.array(fixture.planes[0].normal)
    if float(n @ (np.array(x) - np.array(point))) < 0:
        x = tuple(2 * np.array(point) - np.array(x))  # reflect it to the allowed side
    np.testing.assert_array_equal(fixture.force(x, v), np.zeros(3))
    assert fixture.inside(x, tolerance=1e-12)


@settings(max_examples=200, deadline=None)
@given(point=vec, normal=unit, depth=st.floats(1e-6, 0.5), v=speed, k=st.floats(1.0, 5000.0))
def test_restoring_force_past_the_plane(point, normal, depth, v, k):
    fixture = _plane(point, normal, k=k, b=2.0, limit=50.0)
    n = np.array(fixture.planes[0].normal)
    x = np.array(point) - depth * n
    at_rest = fixture.force(x, (0.0, 0.0, 0.0))
    # a spring along the normal, pointing back into the allowed side, up to the bound
    np.testing.assert_allclose(at_rest, min(k * depth, 50.0) * n, rtol=1e-9, atol=1e-12)
    assert fixture.penetration(x)[0] == pytest.approx(depth, rel=1e-6, abs=1e-12)
    moving = fixture.force(x, v)
    # one-sided: never pulls the handle further out, whatever the velocity
    assert float(moving @ n) >= 0.0
    assert np.linalg.norm(np.cross(moving, n)) <= 1e-9 * max(1.0, float(np.linalg.norm(moving)))
    if float(np.array(v) @ n) < 0:  # moving deeper: the damper adds to the spring
        assert float(moving @ n) >= float(at_rest @ n) - 1e-12


@settings(max_examples=300, deadline=None)
@given(x=st.tuples(huge, huge, huge), v=st.tuples(huge, huge, huge), limit=st.floats(0.01, 1000.0))
def test_never_nan_and_bounded(x, v, limit):
    fixtures = VirtualFixtures(catching_fixtures().planes, max_force=limit)
    f = fixtures.force(x, v)
    assert np.all(np.isfinite(f)) and np.linalg.norm(f) <= limit * (1 + 1e-12)


@settings(max_examples=100, deadline=None)
@given(x=st.tuples(anything, anything, anything), v=st.tuples(anything, anything, anything))
def test_non_finite_input_gives_zero_force(x, v):
    f = catching_fixtures().force(x, v)
    assert np.all(np.isfinite(f))
    if not all(math.isfinite(c) for c in (*x, *v)):
        np.testing.assert_array_equal(f, np.zeros(3))


@settings(max_examples=200, deadline=None)
@given(x=st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-0.1, 0.1)))
def test_the_catching_fixtures_push_back_into_the_working_region(x):
    """Walls at x = ±7 cm, y = +5 cm in front of the base, and the height plane z = 0."""
    p = FixtureParams()
    fixtures = catching_fixtures(p)
    f = fixtures.force(x, (0.0, 0.0, 0.0))
    px, py, pz = x
    inside = abs(px) <= p.side and py <= p.front and pz == p.height
    if inside:
        np.testing.assert_array_equal(f, np.zeros(3))
        return
    # every component points back towards the region, and only where it is left
    assert (f[0] < 0) == (px > p.side) and (f[0] > 0) == (px < -p.side)
    assert (f[1] < 0) == (py > p.front) and f[1] <= 0.0
    assert (f[2] < 0) == (pz > p.height) and (f[2] > 0) == (pz < p.height)
    assert np.linalg.norm(f) <= p.max_force * (1 + 1e-12)


def test_a_hand_pushing_into_the_front_wall_is_held_at_the_spring_balance():
    device = HapticDevice(device_preset("omni"))
    fixtures = catching_fixtures()
    push = np.array((0.0, 0.8, 0.0))  # 0.8 N forward, towards the base
    for _ in range(3000):
        device.step_inplace(TICK, push, fixtures.force(device.position, device.velocity), hand_mass=0.2)
    # 0.8 N against 800 N/m: 1 mm past the wall at y = 5 cm, at rest
    assert device.position[1] == pytest.approx(0.05 + 0.8 / 800.0, abs=1e-5)
    assert abs(device.velocity[1]) < 1e-4
    assert not fixtures.inside(device.position) and fixtures.inside(device.position, tolerance=0.0011)


def test_fixtures_accept_plain_tuples_normalise_normals_and_refuse_bad_ones():
    fixture = VirtualFixtures([((0, 0, 0), (0, 0, 2.0), 100.0, 1.0)])
    assert fixture.planes[0].normal == (0.0, 0.0, 1.0)
    np.testing.assert_allclose(fixture.force((0, 0, -0.01), (0, 0, 0)), (0, 0, 1.0))
    bad = [
        ([((0, 0, 0), (0, 0, 0), 100.0, 1.0)], "normal"),
        ([((0, 0, math.nan), (0, 0, 1), 100.0, 1.0)], "point"),
        ([((0, 0, 0), (0, 0, 1), -1.0, 1.0)], "stiffness"),
        ([((0, 0, 0), (0, 0, 1), 1.0, math.inf)], "damping"),
        ([((0, 0), (0, 0, 1), 1.0, 1.0)], "fixture 0"),
        ([(1, 2)], "fixture 0"),
    ]
    for planes, word in bad:
        with pytest.raises(ConfigError, match=word):
            VirtualFixtures(planes)
    with pytest.raises(ConfigError, match="max_force"):
        VirtualFixtures([], max_force=0.0)
    with pytest.raises(ConfigError, match="side"):
        FixtureParams(side=0.0)
    assert np.all(VirtualFixtures([]).force((1, 2, 3), (4, 5, 6)) == 0.0)
