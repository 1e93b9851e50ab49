import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lagless.errors import ConfigError
from lagless.operators import HapticDevice, device_preset
from lagless.systems.planar.proxy import PlaneProxy

coord = st.floats(-0.5, 0.5)
vec = st.tuples(coord, coord, coord).map(np.array)
direction = (
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
    .filter(lambda v: np.linalg.norm(v) > 0.1)
    .map(lambda v: np.array(v) / np.linalg.norm(v))
)


@given(vec, direction, vec)
def test_the_proxy_never_lies_behind_the_plane(point, normal, device):
    proxy = PlaneProxy(2000.0)
    proxy.set_model(point, normal)
    state = proxy.render(device)
    assert (state.proxy - point) @ normal <= 1e-12
    if state.in_contact:
        # on the plane, and the closest such point to the device
        assert abs((state.proxy - point) @ normal) < 1e-12
        assert np.allclose(np.cross(state.proxy - device, normal), 0.0, atol=1e-12)
    else:
        np.testing.assert_array_equal(state.proxy, device)


@given(vec, direction, vec)
def test_the_force_points_out_along_the_normal(point, normal, device):
    proxy = PlaneProxy(2000.0)
    proxy.set_model(point, normal)
    force = proxy.render(device).force
    magnitude = np.linalg.norm(force)
    if magnitude > 1e-3:  # below that, rounding can decide the direction of a negligible force
        np.testing.assert_allclose(force / magnitude, -normal, atol=1e-9)
    # eq. (3): K times the penetration depth
    depth = max(0.0, (device - point) @ normal)
    assert magnitude == pytest.approx(2000.0 * depth, abs=1e-9)


@given(vec, direction, vec, st.sampled_from(["omni", "omega6"]))
def test_the_displayed_force_is_bounded_by_the_device(point, normal, position, preset):
    device = HapticDevice(device_preset(preset))
    proxy = PlaneProxy(device.params.max_stiffness)
    proxy.set_model(point, normal)
    device.position = position
    device.step_inplace(1e-3, np.zeros(3), proxy.render(device.position).force)
    assert np.linalg.norm(device.force) <= device.params.max_force + 1e-9


def test_free_space_and_bad_models():
    proxy = PlaneProxy(1000.0)
    assert not proxy.has_model
    assert np.all(proxy.render(np.ones(3)).force == 0)
    proxy.set_model(np.zeros(3), np.array([np.nan, 0.0, 0.0]))
    assert not proxy.has_model
    proxy.set_model(np.zeros(3), np.zeros(3))
    assert not proxy.has_model
    proxy.set_model(np.zeros(3), np.array([2.0, 0.0, 0.0]))  # normalised
    state = proxy.render(np.array([0.01, 0.02, 0.0]))
    assert state.in_contact
    np.testing.assert_allclose(state.force, (-10.0, 0.0, 0.0))
    assert np.all(np.isfinite(proxy.render(np.array([np.nan, 0.0, 0.0])).force))
    with pytest.raises(ConfigError):
        PlaneProxy(-1.0)
