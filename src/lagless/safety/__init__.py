"""The remote side's safety layer for live runs: watchdog, deadman switch, hard limits.

* :class:`CommandWatchdog` (:mod:`~lagless.safety.watchdog`): when valid commands stop for
  longer than ``timeout`` (0.25 s) the robot holds where it is, softly (200 N/m, at most
  10 N); when they return the target ramps back to the operator with a minimum-jerk blend
  (at least 0.5 s, at most 0.1 m/s), then follows again. :class:`~lagless.messages.Heartbeat` (type id 30)
  keeps it alive between rare commands.
* :class:`Deadman` (:mod:`~lagless.safety.deadman`): the ``enable`` field of every
  :class:`~lagless.messages.OperatorCommand`; released, the robot holds at once, and
  re-synchronises on re-enable as after an outage.
* :class:`CommandLimits` (:mod:`~lagless.safety.limits`): every target's speed (0.25 m/s)
  and acceleration (20 m/s^2) are bounded, the target is kept in the workspace box
  (±0.14 m around home), the force's magnitude is clamped (20 N), and a non-finite target
  or force becomes a hold.
* :class:`SafeRemoteSide` (:mod:`~lagless.safety.side`): composes them around a
  :class:`~lagless.remote.RemoteSide`'s controller and endpoint; a scenario schedules
  ``safe.control`` in place of ``remote.control``.
* :class:`SafeCommandedSide` (:mod:`~lagless.safety.commanded`): the same for a side with a
  control step of its own (a model-mediated side), which it keeps, feeding it the safe
  target as its command and making its force safe before the drives.

Each module's docstring gives its defaults and the reasons for them. The liveness message,
:class:`~lagless.messages.Heartbeat`, is one of the core's messages.
"""

from lagless.safety.commanded import CommandedSide, SafeCommandedSide
from lagless.safety.deadman import Deadman
from lagless.safety.limits import CommandLimits, LimitState, clamp_norm, is_finite3
from lagless.safety.side import Actuated, CartesianSide, SafeRemoteSide, SafetyParams
from lagless.safety.watchdog import CommandWatchdog, SafeTarget, SafetyState, WatchdogParams

__all__ = [
    "Actuated",
    "CartesianSide",
    "CommandLimits",
    "CommandWatchdog",
    "CommandedSide",
    "Deadman",
    "LimitState",
    "SafeCommandedSide",
    "SafeRemoteSide",
    "SafeTarget",
    "SafetyParams",
    "SafetyState",
    "WatchdogParams",
    "clamp_norm",
    "is_finite3",
]
