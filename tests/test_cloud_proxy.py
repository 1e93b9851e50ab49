"""The point-cloud proxy of the point-cloud paper (Sec. III-G) and the model it renders."""

from __future__ import annotations

import dataclasses
import functools
import math
import threading

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from lagless.datasets import MissingData, data_file
from lagless.errors import ConfigError
from lagless.pointcloud_io import read_pcd
from lagless.systems.pointcloud.cloud_model import CloudModel, build_tree
from lagless.systems.pointcloud.proxy import SETTLE, CloudProxy, CloudProxyParams, ContactState
from lagless.systems.pointcloud.proxy_reference import classify_reference, render_reference

DEFAULT = CloudProxyParams()


def _model(points: np.ndarray) -> CloudModel:
    model = CloudModel(deterministic=True)
    model.submit(points)
    return model


def _grid(spacing: float, half: float) -> np.ndarray:
    """A square grid of points on the plane z = 0, ``half`` [m] to each side."""
    g = np.arange(-half, half + spacing / 2, spacing)
    x, y = np.meshgrid(g, g)
    return np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])


@functools.cache
def _plane() -> np.ndarray:
    """The plane z = 0, 20 x 20 cm, points 1.5 mm apart, jittered in the plane by up to
    0.2 mm (so that no two distances tie)."""
    points = _grid(0.0015, 0.1)
    points[:, :2] += np.random.default_rng(0).uniform(-2e-4, 2e-4, (len(points), 2))
    return points


