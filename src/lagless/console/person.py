"""A person at the operator's side: the input device takes the simulated operator's place.

:class:`PersonLoop` schedules what :class:`~lagless.scenarios.loop.OperatorLoop` schedules
for a simulated operator, every haptic tick and in the same order: the handle is read from
the person's :class:`~lagless.devices.InputDevice` through a
:class:`~lagless.devices.DeviceMapping` (scaling, clutch, limits, deadman) into the local
side's device state; the local side renders and sends as ever; the force it asks for goes
to the person's device (``send_force``; a device without motors shows it only on the page).
The deadman's state goes out with each command (``OperatorCommand.enable``): released, the
robot side's safety layer holds the robot.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lagless.clock import Scheduler
from lagless.devices import DeviceMapping, InputDevice, MappedInput
from lagless.local import LocalSide

__all__ = ["PersonLoop"]


class PersonLoop:
    """The person's tick at the operator's side (module notes).

    device: the person's input device
    mapping: from its readings to the command
    local: the local side (its device model holds the state the feedback reads)
    clock: the wall clock the input device is read with [s] (the loop's own time is the
        simulated one)
    """

    def __init__(
        self, device: InputDevice, mapping: DeviceMapping, local: LocalSide, clock: Callable[[], float]
    ) -> None:
        self.input = device
        self.mapping = mapping
        self.local = local
        self.clock = clock
        self.last = MappedInput(mapping.position.copy(), np.zeros(3), False, False)

    def _read(self, tick: int, t: float) -> None:
        self.last = mapped = self.mapping.update(self.input.read(self.clock()))
        device = self.local.device
        device.position = mapped.position.copy()
        device.velocity = mapped.velocity.copy()
        device.enabled = mapped.enabled

    def _display(self, tick: int, t: float) -> None:
        device = self.local.device
        device.force = device.saturate(self.local.motor_force)
        self.input.send_force(device.force)

    def add_to(self, scheduler: Scheduler) -> None:
        """Add the components "operator", "local" and "device" to ``scheduler``."""
        scheduler.add("operator", "haptics", self._read)
        scheduler.add("local", "haptics", self.local.step)
        scheduler.add("device", "haptics", self._display)
