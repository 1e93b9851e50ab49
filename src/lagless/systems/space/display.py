"""What the operator sees: the visual display of the pod and the robot (space paper,
Sec. III-C.1 and IV-A).

The local side knows the pod in up to three versions (the delayed vision measurement, the
propagated model's prediction over the round-trip delay, and, during and just after
contact, the local contact model) and the robot in two (its delayed measured state and the
virtual robot's prediction). The catching experiment compared three feedback conditions,
which :class:`DisplayMode` names:

=============  ==========================  =====================
mode           pod shown                   robot shown
=============  ==========================  =====================
``none``       delayed measurement         delayed measurement
``robot_only`` delayed measurement         virtual robot
``full``       prediction (local model     virtual robot
               while it is active)
=============  ==========================  =====================

"When using prediction feedback, only the predicted state was displayed" (Sec. III-C.1):
a mode shows one version of each, never an overlay.

The graphics run at the display rate (the named rate ``"display"``, 17 ticks, 58.8 Hz):
:meth:`Display.feed` is called every tick, but a new frame is drawn only on display ticks,
and :meth:`Display.shown` holds the last frame in between.

Positions are planar, world (robot) frame [m]; a 3-vector robot position is cut to x, y.
"""

from __future__ import annotations

import math
from collections import deque
from enum import StrEnum
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.clock import TICK, Rate, rate
from lagless.errors import ConfigError
from lagless.systems.space.pod import PodParams, pod_dynamics

if TYPE_CHECKING:  # only for the annotation: the estimation package is heavy to import
    from lagless.systems.space.pod_state import PodStateEstimate

__all__ = ["DISPLAY_MODES", "Display", "DisplayMode", "PodView", "Scene", "display_mode"]

FloatArray = npt.NDArray[np.float64]


class DisplayMode(StrEnum):
    """The feedback conditions of the catching experiment (Sec. IV-A)."""

    NONE = "none"  # the delayed camera view: delayed pod, delayed robot
    ROBOT_ONLY = "robot_only"  # delayed pod, predicted (virtual) robot
    FULL = "full"  # predicted pod, predicted robot


DISPLAY_MODES = tuple(m.value for m in DisplayMode)
"""The mode names, as ``--set`` takes them."""


def display_mode(spec: str | DisplayMode) -> DisplayMode:
    """The mode named ``spec``; an unknown name is refused with the list of modes."""
    try:
        return DisplayMode(spec)
    except ValueError:
        raise ConfigError(f"unknown display mode {spec!r}; modes: {', '.join(DISPLAY_MODES)}") from None


class PodView(NamedTuple):
    """The pod as one source knows it.

    position: (x, y), world frame [m]; velocity: (v_x, v_y), world frame [m/s]
    yaw: heading θ [rad]
    """

    position: FloatArray
    velocity: FloatArray
    yaw: float

    @classmethod
    def from_state(cls, state: npt.ArrayLike, pod: PodParams | None = None) -> PodView:
        """From eq. (1)'s state (x, y, θ, v_x', v_y', ω_z) (6,) [SI], body-frame velocity
        turned into the world frame as ``pod.convention`` reads eq. (1)."""
        x = np.asarray(state, dtype=float).reshape(6)
        # eq. (1)'s position rate is the world-frame velocity (with the convention's rotation)
        dx = pod_dynamics(x, PodParams() if pod is None else pod)
        return cls(x[:2].copy(), dx[:2].copy(), float(x[2]))

    @classmethod
    def from_estimate(cls, estimate: PodStateEstimate) -> PodView:
        """From a vision state estimate (world-frame velocity already)."""
        return cls(estimate.position, estimate.velocity, float(estimate.yaw))


_UNKNOWN = np.full(2, math.nan)


class Scene(NamedTuple):
    """One displayed frame.

    pod_position (2,) [m], pod_velocity (2,) [m/s], pod_yaw [rad]: the pod as shown, world
        frame; NaN where the chosen source knows nothing yet
    robot_position (2,) [m]: the robot (gripper) as shown, world frame; NaN if unknown
    time: when the frame was drawn [s] (−inf: nothing drawn yet)
    pod_source, robot_source: which version is shown ("delayed", "predicted", "local")
    """

    pod_position: FloatArray
    pod_velocity: FloatArray
    pod_yaw: float
    robot_position: FloatArray
    time: float
    pod_source: str
    robot_source: str

    @property
    def pod_known(self) -> bool:
        """The frame shows a pod (its source had a state)."""
        return bool(np.all(np.isfinite(self.pod_position)) and np.all(np.isfinite(self.pod_velocity)))

    @property
    def robot_known(self) -> bool:
        """The frame shows the robot (its source had a position)."""
        return bool(np.all(np.isfinite(self.robot_position)))