def _sphere_points(n: int, radius: float) -> np.ndarray:
    """``n`` points spread evenly over a sphere about the origin (a Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * i / n)
    azimuth = math.pi * (1.0 + math.sqrt(5.0)) * i
    return radius * np.column_stack(
        [np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)]
    )


SPHERE_RADIUS = 0.05


@functools.cache
def _sphere() -> np.ndarray:
    """A sphere of radius 5 cm, 8000 points about 2 mm apart."""
    return _sphere_points(8000, SPHERE_RADIUS)


# --- parameters ---------------------------------------------------------------------------


def test_parameters_are_validated():
    assert DEFAULT.r2 == pytest.approx(DEFAULT.r1 + 0.005)
    for bad in (
        {"stiffness": -1.0},
        {"friction": math.nan},
        {"r3": 0.005},  # below R2
        {"step": 0.003},  # above R1
        {"r1": 0.01, "band": 0.001, "r3": 0.02, "step": 0.002},  # above R2 - R1
        {"max_substeps": 0},
        {"max_force": 0.0},
    ):
        with pytest.raises(ConfigError):
            CloudProxyParams(**bad)
    proxy = CloudProxy(_model(_plane()))
    with pytest.raises(ConfigError):
        proxy.set_friction(-0.1)
    with pytest.raises(ConfigError):
        proxy.set_stiffness(math.inf)
    with pytest.raises(ConfigError):
        proxy.reset((0.0, math.nan, 0.0))


# --- the three states and the normal -------------------------------------------------------


def test_the_three_states_on_a_plane():
    points = _plane()
    proxy = CloudProxy(_model(points))
    r1, r2 = DEFAULT.r1, DEFAULT.r2
    for height, state in (
        (0.5 * r1, ContactState.ENTRENCHED),
        (0.5 * (r1 + r2), ContactState.CONTACT),
        (r2 + 0.001, ContactState.FREE),
    ):
        at = np.array((0.01, -0.02, height))
        assert proxy.classify(at)[0] is state
        assert classify_reference(points, at, DEFAULT)[0] is state


def test_each_state_moves_the_proxy_as_g3_says():
    points = _grid(0.001, 0.05)  # exact grid: the normal above a grid point is +z
    one = dataclasses.replace(DEFAULT, max_substeps=1)
    proxy = CloudProxy(_model(points), one)
    d = one.step
    # entrenched: one step d out along n, whatever the HIP
    proxy.reset((0.0, 0.0, 0.5 * one.r1))
    state = proxy.render((0.0, 0.0, -0.01))
    assert state.state is ContactState.ENTRENCHED and state.substeps == 1
    np.testing.assert_allclose(state.normal, (0.0, 0.0, 1.0), atol=1e-12)
    np.testing.assert_allclose(state.proxy, (0.0, 0.0, 0.5 * one.r1 + d), atol=1e-12)
    # free: one step d towards the HIP
    proxy.reset((0.0, 0.0, 0.03))
    state = proxy.render((0.0, 0.0, 0.0))
    assert state.state is ContactState.FREE
    np.testing.assert_allclose(state.proxy, (0.0, 0.0, 0.03 - d), atol=1e-12)
    np.testing.assert_array_equal(state.normal, np.zeros(3))
    # in contact, the HIP below the proxy: inside the cone, the proxy stays
    proxy.reset((0.0, 0.0, 0.006))
    state = proxy.render((0.0, 0.0, 0.001))
    assert state.state is ContactState.CONTACT and state.substeps == 0
    np.testing.assert_array_equal(state.proxy, (0.0, 0.0, 0.006))
    np.testing.assert_allclose(state.force, (0.0, 0.0, one.stiffness * 0.005), atol=1e-9)


@given(
    st.floats(-0.02, 0.02),
    st.floats(-0.02, 0.02),
    st.floats(DEFAULT.r1 * 1.01, DEFAULT.r2 * 0.99),
    st.floats(0.0, 2 * math.pi),
    st.floats(0.0, 1.2),
)
def test_the_normal_on_a_plane_is_the_plane_normal(x, y, height, azimuth, tilt):
    # a tilted plane through the origin; the normal of eq. (11) above it
    normal = np.array(
        (math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth), math.cos(tilt))
    )
    u = np.cross(normal, (1.0, 0.0, 0.0) if abs(normal[0]) < 0.9 else (0.0, 1.0, 0.0))
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    grid = _grid(0.001, 0.04)
    points = grid[:, :1] * u + grid[:, 1:2] * w
    proxy = CloudProxy(_model(points))
    # above a grid point the neighbourhood is symmetric: exactly the plane normal (unless
    # a point lies right on the sphere R1 or R3, where rounding decides it is in or out)
    i, j = round(x / 0.001), round(y / 0.001)
    above = (i * 0.001) * u + (j * 0.001) * w + height * normal
    d2 = np.sum((points - above) ** 2, axis=1)
    assume(min(np.abs(d2 - DEFAULT.r1**2).min(), np.abs(d2 - DEFAULT.r3**2).min()) > 1e-12)
    state, estimate = proxy.classify(above)
    assert state is ContactState.CONTACT
    np.testing.assert_allclose(estimate, normal, atol=1e-9)
    # anywhere else, within a few degrees (the ring of points at R3 is not symmetric)
    _, estimate = proxy.classify(x * u + y * w + height * normal)
    assert math.degrees(math.acos(min(1.0, float(estimate @ normal)))) < 5.0


# --- friction ------------------------------------------------------------------------------


def _in_contact(mu: float) -> tuple[CloudProxy, np.ndarray]:
    """A proxy resting in contact above the centre of an exact grid (normal +z)."""
    params = dataclasses.replace(DEFAULT, friction=mu)
    proxy = CloudProxy(_model(_grid(0.001, 0.06)), params)
    rest = np.array((0.0, 0.0, 0.006))
    proxy.reset(rest)
    return proxy, rest


@given(st.floats(0.05, 1.0), st.floats(0.001, 0.01), st.floats(0.0, 0.999), st.floats(0.0, 2 * math.pi))
def test_the_proxy_sticks_inside_the_friction_cone(mu, depth, share, azimuth):
    proxy, rest = _in_contact(mu)
    offset = share * mu * depth  # tangential offset inside the cone
    hip = rest + np.array((offset * math.cos(azimuth), offset * math.sin(azimuth), -depth))
    state = proxy.render(hip)
    assert state.state is ContactState.CONTACT and state.substeps == 0
    np.testing.assert_array_equal(state.proxy, rest)
    # the force is the spring: its tangential share is at most µ of its normal one
    tangential = math.hypot(state.force[0], state.force[1])
    assert tangential <= mu * state.force[2] + 1e-9


@given(st.floats(0.05, 1.0), st.floats(0.001, 0.004), st.floats(0.01, 0.99), st.floats(0.0, 2 * math.pi))
def test_outside_the_cone_the_proxy_slides_until_the_hip_is_on_its_boundary(mu, depth, share, azimuth):
    proxy, rest = _in_contact(mu)
    offset = mu * depth + share * DEFAULT.step  # outside the cone by at most one step d
    hip = rest + np.array((offset * math.cos(azimuth), offset * math.sin(azimuth), -depth))
    state = proxy.render(hip)
    assert state.state is ContactState.CONTACT and state.substeps == 1
    # one move along the tangent, which put the HIP exactly on the cone's boundary
    n = state.normal  # the normal it moved by: +z, above the centre of the grid
    np.testing.assert_allclose(n, (0.0, 0.0, 1.0), atol=1e-12)
    u = hip - state.proxy
    un = float(u @ n)
    assert np.linalg.norm(u - un * n) == pytest.approx(mu * -un, abs=1e-12)
    assert state.proxy[2] == pytest.approx(rest[2], abs=1e-12)
    slid = state.proxy - rest
    assert float(slid[:2] @ (hip - rest)[:2]) > 0.0  # towards the HIP
    # the force then is on the cone: its tangential share is µ of its normal one
    assert math.hypot(state.force[0], state.force[1]) == pytest.approx(mu * state.force[2], rel=1e-9)


@given(st.floats(0.05, 1.0), st.floats(0.001, 0.004), st.floats(1.0, 8.0), st.floats(0.0, 2 * math.pi))
def test_a_longer_slide_takes_several_steps_and_ends_on_the_cone(mu, depth, steps, azimuth):
    proxy, rest = _in_contact(mu)
    offset = mu * depth + steps * DEFAULT.step  # outside the cone by up to 8 steps d
    hip = rest + np.array((offset * math.cos(azimuth), offset * math.sin(azimuth), -depth))
    state = proxy.render(hip)
    assert state.state is ContactState.CONTACT and 1 <= state.substeps <= math.ceil(steps) + 1
    # with the normal it last estimated, the HIP is on the cone or (where that normal tilted
    # after the last move) just inside it, or outside by less than SETTLE (which counts as on it) ...
    n = state.normal
    u = hip - state.proxy
    un = float(u @ n)
    assert np.linalg.norm(u - un * n) <= mu * -un + SETTLE
    # ... and on the ideal plane (normal +z) within the few degrees by which eq. (11) tilts
    tangential = math.hypot(*(hip - state.proxy)[:2])
    assert abs(tangential - mu * (state.proxy[2] - hip[2])) < math.tan(math.radians(3.0)) * 2 * depth


@given(st.floats(0.001, 0.01), st.floats(-0.004, 0.004), st.floats(-0.004, 0.004))
def test_without_friction_the_force_is_along_the_normal(depth, dx, dy):
    # (a slide of at most 5.7 mm: within one tick's 20 substeps of 0.5 mm)
    proxy, rest = _in_contact(0.0)
    state = proxy.render(rest + np.array((dx, dy, -depth)))
    assert state.state is ContactState.CONTACT
    magnitude = np.linalg.norm(state.force)
    assert magnitude > 0.0
    # along n, but for a tangential offset below SETTLE = 1 nm (which counts as no move)
    np.testing.assert_allclose(state.force / magnitude, state.normal, atol=SETTLE / depth + 1e-12)


def test_stiffness_and_friction_can_be_blended_in():
    proxy, rest = _in_contact(0.5)
    hip = rest + np.array((0.002, 0.0, -0.005))
    assert proxy.render(hip).substeps == 0  # 2 mm < 0.5 x 5 mm: sticks
    proxy.set_stiffness(1000.0)
    np.testing.assert_allclose(proxy.render(hip).force, 1000.0 * (rest - hip), atol=1e-12)
    proxy.set_friction(0.1)  # now 2 mm > 0.1 x 5 mm: slides
    assert proxy.render(hip).substeps >= 1
    assert (proxy.stiffness, proxy.friction) == (1000.0, 0.1)


# --- no pop-through --------------------------------------------------------------------------


def _sweep(proxy: CloudProxy, start: np.ndarray, direction: np.ndarray, length: float, speed: float):
    """The HIP from ``start`` along ``direction`` for ``length`` [m] at ``speed`` [m/s],
    1 kHz, then back; every tick's render state."""
    n = max(2, int(length / (speed * 1e-3)) + 1)
    path = start + np.linspace(0.0, length, n)[:, None] * direction
    return [proxy.render(h) for h in np.vstack([path, path[::-1]])]


