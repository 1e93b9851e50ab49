"""The device adapters against fakes of their libraries' APIs (no device is here): each
fake records the calls and feeds motion. Positions and forces turn between the device's
frame and the console's, forces reach the motors clamped and finite, the servo threads run
and stop with zero force, the deadman and clutch buttons come first, and a missing library
or device is refused in one line."""

from __future__ import annotations

import threading
import time
from collections import namedtuple
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.devices.forcedimension import ForceDimensionDevice
from lagless.devices.gamepad import GamepadDevice
from lagless.devices.haptic import AXES_FORCE_DIMENSION, AXES_OPENHAPTICS, AxisMap, ServoState
from lagless.devices.optional import import_optional
from lagless.devices.rate import RateIntegrator, RateParams
from lagless.devices.registry import open_device
from lagless.devices.spacemouse import SpaceMouseDevice
from lagless.devices.touch import TouchDevice
from lagless.errors import ConfigError


def _wait(condition: Any, timeout: float = 2.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.002)
    return False


# --- rate control: the gamepad and the SpaceMouse -------------------------------------------


def test_a_held_deflection_moves_at_its_speed_and_stops_at_the_reach() -> None:
    rate = RateIntegrator(RateParams(max_speed=0.1, dead_zone=0.1, reach=(0.08, 0.08, 0.08)))
    for k in range(501):  # 0.5 s at 1 kHz, full deflection in +x, a tenth (the dead zone) in y
        rate.step((1.0, 0.1, -0.55), k * 0.001)
    assert rate.position == pytest.approx([0.05, 0.0, -0.025], abs=1e-9)
    assert rate.velocity == pytest.approx([0.1, 0.0, -0.05])
    for k in range(501, 1501):
        rate.step((1.0, 0.0, 0.0), k * 0.001)
    assert rate.position[0] == pytest.approx(0.08) and rate.velocity[0] == 0.0  # at the wall
    rate.step((np.nan, 0.0, 0.0), 1.501)
    assert (rate.velocity == 0).all() and rate.position[0] == pytest.approx(0.08)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=200))
def test_rate_control_never_leaves_its_box(deflections: list[tuple[float, float, float]]) -> None:
    rate = RateIntegrator(RateParams(max_speed=2.0, reach=(0.01, 0.02, 0.03)))
    for k, d in enumerate(deflections):
        rate.step(d, 0.01 * k)
        assert (np.abs(rate.position) <= np.array([0.01, 0.02, 0.03]) + 1e-15).all()


class FakeJoystick:
    def __init__(self) -> None:
        self.axes = [0.0] * 6
        self.pressed = [0] * 12
        self.calls: list[str] = []

    def init(self) -> None:
        self.calls.append("init")

    def get_numaxes(self) -> int:
        return len(self.axes)

    def get_axis(self, i: int) -> float:
        return self.axes[i]

    def get_numbuttons(self) -> int:
        return len(self.pressed)

    def get_button(self, i: int) -> int:
        return self.pressed[i]


def fake_pygame(pads: int = 1) -> SimpleNamespace:
    stick = FakeJoystick()
    calls: list[str] = []
    joystick = SimpleNamespace(
        init=lambda: calls.append("joystick.init"), get_count=lambda: pads, Joystick=lambda i: stick
    )
    return SimpleNamespace(
        init=lambda: calls.append("init"),
        quit=lambda: calls.append("quit"),
        joystick=joystick,
        event=SimpleNamespace(pump=lambda: calls.append("pump")),
        stick=stick,
        calls=calls,
    )


def test_the_gamepad_sticks_move_the_handle_and_its_shoulders_are_deadman_and_clutch() -> None:
    lib = fake_pygame()
    pad = GamepadDevice(RateParams(max_speed=0.1, dead_zone=0.0), library=lib)
    lib.stick.axes[1] = -1.0  # left stick up: +x
    lib.stick.axes[3] = 0.5  # right stick down: -z
    lib.stick.pressed[4] = 1  # left shoulder: the deadman
    for k in range(201):
        sample = pad.read(k * 0.001)
    assert sample.position == pytest.approx([0.02, 0.0, -0.01])
    assert sample.buttons == (True, False) and sample.fresh
    assert lib.calls.count("pump") == 201  # SDL's events pumped at each read
    pad.close()
    pad.close()
    assert lib.calls.count("quit") == 1 and not pad.read(1.0).fresh


