"""A person at the operator's side: the input device takes the simulated operator's place.

:class:`PersonLoop` schedules what :class:`~lagless.scenarios.loop.OperatorLoop` schedules
for a simulated operator, every haptic tick and in the same order: the handle is read from
the person's :class:`~lagless.devices.InputDevice` through a
:class:`~lagless.devices.DeviceMapping` (scaling, clutch, limits, deadman) into the local
side's device state; the local side renders and sends as ever; the force it asks for goes
to the person's device (``send_force``; a device without motors shows it only on the page).
The deadman's state goes out with each command (``OperatorCommand.enable``): released, the
robot side's safety layer holds the robot. Each reading goes to an
:class:`~lagless.console.input_log.InputLog`, if given, for the run to be replayed.

Simplification: a person's hand force is not measured (no force sensor in the handle), so
the ``hand_force`` the halves record is zero.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from lagless.clock import Scheduler
from lagless.console.input_log import InputLog
from lagless.devices import DeviceMapping, InputDevice, MappedInput, MappingParams
from lagless.local import LocalSide

__all__ = ["PersonLoop", "seat_person"]


class PersonLoop:
    """The person's tick at the operator's side (module notes).

    device: the person's input device
    mapping: from its readings to the command
    local: the local side (its device model holds the state the feedback reads)
    clock: the wall clock the input device is read with [s] (the loop's own time is the
        simulated one)
    log: where each reading is kept (None: nowhere)
    """

    def __init__(
        self,
        device: InputDevice,
        mapping: DeviceMapping,
        local: LocalSide,
        clock: Callable[[], float],
        log: InputLog | None = None,
    ) -> None:
        self.input = device
        self.mapping = mapping
        self.local = local
        self.clock = clock
        self.log = log
        self.last = MappedInput(mapping.position.copy(), np.zeros(3), False, False)
        self.hand_force = np.zeros(3)  # not measured (module notes) [N]
        self.read_at = float("nan")  # the wall-clock instant of the last reading [s]

    def _read(self, tick: int, t: float) -> None:
        self.read_at = now = self.clock()
        sample = self.input.read(now)
        if self.log is not None:
            self.log.add(sample)
        self.last = mapped = self.mapping.update(sample)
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


def seat_person(
    half: Any, device: InputDevice, clock: Callable[[], float], log: InputLog | None = None
) -> PersonLoop:
    """Put ``device``'s person in the place of the simulated operator of the operator's
    ``half`` (its ``hands``, which its schedule adds), the command kept in the half's device
    workspace; returns the person's loop. Call it before the half is scheduled."""
    if not hasattr(half, "hands"):
        raise TypeError(f"{type(half).__name__} has no simulated operator to take the place of")
    reach = half.local.device.params.workspace
    person = PersonLoop(device, DeviceMapping(MappingParams(limits=reach)), half.local, clock, log)
    half.hands = person
    return person