@settings(max_examples=30, deadline=None)
@given(
    st.floats(0.0, math.radians(70.0)),
    st.floats(0.0, 2 * math.pi),
    st.floats(0.05, 3.0),
    st.sampled_from([0.0, 0.15, 1.0]),
    st.floats(-0.01, 0.01),
    st.floats(-0.01, 0.01),
)
def test_no_pop_through_a_plane(polar, azimuth, speed, mu, x0, y0):
    proxy = CloudProxy(_model(_plane()), dataclasses.replace(DEFAULT, friction=mu))
    direction = np.array(
        (math.sin(polar) * math.cos(azimuth), math.sin(polar) * math.sin(azimuth), -math.cos(polar))
    )
    half = 0.02 / math.cos(polar)  # from 2 cm above the plane to 2 cm below it, and back
    states = _sweep(proxy, np.array((x0, y0, 0.0)) - half * direction, direction, 2 * half, speed)
    heights = np.array([s.proxy[2] for s in states])
    assert heights.min() > 0.0  # never behind the surface
    # nor nearer to it than R1 allows between points 1.5 mm apart: sqrt(R1^2 - 1.35 mm^2) > R1 / 2
    assert heights.min() > 0.5 * DEFAULT.r1
    assert states[-1].state is ContactState.FREE  # and back out with the HIP
    np.testing.assert_allclose(states[-1].proxy, np.array((x0, y0, 0.0)) - half * direction, atol=1e-12)