def test_no_gamepad_is_refused_in_one_line() -> None:
    lib = fake_pygame(pads=0)
    with pytest.raises(ConfigError, match="no gamepad found"):
        GamepadDevice(library=lib)
    assert "quit" in lib.calls


SpaceState = namedtuple("SpaceState", "t x y z roll pitch yaw buttons")


def test_the_spacemouse_cap_moves_the_handle_and_its_buttons_are_deadman_and_clutch() -> None:
    state = {"now": SpaceState(0.0, 0.0, 1.0, 0.0, 0.3, 0.0, 0.0, [1, 1])}
    closed: list[bool] = []
    handle = SimpleNamespace(read=lambda: state["now"], close=lambda: closed.append(True))
    lib = SimpleNamespace(open=lambda: handle)
    mouse = SpaceMouseDevice(RateParams(max_speed=0.05, dead_zone=0.0), library=lib)
    for k in range(101):
        sample = mouse.read(k * 0.001)
    assert sample.position == pytest.approx([0.0, 0.005, 0.0])  # the cap's rotation is not used
    assert sample.buttons == (True, True)
    mouse.close()
    assert closed == [True]
    with pytest.raises(ConfigError, match="no SpaceMouse found"):
        SpaceMouseDevice(library=SimpleNamespace(open=lambda: None))


# --- haptic devices: Force Dimension and the Touch -------------------------------------------


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3))
def test_the_motors_get_a_finite_force_within_the_limit(force: list[float]) -> None:
    state = ServoState(max_force=3.0)
    state.want(np.array(force))
    sent = state.force()
    assert np.isfinite(sent).all() and np.linalg.norm(sent) <= 3.0 + 1e-12


def test_a_force_lapses_once_the_console_stops_asking_and_axis_maps_are_rotations() -> None:
    state = ServoState(max_force=3.0, force_timeout=0.02)
    state.want([1.0, 0.0, 0.0])
    assert state.force()[0] == 1.0
    assert _wait(lambda: state.force()[0] == 0.0, 0.5)
    for rows in (AXES_FORCE_DIMENSION, AXES_OPENHAPTICS):
        axes = AxisMap(rows)
        v = np.array([0.1, -0.2, 0.3])
        assert axes.to_device(axes.to_console(v)) == pytest.approx(v)
    with pytest.raises(ConfigError, match="rotation"):
        AxisMap(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)))  # a mirror


class FakeDhd:
    """forcedimension_core.dhd's calls the adapter makes, recorded; the handle at
    ``position`` (the SDK's frame) [m]."""

    def __init__(self, opens: bool = True) -> None:
        self.opens = opens
        self.position = [0.01, 0.02, 0.03]
        self.velocity = [0.0, 0.1, 0.0]
        self.mask = 0b01
        self.forces: list[list[float]] = []
        self.cycles = 0
        self.calls: list[str] = []
        self.lock = threading.Lock()

    def open(self) -> int:
        self.calls.append("open")
        return 0 if self.opens else -1

    def errorGetLastStr(self) -> str:
        return "no device found"

    def enableForce(self, enable: bool) -> int:
        self.calls.append(f"enableForce({enable})")
        return 0

    def getPosition(self, out: list[float]) -> int:
        out[:] = self.position
        return 0

    def getLinearVelocity(self, out: list[float]) -> int:
        out[:] = self.velocity
        return 0

    def getButtonMask(self) -> int:
        return self.mask

    def setForce(self, f: list[float]) -> int:
        with self.lock:
            self.forces.append(list(f))
            self.cycles += 1
        return 0

    def close(self) -> int:
        self.calls.append("close")
        return 0