def _blank(mode: DisplayMode) -> Scene:
    pod_source = "delayed" if mode is not DisplayMode.FULL else "predicted"
    robot_source = "delayed" if mode is DisplayMode.NONE else "predicted"
    return Scene(
        _UNKNOWN.copy(), _UNKNOWN.copy(), math.nan, _UNKNOWN.copy(), -math.inf, pod_source, robot_source
    )


def _planar(position: npt.ArrayLike | None, what: str) -> FloatArray:
    if position is None:
        return _UNKNOWN.copy()
    x = np.asarray(position, dtype=float).ravel()
    if x.shape[0] not in (2, 3):
        raise ConfigError(f"{what} must be a 2- or 3-vector [m], got shape {x.shape}")
    return x[:2].copy()


class Display:
    """The operator's screen: picks per mode which versions of the pod and robot to show,
    and draws them at the display rate.

    mode: a :class:`DisplayMode` or its name
    every: the display rate (a name, Hz, or :class:`Rate`; default the named rate "display")
    phase: the tick within each display period on which frames are drawn
    """

    def __init__(
        self, mode: str | DisplayMode, every: str | float | Rate = "display", phase: int = 0
    ) -> None:
        self.mode = display_mode(mode)
        self.rate = rate(every)
        if not 0 <= phase < self.rate.period:
            raise ConfigError(f"phase must be in [0, {self.rate.period}) ticks for {self.rate}, got {phase}")
        self.phase = phase
        self.frames = 0  # frames drawn so far
        self._next: int | None = None  # the next tick on which a frame is due
        self._drawn: deque[Scene] = deque([_blank(self.mode)], maxlen=2)

    def feed(
        self,
        t: float,
        *,
        pod_delayed: PodView | None = None,
        pod_predicted: PodView | None = None,
        robot_delayed: npt.ArrayLike | None = None,
        robot_predicted: npt.ArrayLike | None = None,
        pod_local: PodView | None = None,
    ) -> None:
        """Give the display what the local side knows at ``t`` [s]; call every tick.

        pod_delayed: the newest vision measurement of the pod (None: none yet)
        pod_predicted: the propagated model's pod
        robot_delayed: the newest measured robot (gripper) position [m]
        robot_predicted: the virtual robot's position [m]
        pod_local: the local contact model's pod, given only while it is the active model
            (:class:`lagless.systems.space.switching.ModelSwitch`); shown instead of
            ``pod_predicted`` in the full mode
        """
        tick = round(t / TICK)
        period = self.rate.period
        if self._next is None:
            self._next = tick + (self.phase - tick) % period  # the first tick ≡ phase (mod period)
        if tick < self._next:
            return
        self._next = tick + 1 + (self.phase - tick - 1) % period  # the next tick ≡ phase (mod period)
        if self.mode is DisplayMode.FULL:
            pod, pod_source = (pod_local, "local") if pod_local is not None else (pod_predicted, "predicted")
        else:
            pod, pod_source = pod_delayed, "delayed"
        if self.mode is DisplayMode.NONE:
            robot, robot_source = _planar(robot_delayed, "robot_delayed"), "delayed"
        else:
            robot, robot_source = _planar(robot_predicted, "robot_predicted"), "predicted"
        if pod is None:
            position, velocity, yaw = _UNKNOWN.copy(), _UNKNOWN.copy(), math.nan
        else:
            position, velocity = _planar(pod.position, "pod position"), _planar(pod.velocity, "pod velocity")
            yaw = float(pod.yaw)
        self._drawn.append(Scene(position, velocity, yaw, robot, tick * TICK, pod_source, robot_source))
        self.frames += 1

    def due(self, t: float) -> bool:
        """Whether :meth:`feed` at ``t`` [s] would draw a frame (so a caller can skip building
        what it would feed)."""
        tick = round(t / TICK)
        if self._next is None:
            return (self.phase - tick) % self.rate.period == 0
        return tick >= self._next

    def shown(self, t: float) -> Scene:
        """The frame on the screen at ``t`` [s]: the last one drawn at or before ``t`` (a
        blank scene, time −inf, before the first)."""
        for scene in reversed(self._drawn):
            if scene.time <= t + 0.5 * TICK:
                return scene
        return _blank(self.mode)