@settings(max_examples=20, deadline=None)
@given(
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(lambda v: np.linalg.norm(v) > 0.1),
    st.floats(0.0, 0.8),
    st.floats(0.0, 2 * math.pi),
    st.floats(0.05, 3.0),
    st.sampled_from([0.0, 0.15, 1.0]),
)
def test_no_pop_through_a_sphere(direction, miss, turn, speed, mu):
    d = np.array(direction) / np.linalg.norm(direction)
    side = np.cross(d, (1.0, 0.0, 0.0) if abs(d[0]) < 0.9 else (0.0, 1.0, 0.0))
    side /= np.linalg.norm(side)
    side = math.cos(turn) * side + math.sin(turn) * np.cross(d, side)
    proxy = CloudProxy(_model(_sphere()), dataclasses.replace(DEFAULT, friction=mu))
    # a line past the centre at ``miss`` radii, from 3 cm outside the sphere right through it
    start = miss * SPHERE_RADIUS * side - (SPHERE_RADIUS + 0.03) * d
    states = _sweep(proxy, start, d, 2 * (SPHERE_RADIUS + 0.03), speed)
    radii = np.array([np.linalg.norm(s.proxy) for s in states])
    assert radii.min() > SPHERE_RADIUS  # never inside the sphere
    assert radii.min() > SPHERE_RADIUS + 0.5 * DEFAULT.r1  # nor nearer than R1 allows, as on the plane
    # (where the proxy ends is no invariant: a HIP driven fast through the centre leaves it
    # still sliding round the sphere, in contact, when the sweep ends)


# --- bounded, never NaN -------------------------------------------------------------------------

_coordinate = st.floats(-0.05, 0.05)
_cloud = st.lists(st.tuples(_coordinate, _coordinate, _coordinate), min_size=0, max_size=120)
_hip = st.one_of(
    st.tuples(_coordinate, _coordinate, _coordinate),
    st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
    st.tuples(st.floats(allow_nan=True, allow_infinity=True), _coordinate, _coordinate),
)


@settings(max_examples=60, deadline=None)
@given(_cloud, st.lists(_hip, min_size=1, max_size=40), st.floats(1.0, 1e6), st.floats(0.0, 10.0))
def test_the_force_is_bounded_and_never_nan(cloud, hips, stiffness, mu):
    params = CloudProxyParams(stiffness=stiffness, friction=mu, max_force=5.0)
    proxy = CloudProxy(_model(np.array(cloud).reshape(-1, 3)), params)
    for hip in hips:
        before = proxy.proxy
        state = proxy.render(hip)
        assert np.isfinite(state.force).all() and np.isfinite(state.proxy).all()
        assert np.linalg.norm(state.force) <= params.max_force * (1 + 1e-12)
        assert np.isfinite(state.normal).all()
        if not np.isfinite(hip).all():
            np.testing.assert_array_equal(state.force, np.zeros(3))
            if before is not None:
                np.testing.assert_array_equal(state.proxy, before)