def test_a_force_dimension_device_is_served_by_its_own_thread() -> None:
    dhd = FakeDhd()
    device = ForceDimensionDevice(max_force=5.0, library=dhd)
    try:
        assert _wait(lambda: device.read(0.0).fresh)
        sample = device.read(0.0)
        assert sample.position == pytest.approx([-0.01, -0.02, 0.03])  # x toward the operator: -x here
        assert sample.velocity == pytest.approx([0.0, -0.1, 0.0])
        assert sample.buttons == (True, False)
        device.send_force(np.array([10.0, 0.0, 0.0]))  # over the limit: clamped
        assert _wait(lambda: dhd.forces[-1][0] != 0.0)
        assert dhd.forces[-1] == pytest.approx([-5.0, 0.0, 0.0])  # in the SDK's frame
        device.send_force(np.array([np.nan, 0.0, 0.0]))
        assert _wait(lambda: dhd.forces[-1] == [0.0, 0.0, 0.0])
        cycles = dhd.cycles
        time.sleep(0.2)
        assert dhd.cycles - cycles > 20  # a servo loop of its own (1 kHz asked; a busy machine runs slower)
    finally:
        device.close()
    assert dhd.forces[-1] == [0.0, 0.0, 0.0] and dhd.calls[-2:] == ["enableForce(False)", "close"]
    device.close()  # idempotent
    with pytest.raises(ConfigError, match="no Force Dimension device opened: no device found"):
        ForceDimensionDevice(library=FakeDhd(opens=False))


class FakeOpenHaptics:
    """pyOpenHaptics' parts: a HapticDevice whose scheduler calls the callback at about
    1 kHz in a thread, the stylus at ``position`` (OpenHaptics' frame) [mm]."""

    def __init__(self) -> None:
        self.position = [10.0, 20.0, 30.0]
        self.mask = 0b10
        self.forces: list[list[float]] = []
        self.hd = SimpleNamespace(
            get_transform=lambda: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [*self.position, 1]],
            get_buttons=lambda: self.mask,
            set_force=self.forces.append,
        )
        self.opened: list[dict[str, Any]] = []

    def hd_callback(self, fn: Any) -> Any:
        return fn

    def HapticDevice(self, device_name: str, callback: Any, scheduler_type: str) -> Any:
        stop = threading.Event()

        def serve() -> None:
            while not stop.wait(0.001):
                callback()

        threading.Thread(target=serve, daemon=True).start()
        self.opened.append({"name": device_name, "scheduler": scheduler_type})
        return SimpleNamespace(close=stop.set)


def test_a_touch_is_served_by_the_openhaptics_scheduler_in_metres() -> None:
    lib = FakeOpenHaptics()
    device = TouchDevice(max_force=3.3, library=lib)
    try:
        assert _wait(lambda: device.read(0.0).fresh)
        sample = device.read(0.0)
        assert sample.position == pytest.approx([-0.03, -0.01, 0.02])  # mm to m, z toward the operator
        assert sample.buttons == (False, True)  # the second button is the clutch
        lib.position = [10.0, 20.0, 40.0]  # the stylus moves toward the operator
        assert _wait(lambda: device.read(0.0).velocity[0] < -0.05)
        device.send_force(np.array([0.0, 0.0, 1.0]))  # up
        assert _wait(lambda: lib.forces[-1] == pytest.approx([0.0, 1.0, 0.0]))  # y up in OpenHaptics
    finally:
        device.close()
    assert lib.opened == [{"name": "Default Device", "scheduler": "async"}]


def test_a_missing_library_or_an_unknown_device_is_refused_in_one_line() -> None:
    with pytest.raises(
        ConfigError, match=r"this device needs no_such_library: pip install 'lagless\[touch\]'"
    ):
        import_optional("no_such_library", "touch")
    with pytest.raises(ConfigError, match="unknown device 'wand'; devices: browser, gamepad"):
        open_device("wand")
