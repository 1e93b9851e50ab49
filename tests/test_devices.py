"""The input devices' common layer (lagless.devices): the mapping's scaling, clutch, limits
and deadman, and the browser gizmo's events brought smoothly to the 1 kHz loop."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lagless.devices import BrowserDevice, BrowserParams, DeviceMapping, DeviceSample, MappingParams
from lagless.errors import ConfigError

HELD = (True, False)  # the deadman held, the clutch not
CLUTCH = (True, True)


def sample(x: float, buttons: tuple[bool, ...] = HELD, fresh: bool = True) -> DeviceSample:
    return DeviceSample(np.array([x, 0.0, 0.0]), np.array([0.1, 0.0, 0.0]), buttons, fresh)


def test_the_command_is_the_scaled_device_position_and_needs_the_deadman() -> None:
    mapping = DeviceMapping(MappingParams(scale=2.0, origin=(0.5, 0.0, 0.0), limits=(0.2, 0.2, 0.2)))
    out = mapping.update(sample(0.05))
    assert out.position == pytest.approx([0.6, 0.0, 0.0]) and out.velocity == pytest.approx([0.2, 0, 0])
    assert out.enabled
    assert not mapping.update(sample(0.05, (False, False))).enabled  # released: the robot holds
    assert not mapping.update(sample(0.05, HELD, fresh=False)).enabled  # stale input: the same


def test_the_clutch_holds_the_command_and_it_goes_on_without_a_jump() -> None:
    mapping = DeviceMapping(MappingParams(clutch_button=1))
    assert mapping.update(sample(0.04)).position[0] == pytest.approx(0.04)
    for x in (0.03, 0.0, -0.04):  # clutched: the hand brings the handle back
        held = mapping.update(sample(x, CLUTCH))
        assert held.clutched and held.position[0] == pytest.approx(0.04) and not held.velocity.any()
    assert mapping.update(sample(-0.04)).position[0] == pytest.approx(0.04)  # released: no jump
    assert mapping.update(sample(-0.02)).position[0] == pytest.approx(0.06)  # and on from there


@given(
    st.lists(
        st.tuples(st.floats(-1.0, 1.0), st.booleans(), st.booleans()),
        min_size=1,
        max_size=60,
    )
)
def test_the_command_never_leaves_its_box(readings: list[tuple[float, bool, bool]]) -> None:
    mapping = DeviceMapping(MappingParams(scale=3.0, limits=(0.1, 0.1, 0.1), clutch_button=1))
    for x, deadman, clutch in readings:
        out = mapping.update(sample(x, (deadman, clutch)))
        assert np.all(np.abs(out.position) <= 0.1 + 1e-12) and np.isfinite(out.velocity).all()
        assert out.enabled == deadman


def test_a_reading_that_is_not_finite_is_refused_and_releases_the_deadman() -> None:
    mapping = DeviceMapping()
    mapping.update(sample(0.02))
    out = mapping.update(sample(math.nan))
    assert not out.enabled and out.position[0] == pytest.approx(0.02) and mapping.rejected == 1


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({"scale": 0.0}, "scale must be"),
        ({"limits": (0.1, 0.0, 0.1)}, "limits must be"),
        ({"clutch_button": 0}, "different buttons"),
        ({"deadman_button": -1}, "deadman_button must be"),
    ],
)
def test_bad_mapping_parameters_are_refused_in_one_line(kwargs: dict[str, object], expected: str) -> None:
    with pytest.raises(ConfigError, match=expected):
        MappingParams(**kwargs)


def _drag(
    device: BrowserDevice,
    rate: float,
    seconds: float,
    path: Callable[[float], tuple[float, float, float]],
    jitter: float = 0.0,
) -> list[tuple[float, DeviceSample]]:
    """Events of ``path(t)`` at ``rate`` [Hz] (± ``jitter`` [s]), read at 1 kHz: the readings."""
    rng = np.random.default_rng(0)
    events = np.arange(0.0, seconds, 1.0 / rate)
    events = np.sort(events + rng.uniform(-jitter, jitter, len(events)))
    readings: list[tuple[float, DeviceSample]] = []
    k = 0
    for tick in range(round(seconds * 1000)):
        t = tick * 1e-3
        while k < len(events) and events[k] <= t:
            device.push(path(events[k]), (True, False), events[k])
            k += 1
        readings.append((t, device.read(t)))
    return readings


def test_the_drag_rate_is_measured_and_followed_smoothly() -> None:
    device = BrowserDevice()
    speed = 0.05  # [m/s] of a steady drag along x

    readings = _drag(device, 60.0, 2.0, lambda t: (speed * t, 0.0, 0.0), jitter=0.003)
    assert device.rate_hz == pytest.approx(60.0, rel=0.1)
    x = np.array([r.position[0] for _, r in readings])
    v = np.array([r.velocity[0] for _, r in readings])
    t = np.array([t for t, _ in readings])
    settled = (t > 0.5) & (t < 1.95)  # after the start, before the drag's end
    assert np.all(np.diff(x[settled]) >= -1e-12)  # a forward drag never steps back
    assert v[settled] == pytest.approx(speed, abs=0.005)  # at the drag's speed, not in steps
    # no jump in velocity: at most 15 % of the drag's speed per 1 ms tick, even at its
    # start from rest (0.005 m/s measured), a twenty-fifth once settled (0.002)
    assert np.abs(np.diff(v)).max() < 0.15 * speed and np.abs(np.diff(v[settled])).max() < 0.04 * speed
    lag = (speed * t[settled] - x[settled]) / speed
    assert np.median(lag) < 2.0 / 60  # about 1.5 event intervals behind (24 ms measured)
    assert all(r.fresh and r.buttons[0] for _, r in readings[20:])


def test_input_older_than_100_ms_releases_the_deadman() -> None:
    device = BrowserDevice(BrowserParams(stale_after=0.1))
    for k in range(30):
        device.push((0.01, 0.0, 0.0), (True,), k / 60)
    last = 29 / 60
    assert device.read(last + 0.099).buttons[0]
    late = device.read(last + 0.101)
    assert not late.fresh and not late.buttons[0]
    mapping = DeviceMapping()
    assert not mapping.update(late).enabled


def test_bad_events_are_refused_and_lose_nothing() -> None:
    device = BrowserDevice()
    assert device.push((0.01, 0.02, 0.03), (True,), 0.0)
    for bad in ((math.nan, 0.0, 0.0), (1.0, 2.0), "x", (math.inf, 0.0, 0.0)):
        assert not device.push(bad, (True,), 0.01)
    assert device.rejected == 4 and device.events == 1
    reading = device.read(0.02)
    assert np.isfinite(reading.position).all() and reading.position == pytest.approx([0.01, 0.02, 0.03])


def test_before_any_event_the_reading_is_not_fresh() -> None:
    reading = BrowserDevice().read(0.0)
    assert not reading.fresh and not any(reading.buttons) and not reading.position.any()