def test_an_empty_cloud_and_a_nan_hip():
    model = CloudModel(deterministic=True)
    proxy = CloudProxy(model)
    state = proxy.render((0.1, 0.2, 0.3))
    np.testing.assert_array_equal(state.force, np.zeros(3))
    np.testing.assert_array_equal(state.proxy, (0.1, 0.2, 0.3))
    assert state.state is ContactState.FREE
    model.submit(_plane())
    proxy.reset((0.0, 0.0, 0.006))
    pressed = proxy.render((0.0, 0.0, 0.0))
    nan = proxy.render((math.nan, 0.0, 0.0))
    np.testing.assert_array_equal(nan.force, np.zeros(3))
    np.testing.assert_array_equal(nan.proxy, pressed.proxy)
    with pytest.raises(ConfigError):
        proxy.render((0.0, 0.0))
    # NaN points in a submitted cloud are dropped
    model.submit(np.array([[0.0, 0.0, 0.0], [math.nan, 0.0, 0.0]]))
    assert model.current().size == 1


# --- the fast path against the plain oracle ---------------------------------------------------------


def _clouds(rng: np.random.Generator) -> list[np.ndarray]:
    plane = _grid(0.0015, 0.04)
    noisy_plane = plane + rng.normal(0.0, 3e-4, plane.shape)
    noisy_sphere = _sphere_points(4000, 0.04) + rng.normal(0.0, 3e-4, (4000, 3))
    blob = rng.normal(0.0, 0.01, (500, 3))
    return [noisy_plane, noisy_sphere, blob]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2), st.integers(0, 2**32 - 1))
def test_classify_equals_the_reference(which, seed):
    rng = np.random.default_rng(seed)
    points = _clouds(np.random.default_rng(which))[which]
    proxy = CloudProxy(_model(points))
    for _ in range(40):
        at = points[rng.integers(len(points))] + rng.normal(0.0, 0.005, 3)
        state, normal = proxy.classify(at)
        ref_state, ref_normal = classify_reference(points, at, DEFAULT)
        assert state is ref_state
        np.testing.assert_allclose(normal, np.zeros(3) if ref_normal is None else ref_normal, atol=1e-12)


@pytest.mark.parametrize("mu", [0.0, 0.15, 1.0])
@pytest.mark.parametrize("which", [0, 1, 2])
def test_render_equals_the_reference_tick_by_tick(which, mu):
    rng = np.random.default_rng(10 + which)
    points = _clouds(np.random.default_rng(which))[which]
    model = _model(points)
    model.shift((0.01, -0.02, 0.003))  # the fast path works in the model's frame, the oracle in the world's
    world = model.current().world_points()
    params = dataclasses.replace(DEFAULT, friction=mu)
    proxy = CloudProxy(model, params)
    # a random walk of the HIP, tied to a point of the surface: pressing in and sliding
    anchor = world[rng.integers(len(world))]
    hip = anchor + np.array((0.0, 0.0, 0.015))
    velocity = np.zeros(3)
    previous = None
    seen: set[ContactState] = set()
    slid = 0
    for _ in range(1500):
        velocity = 0.97 * velocity + rng.normal(0.0, 3e-5, 3) + 0.002 * (anchor - hip)
        hip = hip + velocity
        state = proxy.render(hip)
        ref = render_reference(params, world, previous, hip)  # from the same proxy position
        assert state.state is ref.state
        assert state.substeps == ref.substeps
        np.testing.assert_allclose(state.proxy, ref.proxy, atol=1e-12)
        np.testing.assert_allclose(state.force, ref.force, atol=1e-8)
        np.testing.assert_allclose(state.normal, ref.normal, atol=1e-10)
        previous = state.proxy
        seen.add(state.state)
        slid += state.state is ContactState.CONTACT and state.substeps > 0
    assert ContactState.CONTACT in seen and slid > 10  # it did press in, and slide


