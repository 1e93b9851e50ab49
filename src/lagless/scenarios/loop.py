"""The operator's side of a scenario's tick: the hand acts, the local side renders, the
device moves. Shared by every scenario with a simulated operator on a haptic device."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from lagless.clock import TICK, Scheduler
from lagless.local import LocalSide

__all__ = ["Hand", "OperatorLoop"]


class Hand(Protocol):
    """A simulated operator: the force of the hand on the handle."""

    def hand_force(
        self, t: float, position: np.ndarray, velocity: np.ndarray, felt_force: np.ndarray
    ) -> np.ndarray:
        """The hand's force [N] at ``t`` [s] on a handle at position [m] and velocity [m/s],
        feeling ``felt_force`` [N]."""
        ...


class OperatorLoop:
    """Schedules, every haptic tick and in this order: the operator's hand, the local side,
    and the device's motion under both.

    operator: the simulated operator; local: the local side (it owns the device)
    hand_mass: the mass of the hand moving with the handle [kg]
    """

    def __init__(self, operator: Hand, local: LocalSide, hand_mass: float) -> None:
        self.operator = operator
        self.local = local
        self.device = local.device
        self.hand_mass = hand_mass
        self.hand_force = np.zeros(3)  # the hand's force this tick [N]

    def _operate(self, tick: int, t: float) -> None:
        d = self.device
        self.hand_force = self.operator.hand_force(t, d.position, d.velocity, d.force)

    def _move(self, tick: int, t: float) -> None:
        self.device.step_inplace(TICK, self.hand_force, self.local.motor_force, self.hand_mass)

    def add_to(self, scheduler: Scheduler) -> None:
        """Add the components "operator", "local" and "device" to ``scheduler``."""
        scheduler.add("operator", "haptics", self._operate)
        scheduler.add("local", "haptics", self.local.step)
        scheduler.add("device", "haptics", self._move)
