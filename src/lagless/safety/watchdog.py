"""The command watchdog: hold softly when commands stop, re-synchronise without a jump.

Fed the arrival of every valid operator command (:meth:`CommandWatchdog.on_command`) and
of every :class:`~lagless.messages.Heartbeat` (:meth:`CommandWatchdog.on_heartbeat`), and asked every control
tick for the robot's target (:meth:`CommandWatchdog.target`), the watchdog is in one of
three states (:class:`SafetyState`):

* ``ACTIVE``: the target is the newest command (held as it is between arrivals);
* ``HOLDING``: no valid command or heartbeat arrived for longer than ``timeout`` (or the
  enable input was released): the target is the measured position at that moment, at
  rest, and the robot is held there softly, with ``hold_stiffness`` and a force of at most
  ``hold_force_limit`` in magnitude (:attr:`SafeTarget.force_limit`); so a robot that was
  pushing on something stops pushing, and one that is pushed gives way;
* ``RESYNC``: commands are back (newer than the hold, enabled): the target blends from the
  held position to the live command with the minimum-jerk profile
  ``s(τ) = 10τ³ - 15τ⁴ + 6τ⁵`` over ``T = max(ramp_time, 1.875 d / ramp_speed)``, ``d`` the
  distance from the held position to the command at the start, and the controller's
  stiffness and force bound blend from the hold's to the normal ones with the same
  ``s`` (:attr:`SafeTarget.weight`); then ``ACTIVE``. The blend's own speed is at most
  ``ramp_speed``, plus up to 2.875 times the operator's speed while the operator moves.

A timeout is measured between *arrivals* on the remote clock, so it needs no synchronised
clocks and does not grow with the link's delay; a constant delay only shifts everything.

Defaults and why:

* ``timeout`` 0.25 s: long enough to ride through the loss bursts of a Wi-Fi or Internet
  path (tens of ms, rarely 100-200 ms) without toggling, short enough that the robot goes
  soft well before a human over a 0.5-2 s loop could notice the outage and react. It must
  be several command periods (a command rate of 20 Hz or more gives at least 5).
* ``hold_stiffness`` 200 N/m: holds the tool against small disturbances (1 cm under 2 N),
  a seventh of the normal 1500 N/m, so the hold relieves a contact the robot was pressing
  and yields to a person pushing it. The damping stays the controller's own (it only
  dissipates energy, and it is what brings a moving robot to rest).
* ``hold_force_limit`` 10 N: half the wall robot's 20 N drive rating; it must exceed the
  robot's gravity compensation (0.5 kg × 9.81 m/s^2 = 4.9 N) with margin for the hold's
  spring and damper.
* ``ramp_time`` 0.5 s and ``ramp_speed`` 0.1 m/s: a smooth, visibly slow return that an
  operator can follow and abort; an offset of up to 27 mm takes the 0.5 s, a larger one
  proportionally longer (a 10 cm offset about 1.9 s).

:class:`~lagless.messages.Heartbeat` (type id 30) is the liveness message for an operator station that sends
commands rarely: a heartbeat keeps the watchdog ``ACTIVE`` (on the last command) but never
re-synchronises it after a hold, which takes a fresh command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

from lagless.config import check, param
from lagless.safety.limits import Vec3, is_finite3

__all__ = ["CommandWatchdog", "SafeTarget", "SafetyState", "WatchdogParams"]

_ZERO: Vec3 = (0.0, 0.0, 0.0)


class SafetyState(IntEnum):
    """The watchdog's state (an integer, so it can be recorded as a number)."""

    ACTIVE = 0
    HOLDING = 1
    RESYNC = 2


class SafeTarget(NamedTuple):
    """What the controller is given this tick.

    position: target position [m]
    velocity: target (feed-forward) velocity [m/s]
    state: the watchdog's state
    force_limit: bound on the force magnitude [N] (``inf`` when ``ACTIVE`` and no active
        limit was given to the watchdog)
    weight: blend of the normal controller (1) and the hold controller (0): the controller's
        stiffness is ``weight * K + (1 - weight) * hold_stiffness``
    """

    position: Vec3
    velocity: Vec3
    state: SafetyState
    force_limit: float
    weight: float


@dataclass(frozen=True)
class WatchdogParams:
    """The command watchdog's parameters (see the module docstring for the defaults)."""

    timeout: float = param(
        0.25,
        "s",
        "longest gap between valid commands or heartbeats before the robot holds",
        low=0.002,
        high=60.0,
    )
    hold_stiffness: float = param(200.0, "N/m", "robot stiffness while holding", low=0.0, high=1e5)
    hold_force_limit: float = param(
        10.0, "N", "bound on the robot force's magnitude while holding", low=0.1, high=1e4
    )
    ramp_time: float = param(
        0.5,
        "s",
        "shortest re-synchronisation ramp from the hold to the returning command",
        low=0.01,
        high=60.0,
    )
    ramp_speed: float = param(
        0.1,
        "m/s",
        "peak speed of the re-synchronisation ramp (a far command takes longer)",
        low=1e-3,
        high=10.0,
    )

    def __post_init__(self) -> None:
        check(self)


def _smoothstep(tau: float) -> tuple[float, float]:
    """The minimum-jerk profile s(τ) and ds/dτ, τ in [0, 1]."""
    t2 = tau * tau
    return t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)), 30.0 * t2 * (1.0 + tau * (-2.0 + tau))


