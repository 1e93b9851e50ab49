"""Which environment model the operator sees and feels (Fig. 3 of the space paper).

The local side holds two models of the free-floating object: the *propagated* model (the
delayed vision state integrated forward over the round-trip delay; free space only) and the
*local* model (the same dynamics with contact mechanics; no delayed data). The rules:

* at the start, the propagated model is shown;
* on contact between the virtual robot and the displayed object, the local model is reset
  to the propagated model's current state (so the switch has no jump) and takes over;
* when contact ends, the local model stays until one round-trip delay has passed without
  contact, then the propagated model (which has, by then, received the data of the contact's
  outcome) takes over again; a new contact within that time keeps the local model.

:class:`ModelSwitch` is that state machine; it holds no model itself: :meth:`update` says
which model to show this sample and whether the local model must be reset first.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import NamedTuple

from lagless.config import check_range

__all__ = ["ActiveModel", "ModelSwitch", "SwitchStep"]


class ActiveModel(Enum):
    """The model shown and felt."""

    PROPAGATED = "propagated"
    LOCAL = "local"


class SwitchStep(NamedTuple):
    """One sample's decision: the model to use, and whether the local model is to be reset
    to the propagated state now (the switch into contact)."""

    model: ActiveModel
    reset_local: bool


class ModelSwitch:
    """Fig. 3's switching rule; ``round_trip``: the round-trip delay T_d [s]."""

    def __init__(self, round_trip: float) -> None:
        check_range("round_trip [s]", round_trip, 0.0, 3600.0)
        self.round_trip = float(round_trip)
        self.model = ActiveModel.PROPAGATED
        self.switches = 0  # switches into the local model so far
        self._released = -math.inf  # when contact last ended [s]

    def update(self, t: float, in_contact: bool) -> SwitchStep:
        """The decision at time ``t`` [s], the virtual robot touching the shown object or not."""
        if self.model is ActiveModel.PROPAGATED:
            if in_contact:  # propagated → local, the local model starting from the propagated state
                self.model = ActiveModel.LOCAL
                self.switches += 1
                self._released = math.inf
                return SwitchStep(ActiveModel.LOCAL, True)
            return SwitchStep(ActiveModel.PROPAGATED, False)
        if in_contact:
            self._released = math.inf
        elif self._released == math.inf:
            self._released = t  # contact just ended: the round trip starts now
        if t - self._released >= self.round_trip:  # local → propagated, one round trip after contact
            self.model = ActiveModel.PROPAGATED
            self._released = -math.inf
        return SwitchStep(self.model, False)
