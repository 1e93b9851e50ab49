"""Input devices for a person at the operator's side, behind one interface.

:class:`~lagless.devices.base.InputDevice` is what every device gives: its handle's position
and velocity in device coordinates [m, m/s], its buttons, and ``send_force`` [N] (a no-op
where it has no motors). :class:`~lagless.devices.mapping.DeviceMapping` turns a device's
readings into the operator's commanded position: workspace scaling, a clutch, limits, and
the deadman rule (unless the deadman is held, the command is not enabled and the robot
holds). :class:`~lagless.devices.browser.BrowserDevice` is a gizmo dragged on a web page:
its events come at the browser's rate and are brought smoothly to the 1 kHz loop.
"""

from lagless.devices.base import DeviceSample, InputDevice
from lagless.devices.browser import BrowserDevice, BrowserParams
from lagless.devices.mapping import DeviceMapping, MappedInput, MappingParams

__all__ = [
    "BrowserDevice",
    "BrowserParams",
    "DeviceMapping",
    "DeviceSample",
    "InputDevice",
    "MappedInput",
    "MappingParams",
]