class CommandWatchdog:
    """Hold softly when commands stop; re-synchronise without a jump when they return.

    params: the timeout, hold and ramp parameters
    active_force_limit: the force bound [N] when ``ACTIVE`` (the limits' ``max_force``); the
        bound blends from ``hold_force_limit`` to it during ``RESYNC``

    It starts ``HOLDING`` where the robot is at the first :meth:`target` call, so the first
    commands re-synchronise to wherever the operator's device is. Times are the remote
    side's clock [s], non-decreasing.
    """

    def __init__(self, params: WatchdogParams | None = None, active_force_limit: float = math.inf) -> None:
        self.params = WatchdogParams() if params is None else params
        self.active_force_limit = active_force_limit
        self.state = SafetyState.HOLDING
        self.timeouts = 0  # ACTIVE or RESYNC → HOLDING because commands stopped
        self.releases = 0  # ... because the enable input was released
        self.resyncs = 0  # HOLDING → RESYNC
        self.rejected = 0  # commands refused (non-finite)
        self._alive = -math.inf  # last arrival of a valid command or heartbeat [s]
        self._cmd_time = -math.inf  # last arrival of a valid command [s]
        self._cmd: Vec3 = _ZERO
        self._cmd_vel: Vec3 = _ZERO
        self._hold: Vec3 | None = None
        self._hold_since = -math.inf
        self._ramp_start = 0.0
        self._ramp_duration = 1.0
        self._last = SafeTarget(_ZERO, _ZERO, SafetyState.HOLDING, self.params.hold_force_limit, 0.0)

    @property
    def force_limit(self) -> float:
        """The force bound [N] of the last :meth:`target` (the controller must respect it)."""
        return self._last.force_limit

    @property
    def last(self) -> SafeTarget:
        """The last target returned."""
        return self._last

    def on_command(self, t: float, target: Vec3, velocity: Vec3) -> bool:
        """A valid command arrived at ``t`` [s]: target position [m] and velocity [m/s].
        Returns False (and ignores it) if a number is not finite."""
        if not (is_finite3(target) and is_finite3(velocity)):
            self.rejected += 1
            return False
        self._cmd = (float(target[0]), float(target[1]), float(target[2]))
        self._cmd_vel = (float(velocity[0]), float(velocity[1]), float(velocity[2]))
        self._cmd_time = t
        if t > self._alive:
            self._alive = t
        return True

    def on_heartbeat(self, t: float) -> None:
        """A heartbeat (or any sign that the operator station is alive) arrived at ``t`` [s]."""
        if t > self._alive:
            self._alive = t

    def _enter_hold(self, t: float, measured: Vec3) -> None:
        # without a valid measurement, hold the last target
        self._hold = measured if is_finite3(measured) else self._last.position
        self._hold_since = t
        self.state = SafetyState.HOLDING

    def target(self, t: float, measured_position: Vec3, enabled: bool = True) -> SafeTarget:
        """The target at control time ``t`` [s], given the measured tool position [m] and
        the operator's enable input (False holds at once)."""
        p = self.params
        measured = (float(measured_position[0]), float(measured_position[1]), float(measured_position[2]))
        if self._hold is None:  # the first call: hold where the robot is
            self._enter_hold(-math.inf, measured)
        fresh = t - self._alive <= p.timeout
        if self.state != SafetyState.HOLDING and not (enabled and fresh):
            if enabled:
                self.timeouts += 1
            else:
                self.releases += 1
            self._enter_hold(t, measured)
        if (
            self.state == SafetyState.HOLDING
            and enabled
            and self._cmd_time > self._hold_since
            and t - self._cmd_time <= p.timeout
        ):
            self.state = SafetyState.RESYNC
            self.resyncs += 1
            self._ramp_start = t
            h = self._hold
            assert h is not None
            c = self._cmd
            d = math.dist(h, c)
            self._ramp_duration = max(p.ramp_time, 1.875 * d / p.ramp_speed)
        hold_limit = p.hold_force_limit
        if self.state == SafetyState.RESYNC:
            tau = (t - self._ramp_start) / self._ramp_duration
            if tau >= 1.0:
                self.state = SafetyState.ACTIVE
            else:
                h = self._hold
                assert h is not None
                c, u = self._cmd, self._cmd_vel
                s, ds = _smoothstep(max(tau, 0.0))
                ds /= self._ramp_duration
                dx, dy, dz = c[0] - h[0], c[1] - h[1], c[2] - h[2]
                active = self.active_force_limit
                if math.isinf(active):  # grows smoothly without bound as s → 1
                    limit = hold_limit / (1.0 - s)
                else:
                    limit = hold_limit + s * (active - hold_limit)
                self._last = SafeTarget(
                    (h[0] + s * dx, h[1] + s * dy, h[2] + s * dz),
                    (s * u[0] + ds * dx, s * u[1] + ds * dy, s * u[2] + ds * dz),
                    SafetyState.RESYNC,
                    limit,
                    s,
                )
                return self._last
        if self.state == SafetyState.ACTIVE:
            self._last = SafeTarget(
                self._cmd, self._cmd_vel, SafetyState.ACTIVE, self.active_force_limit, 1.0
            )
        else:
            hold = self._hold
            assert hold is not None
            self._last = SafeTarget(hold, _ZERO, SafetyState.HOLDING, hold_limit, 0.0)
        return self._last
