"""The input devices by name, as ``lagless console --device NAME`` takes them."""

from __future__ import annotations

from lagless.devices.base import InputDevice
from lagless.errors import ConfigError

__all__ = ["DEVICES", "open_device"]

DEVICES = ("browser", "gamepad", "spacemouse", "forcedimension", "touch")
"""The device names: the page's gizmo, then the devices on the operator's machine."""


def open_device(name: str) -> InputDevice:
    """Open the device ``name`` on this machine (the browser's is the console page's own);
    an unknown name, a missing library or a missing device is refused in one line."""
    if name == "gamepad":
        from lagless.devices.gamepad import GamepadDevice

        return GamepadDevice()
    if name == "spacemouse":
        from lagless.devices.spacemouse import SpaceMouseDevice

        return SpaceMouseDevice()
    if name == "forcedimension":
        from lagless.devices.forcedimension import ForceDimensionDevice

        return ForceDimensionDevice()
    if name == "touch":
        from lagless.devices.touch import TouchDevice

        return TouchDevice()
    if name == "browser":
        raise ConfigError("the browser device is the console page's gizmo: the console makes it")
    raise ConfigError(f"unknown device {name!r}; devices: {', '.join(DEVICES)}")