# --- the model: the atomic swap, the shift ----------------------------------------------------------


def test_a_tick_during_a_rebuild_sees_the_old_snapshot_then_the_new_one():
    started, release = threading.Event(), threading.Event()

    def slow(points: np.ndarray):
        started.set()
        assert release.wait(10.0)
        return build_tree(points)

    old_points = _plane()  # z = 0
    new_points = _plane() + np.array((0.0, 0.0, 0.05))  # 5 cm higher
    with CloudModel(tree_builder=slow) as model:
        release.set()
        model.submit(old_points)
        assert model.wait(10.0)
        old = model.current()
        proxy = CloudProxy(model)
        proxy.reset((0.0, 0.0, 0.006))
        assert proxy.render((0.0, 0.0, 0.0)).state is ContactState.CONTACT
        release.clear()
        started.clear()
        model.submit(new_points)
        assert started.wait(10.0)  # the new tree is being built now
        during = proxy.render((0.0, 0.0, 0.0))
        assert model.current() is old
        assert during.state is ContactState.CONTACT  # the old plane
        release.set()
        assert model.wait(10.0)
        new = model.current()
        assert new.revision > old.revision
        np.testing.assert_array_equal(new.points, new_points)
        after = proxy.render((0.0, 0.0, 0.0))  # the new plane is 44 mm above the proxy: free space
        assert after.state is ContactState.FREE
    assert model.last_error is None


def test_the_newest_submission_wins_and_a_failed_build_keeps_the_old_model():
    model = CloudModel(deterministic=True)
    model.submit(_plane())
    first = model.current()
    model.rebuild_now(_sphere())
    assert model.current().revision == first.revision + 1
    assert model.current().size == len(_sphere())

    def broken(points: np.ndarray):
        raise MemoryError("no room")

    with CloudModel(tree_builder=broken) as failing:
        failing.submit(_plane())
        assert failing.wait(10.0)
        assert failing.current().size == 0 and isinstance(failing.last_error, MemoryError)
    with pytest.raises(ConfigError):
        failing.submit(_plane())  # closed
    with pytest.raises(ConfigError):
        model.submit(np.zeros((4, 2)))


def test_a_shift_moves_the_model_without_a_rebuild():
    model = _model(_plane())
    before = model.current()
    proxy = CloudProxy(model)
    proxy.reset((0.0, 0.0, 0.006))
    assert proxy.render((0.0, 0.0, 0.004)).state is ContactState.CONTACT
    after = model.shift((0.0, 0.0, 0.005))  # the plane comes up to 1 mm below the proxy
    assert after.tree is before.tree and after.revision == before.revision + 1
    np.testing.assert_allclose(after.offset, (0.0, 0.0, 0.005))
    state = proxy.render((0.0, 0.0, 0.004))  # entrenched: pushed out along n, up to contact
    assert state.state is ContactState.CONTACT and state.substeps >= 1
    assert state.proxy[2] > 0.005 + 0.5 * DEFAULT.r1
    with pytest.raises(ConfigError):
        model.shift((0.0, math.nan, 0.0))


# --- the real clouds -----------------------------------------------------------------------------------


def _real(name: str) -> np.ndarray:
    try:
        return read_pcd(data_file("pcl", name)).points
    except MissingData as exc:
        pytest.skip(str(exc))


# the bunny's 397 points are 6 mm apart (their nearest neighbours up to 10 mm): a larger
# proxy, so that it cannot slip between them (with R1 = 6 mm it does, at µ = 0)
_REAL = {
    "bunny.pcd": CloudProxyParams(r1=0.008, r3=0.025, step=0.001),
    "milk.pcd": DEFAULT,
    "table_scene_mug_stereo_textured.pcd": DEFAULT,
}


