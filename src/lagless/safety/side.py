"""The remote side's safety layer, composed around an existing side's controller and endpoint.

:class:`SafeRemoteSide` takes a :class:`~lagless.remote.RemoteSide` (or anything shaped
like it: :class:`CartesianSide`) and replaces its ``control`` step; the side itself is not
changed, and its ``sense`` step runs as before. Every control tick it

1. takes what the link delivered: the newest :class:`~lagless.messages.OperatorCommand`
   or :class:`~lagless.messages.TaskCommand` (by send time; older ones are counted and
   ignored) goes to the :class:`Deadman` and, if enabled and finite, to the
   :class:`CommandWatchdog`; a :class:`Heartbeat` or a disabled command only proves that
   the operator station is alive (a task command has no deadman bit: it counts as enabled);
2. asks the watchdog for the target (``ACTIVE``, ``HOLDING`` or ``RESYNC``);
3. passes it through the :class:`CommandLimits` (speed, acceleration, workspace box,
   in the task frame: world minus the side's ``home``);
4. computes the force with the side's controller, blended with a hold controller (the
   same gains but the hold's stiffness and force limit) by the watchdog's weight;
5. clamps the force's magnitude (the watchdog's bound and ``max_force``, the gravity
   compensation kept first) and applies it to the drives.

Plugging it into a scenario (``scenarios/direct.py`` shape)::

    remote = RemoteSide(world, link.remote, controller, force_sensor, encoders, state_rate, home)
    safe = SafeRemoteSide(remote, SafetyParams())
    scheduler.add("remote_control", "robot_control", safe.control)  # instead of remote.control
    scheduler.add("world", "robot_control", step_world)
    scheduler.add("remote_sense", "robot_control", remote.sense)  # unchanged

A scenario config can hold ``safety: SafetyParams = group(SafetyParams)``; its parameters
are then listed by ``lagless params`` and set with ``--set safety.watchdog.timeout=0.5``.
While wrapped, the side's own
``target_position`` and ``target_velocity`` are not updated: read the wrapper's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from lagless.clock import TICK
from lagless.config import check, group, param
from lagless.control import CartesianController
from lagless.errors import ConfigError
from lagless.link import Endpoint
from lagless.messages import Heartbeat, NewestOnly, OperatorCommand, Packet, TaskCommand
from lagless.safety.deadman import Deadman
from lagless.safety.limits import CommandLimits, LimitState, Vec3, is_finite3
from lagless.safety.watchdog import CommandWatchdog, SafeTarget, SafetyState, WatchdogParams

__all__ = ["Actuated", "CartesianSide", "SafeRemoteSide", "SafetyParams"]


class Actuated(Protocol):
    """A world whose drives take three Cartesian forces."""

    def apply_actuator_forces(self, force: npt.ArrayLike) -> None:
        """Set the x, y, z drive forces [N]."""
        ...


class CartesianSide(Protocol):
    """What :class:`SafeRemoteSide` uses of a remote side (a
    :class:`~lagless.remote.RemoteSide`)."""

    @property
    def drives(self) -> Actuated:
        """The robot's Cartesian drives."""
        ...

    @property
    def endpoint(self) -> Endpoint: ...

    @property
    def controller(self) -> CartesianController: ...

    @property
    def home(self) -> np.ndarray:
        """The tool position that the task-frame origin maps to [m], world frame."""
        ...

    @property
    def position_scale(self) -> float: ...

    @property
    def position(self) -> np.ndarray:
        """The measured tool position [m], world frame, as of the last ``sense``."""
        ...

    @property
    def velocity(self) -> np.ndarray:
        """The measured tool velocity [m/s], as of the last ``sense``."""
        ...

    def sense(self, tick: int, t: float) -> None: ...


@dataclass(frozen=True)
class SafetyParams:
    """The safety layer's parameters: the deadman switch, the watchdog and the limits."""

    deadman: bool = param(True, "-", "hold the robot while the operator's enable input is released")
    watchdog: WatchdogParams = group(WatchdogParams)
    limits: CommandLimits = group(CommandLimits)

    def __post_init__(self) -> None:
        check(self)


def _vec3(a: np.ndarray) -> Vec3:
    x, y, z = a.tolist()
    return (float(x), float(y), float(z))


class SafeRemoteSide:
    """A remote side's control step with a watchdog, a deadman switch and hard limits.

    side: the remote side whose controller, endpoint, world and measurements are used
    params: the safety parameters
    period: the control period [s]: the rate limiter's step per call is at most
        ``max_velocity * period`` whatever time passed (a late tick in a live run moves
        the target no further)

    Raises :class:`ConfigError` if the hold's force limit or ``max_force`` does not exceed
    the controller's gravity compensation (the robot could not hold its own weight).
    """

    def __init__(self, side: CartesianSide, params: SafetyParams | None = None, period: float = TICK) -> None:
        self.side = side
        self.params = p = SafetyParams() if params is None else params
        if not (math.isfinite(period) and period > 0.0):
            raise ConfigError(f"period [s] must be a finite number > 0, got {period!r}")
        self.period = period
        controller = side.controller
        weight = float(np.linalg.norm(controller.gravity_compensation))
        for name, value in (
            ("watchdog.hold_force_limit", p.watchdog.hold_force_limit),
            ("limits.max_force", p.limits.max_force),
        ):
            if value <= weight:
                raise ConfigError(
                    f"{name} [N] must exceed the robot's gravity compensation ({weight:.3g} N), got {value!r}"
                )
        gains = controller.gains
        hold_gains = dataclasses.replace(
            gains,
            stiffness=p.watchdog.hold_stiffness,
            force_limit=min(p.watchdog.hold_force_limit, gains.force_limit),
        )
        self.controller = controller
        self.hold_controller = CartesianController(hold_gains)
        self.watchdog = CommandWatchdog(p.watchdog, active_force_limit=p.limits.max_force)
        self.deadman = Deadman(p.deadman)
        self.limits = p.limits
        self._home = _vec3(np.asarray(side.home, dtype=float))
        self._drives: Actuated = side.drives
        self._link: Endpoint = side.endpoint
        self._bias = _vec3(controller.gravity_compensation)
        hx, hy, hz = self._home
        px, py, pz = _vec3(np.asarray(side.position, dtype=float))
        self.limit_state: LimitState = self.limits.start((px - hx, py - hy, pz - hz))
        self._newest_command = -math.inf
        self._heartbeats = NewestOnly(Heartbeat)
        self.stale_commands = 0  # commands older than the newest, ignored
        self.heartbeats = 0
        self.command: OperatorCommand | TaskCommand | None = None
        """The newest valid command taken (None before the first)."""
        lp = self.limit_state.position
        self.target_position: Vec3 = (hx + lp[0], hy + lp[1], hz + lp[2])
        """The limited target given to the controller [m], world frame."""
        self.target_velocity: Vec3 = (0.0, 0.0, 0.0)
        """The limited feed-forward velocity given to the controller [m/s]."""
        self.safe_target: SafeTarget = self.watchdog.last
        """The watchdog's target of the last tick, before the limits."""
        self.force: Vec3 = self._bias
        """The force sent to the drives in the last tick [N]."""

    @property
    def state(self) -> SafetyState:
        """The watchdog's state after the last control tick."""
        return self.watchdog.state

    def _receive(self, t: float) -> list[Packet]:
        """Take what the link delivered by ``t`` [s]; return the packets that are neither
        commands nor heartbeats, for the side."""
        others: list[Packet] = []
        for packet in self._link.receive(t):
            msg = packet.message
            if isinstance(msg, OperatorCommand | TaskCommand):
                if not packet.send_time > self._newest_command:
                    self.stale_commands += 1
                    continue
                s = self.side.position_scale
                (hx, hy, hz), (px, py, pz) = self._home, msg.position
                # A task command (model-mediated) carries no velocity and no deadman bit: it
                # asks for its position at rest, enabled.
                vx, vy, vz = msg.velocity if isinstance(msg, OperatorCommand) else (0.0, 0.0, 0.0)
                enable = msg.enable if isinstance(msg, OperatorCommand) else True
                target = (hx + s * px, hy + s * py, hz + s * pz)
                velocity = (s * vx, s * vy, s * vz)
                if not (is_finite3(target) and is_finite3(velocity)):
                    self.watchdog.rejected += 1  # a broken sender proves nothing: no liveness
                    continue
                self._newest_command = packet.send_time
                self.command = msg
                self.deadman.on_command(t, enable)
                if self.deadman.enabled:
                    self.watchdog.on_command(t, target, velocity)
                else:
                    self.watchdog.on_heartbeat(t)
            elif isinstance(msg, Heartbeat):
                if self._heartbeats.take(packet) is not None:
                    self.heartbeats += 1
                    self.watchdog.on_heartbeat(t)
            else:
                others.append(packet)
        return others

    def control(self, tick: int, t: float) -> None:
        """Before the physics step at ``t`` [s]: take commands, set safe actuator forces."""
        self._receive(t)
        position, velocity = self._measured()
        target, target_velocity = self._safe_target(t, position)
        self._drive(self.controller.force(target, target_velocity, position, velocity), position, velocity)

    def _measured(self) -> tuple[Vec3, Vec3]:
        side = self.side
        return _vec3(np.asarray(side.position, dtype=float)), _vec3(np.asarray(side.velocity, dtype=float))

    def _safe_target(self, t: float, position: Vec3) -> tuple[Vec3, Vec3]:
        """The watchdog's target through the limits: (position [m], world frame; velocity
        [m/s]), also kept in :attr:`target_position` and :attr:`target_velocity`."""
        safe = self.watchdog.target(t, position, self.deadman.enabled)
        self.safe_target = safe
        hx, hy, hz = self._home
        goal = (safe.position[0] - hx, safe.position[1] - hy, safe.position[2] - hz)
        lim = self.limits.step(self.limit_state, goal, safe.velocity, self.period)
        self.limit_state = lim
        lp = lim.position
        target = (hx + lp[0], hy + lp[1], hz + lp[2])
        self.target_position = target
        self.target_velocity = lim.velocity
        return target, lim.velocity

    def _drive(self, wanted: npt.ArrayLike, position: Vec3, velocity: Vec3) -> None:
        """Blend ``wanted`` [N] with the hold controller's force by the watchdog's weight,
        clamp it, and apply it to the drives."""
        safe = self.safe_target
        target, target_velocity = self.target_position, self.target_velocity
        w = safe.weight
        force = _vec3(np.asarray(wanted, dtype=float))
        if w < 1.0:
            held = _vec3(self.hold_controller.force(target, target_velocity, position, velocity))
            force = (
                w * force[0] + (1.0 - w) * held[0],
                w * force[1] + (1.0 - w) * held[1],
                w * force[2] + (1.0 - w) * held[2],
            )
        self.force = self.limits.clamp_force(force, safe.force_limit, self._bias)
        self._drives.apply_actuator_forces(self.force)

    def sense(self, tick: int, t: float) -> None:
        """After the physics step: the side's own ``sense`` (sensors, robot state)."""
        self.side.sense(tick, t)