def _flat_patches(points: np.ndarray, count: int, rng: np.random.Generator, radius: float, rough: float):
    """``count`` places where the cloud is a full, flat patch within ``radius`` [m]: not
    at an edge of the cloud, nor on a narrow strip (a bunny's ear), where the proxy
    slides off; flat within ``rough`` [m]. Each as (centre, normal), the normal towards
    the origin (the camera of these single-view scans)."""
    tree = cKDTree(points)
    found: list[tuple[np.ndarray, np.ndarray]] = []
    for i in rng.permutation(len(points)):
        around = points[tree.query_ball_point(points[i], radius)]
        if len(around) < 20:
            continue
        mean = around.mean(axis=0)
        eigenvalues, vectors = np.linalg.eigh(np.cov((around - mean).T))
        spread = np.sqrt(np.maximum(eigenvalues, 0.0))
        # a full disc of radius r spreads r / 2 along each of its axes
        if spread[0] > rough or spread[1] < 0.4 * radius or np.linalg.norm(mean - points[i]) > radius / 4:
            continue
        normal = vectors[:, 0] if vectors[:, 0] @ points[i] < 0 else -vectors[:, 0]
        found.append((mean, normal))
        if len(found) == count:
            break
    return found


@pytest.mark.parametrize("name", sorted(_REAL))
def test_real_clouds_no_pop_through_and_bounded_force(name):
    points = _real(name)
    params = _REAL[name]
    model = _model(points)
    rng = np.random.default_rng(5)
    radius, rough = (0.03, 0.004) if name == "bunny.pcd" else (0.025, 0.002)
    patches = _flat_patches(points, 6, rng, radius, rough)
    assert len(patches) == 6
    for k, (centre, normal) in enumerate(patches):
        proxy = CloudProxy(model, dataclasses.replace(params, friction=(0.0, 0.15, 1.0)[k % 3]))
        speed = (0.05, 0.3, 1.5)[k % 3]
        # straight in along the patch's normal from 2 cm outside to 1 cm behind it, and back
        states = _sweep(proxy, centre + 0.02 * normal, -normal, 0.03, speed)
        for state in states:
            assert np.isfinite(state.force).all()
            assert np.linalg.norm(state.force) <= params.max_force * (1 + 1e-12)
            offset = state.proxy - centre
            if np.linalg.norm(offset - (offset @ normal) * normal) < radius - params.r3:
                assert offset @ normal > -params.r1  # on the patch: outside, within R1
        assert states[-1].state is ContactState.FREE


@pytest.mark.parametrize("name", sorted(_REAL))
def test_real_clouds_fast_path_equals_the_reference(name):
    points = _real(name)
    params = _REAL[name]
    proxy = CloudProxy(_model(points), params)
    rng = np.random.default_rng(6)
    for _ in range(30):
        at = points[rng.integers(len(points))] + rng.normal(0.0, 0.005, 3)
        state, normal = proxy.classify(at)
        ref_state, ref_normal = classify_reference(points, at, params)
        assert state is ref_state
        np.testing.assert_allclose(normal, np.zeros(3) if ref_normal is None else ref_normal, atol=1e-12)
    # and a few ticks pressing into the cloud, each from the same proxy position
    centre, normal = _flat_patches(points, 1, rng, 0.025, 0.004)[0]
    previous = None
    for hip in centre + np.linspace(0.02, -0.01, 60)[:, None] * normal:
        state = proxy.render(hip)
        ref = render_reference(params, points, previous, hip)
        assert state.state is ref.state
        np.testing.assert_allclose(state.proxy, ref.proxy, atol=1e-12)
        previous = state.proxy


# --- surface = "plane": the proxy rests R2 above a local plane fit -------------------------

PLANE_PROXY = CloudProxyParams(r1=0.005, band=0.005, r3=0.02, surface="plane", friction=0.2, stiffness=1500.0)


def _noisy_plane(normal: np.ndarray, seed: int = 0) -> np.ndarray:
    """A plane through the origin with unit ``normal``, 30 x 30 cm, points 4 mm apart (a ToF
    cloud at half a metre) with 0.3 mm of noise along the normal."""
    grid = _grid(0.004, 0.15)
    n = normal / np.linalg.norm(normal)
    u = np.cross(n, (0.0, 1.0, 0.0) if abs(n[1]) < 0.9 else (1.0, 0.0, 0.0))
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    noise = np.random.default_rng(seed).normal(0.0, 3e-4, len(grid))
    return grid[:, :1] * u + grid[:, 1:2] * v + noise[:, None] * n


def _slide(proxy: CloudProxy, n: np.ndarray, depth: float, length: float) -> list:
    """Lower the HIP from 2 cm above the plane to ``depth`` below the proxy's rest height
    (R2 above the plane), then drag it ``length`` [m] along the plane at 5 cm/s."""
    u = np.cross(n, (0.0, 1.0, 0.0))
    u /= np.linalg.norm(u)
    r2 = proxy.params.r2
    start = -0.5 * length * u
    out = []
    for h in np.linspace(0.02, r2 - depth, 400):
        out.append(proxy.render(start + h * n))
    for s in np.linspace(0.0, length, round(length / 5e-5)):
        out.append(proxy.render(start + s * u + (r2 - depth) * n))
    return out


def test_a_plane_proxy_rests_r2_above_the_points_while_it_slides():
    n = np.array((0.0, 0.0, 1.0))
    proxy = CloudProxy(_model(_noisy_plane(n)), PLANE_PROXY)
    ticks = _slide(proxy, n, 0.003, 0.1)
    touching = [s for s in ticks if s.state is not ContactState.FREE]
    heights = np.array([s.proxy @ n for s in touching])
    assert len(touching) > 1500
    np.testing.assert_allclose(heights, PLANE_PROXY.r2, atol=1.5e-4)  # the plane fit's noise
    f_n = np.array([s.force @ n for s in touching[-1000:]])
    np.testing.assert_allclose(f_n, PLANE_PROXY.stiffness * 0.003, rtol=0.06)


def test_the_published_proxy_sinks_into_its_band_while_it_slides():
    # why surface="plane" exists: on the same cloud the proxy of Sec. III-G ends up well
    # below R2 (anywhere in the band, and sinking), so the surface felt lies lower
    n = np.array((0.0, 0.0, 1.0))
    points = dataclasses.replace(PLANE_PROXY, surface="points")
    proxy = CloudProxy(_model(_noisy_plane(n)), points)
    ticks = _slide(proxy, n, 0.003, 0.1)
    heights = np.array([s.proxy @ n for s in ticks[-500:]])
    assert heights.mean() < points.r2 - 5e-4  # 0.7 mm after 10 cm here; 4-6 mm on the ToF cloud


def test_a_plane_proxy_keeps_the_friction_cone_on_a_tilted_plane():
    n = np.array((math.sin(0.3), 0.0, math.cos(0.3)))
    proxy = CloudProxy(_model(_noisy_plane(n, seed=1)), PLANE_PROXY)
    ticks = _slide(proxy, n, 0.003, 0.08)
    sliding = ticks[-800:]
    for s in sliding:
        np.testing.assert_allclose(s.normal, n, atol=0.02)  # the fit's normal
        f_n = float(s.force @ s.normal)
        f_t = float(np.linalg.norm(s.force - f_n * s.normal))
        assert f_t / f_n == pytest.approx(PLANE_PROXY.friction, rel=0.02)  # on the cone's rim
        true_n = float(s.force @ n)
        assert np.linalg.norm(s.force - true_n * n) / true_n == pytest.approx(PLANE_PROXY.friction, rel=0.08)


def test_a_plane_proxy_is_free_above_r2_and_stops_at_r2_when_it_falls():
    n = np.array((0.0, 0.0, 1.0))
    proxy = CloudProxy(_model(_noisy_plane(n)), PLANE_PROXY)
    above = proxy.render((0.0, 0.0, PLANE_PROXY.r2 + 0.002))
    assert above.state is ContactState.FREE
    np.testing.assert_array_equal(above.force, np.zeros(3))
    # a HIP far below: the proxy falls in steps of d and stops at R2, where it is in contact
    proxy.reset((0.0, 0.0, PLANE_PROXY.r2 + 0.002))
    for _ in range(3):
        state = proxy.render((0.0, 0.0, 0.0))
    assert state.state is ContactState.CONTACT
    assert state.proxy[2] == pytest.approx(PLANE_PROXY.r2, abs=1.5e-4)
    assert proxy.classify((0.0, 0.0, 0.5 * PLANE_PROXY.r1))[0] is ContactState.ENTRENCHED
    assert proxy.classify((0.5, 0.5, 0.0))[0] is ContactState.FREE  # no points within R3


def test_the_proxy_surface_is_validated():
    with pytest.raises(ConfigError, match="surface"):
        CloudProxyParams(surface="mesh")
