"""A simulated human operator: arm impedance, reaction time and minimum-jerk reaching.

The hand holds the device handle through a spring-damper (the arm impedance) whose rest
point, the *hand target*, the operator moves. Reaching moves follow the minimum-jerk
profile (Flash & Hogan, 1985). The operator perceives the force on the hand only after a
reaction time, and acts on that delayed percept: it notices contact with it and regulates
its pressing force with it.

The scripted wall task has five phases: wait, approach (until contact is felt), press
(regulate the normal force to a target), slide (along the wall while pressing), retract
(back to the start), then done.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from lagless.config import check, param

__all__ = ["OperatorParams", "Phase", "SimulatedOperator", "WallTask", "minimum_jerk"]


def minimum_jerk(tau: float) -> tuple[float, float]:
    """Position and d/dtau of the minimum-jerk profile at normalised time ``tau`` in [0, 1]."""
    if tau <= 0.0:
        return 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0
    t2 = tau * tau
    s = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2)
    ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2)
    return s, ds


@dataclass(frozen=True)
class OperatorParams:
    """The simulated operator's arm and reflexes."""

    stiffness: float = param(300.0, "N/m", "arm stiffness around the hand target", low=1.0, high=5000.0)
    damping: float = param(8.0, "N·s/m", "arm damping", low=0.0, high=200.0)
    hand_mass: float = param(0.2, "kg", "mass of the hand moving with the handle", low=0.0, high=5.0)
    reaction_time: float = param(
        0.15, "s", "delay before a felt force changes the operator's action", low=0.0, high=1.0
    )
    contact_threshold: float = param(
        0.5, "N", "felt force at which the operator notices contact", low=0.01, high=20.0
    )
    force_gain: float = param(
        0.006, "m/(N·s)", "how fast the hand target moves to correct a force error", low=0.0, high=0.1
    )

    def __post_init__(self) -> None:
        check(self)


@dataclass(frozen=True)
class WallTask:
    """A scripted task: approach a wall, press, slide along it, retract.

    Directions are unit vectors in the device frame; ``normal`` points into the wall.
    """

    normal: tuple[float, float, float] = (1.0, 0.0, 0.0)
    tangent: tuple[float, float, float] = (0.0, 1.0, 0.0)
    start_delay: float = param(0.5, "s", "rest before the approach starts", low=0.0, high=60.0)
    approach_distance: float = param(
        0.08, "m", "reach of the approach if no wall stops it", low=0.0, high=1.0
    )
    approach_time: float = param(2.0, "s", "duration of the approach movement", low=0.05, high=60.0)
    press_force: float = param(2.0, "N", "normal force the operator aims for", low=0.0, high=50.0)
    press_time: float = param(
        1.5, "s", "time spent pressing still, after contact is felt", low=0.0, high=60.0
    )
    slide_distance: float = param(0.04, "m", "distance slid along the wall", low=-1.0, high=1.0)
    slide_time: float = param(2.0, "s", "duration of the slide", low=0.05, high=60.0)
    retract_time: float = param(1.0, "s", "duration of the retraction", low=0.05, high=60.0)

    def __post_init__(self) -> None:
        check(self)
        for name in ("normal", "tangent"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.isclose(np.linalg.norm(v), 1.0):
                raise ValueError(f"WallTask.{name} must be a unit 3-vector, got {getattr(self, name)}")


class Phase:
    """The task phases, in order."""

    WAIT = 0
    APPROACH = 1
    PRESS = 2
    SLIDE = 3
    RETRACT = 4
    DONE = 5
    NAMES = ("wait", "approach", "press", "slide", "retract", "done")


class SimulatedOperator:
    """Computes the hand force on the device handle, tick by tick.

    The hand target is ``start + a·normal + b·tangent``; ``a`` and ``b`` are the
    operator's plan, changed only through minimum-jerk moves and force regulation.
    """

    def __init__(
        self, params: OperatorParams, task: WallTask, dt: float, start: np.ndarray | None = None
    ) -> None:
        self.params = params
        self.task = task
        self.dt = dt
        self._start = np.zeros(3) if start is None else np.asarray(start, dtype=float)
        self._n = np.asarray(task.normal, dtype=float)
        self._s = np.asarray(task.tangent, dtype=float)
        self._start_xyz: list[float] = self._start.tolist()
        self._n_xyz: list[float] = self._n.tolist()
        self._s_xyz: list[float] = self._s.tolist()
        lag = max(1, round(params.reaction_time / dt))
        self._percept: deque[float] = deque([0.0] * lag, maxlen=lag)
        self.phase = Phase.WAIT
        self._phase_start = 0.0
        self._a = 0.0  # hand target along the normal [m]
        self._b = 0.0  # hand target along the tangent [m]
        self._da = 0.0  # rates of the hand target [m/s]
        self._db = 0.0
        self._a0 = 0.0  # hand target at the start of the current move [m]
        self._target: list[float] = self._start.tolist()

    @property
    def target(self) -> np.ndarray:
        """The hand target now [m], device frame."""
        return np.array(self._target)

    @property
    def target_xyz(self) -> list[float]:
        """The hand target now [m], device frame, as three floats."""
        return list(self._target)

    def perceived_force(self) -> float:
        """The normal force the operator feels now, as it was one reaction time ago [N]."""
        return self._percept[0]

    def _enter(self, phase: int, t: float) -> None:
        self.phase = phase
        self._phase_start = t
        self._a0 = self._a

    def _regulate(self, felt: float) -> None:
        self._da = self.params.force_gain * (self.task.press_force - felt)
        limit = 1.5 * self.task.approach_distance
        self._a = min(max(self._a + self._da * self.dt, -limit), limit)

    def hand_force(
        self, t: float, position: np.ndarray, velocity: np.ndarray, felt_force: np.ndarray
    ) -> np.ndarray:
        """The force of the hand on the handle [N] at time ``t`` [s].

        position, velocity: the handle's state [m], [m/s]
        felt_force: the force the device applies to the hand now [N]
        """
        task = self.task
        # The wall pushes the hand back, against the normal.
        fx, fy, fz = felt_force.tolist()
        nx, ny, nz = self._n_xyz
        self._percept.append(-(fx * nx + fy * ny + fz * nz))
        felt = self._percept[0]
        elapsed = t - self._phase_start
        self._da = self._db = 0.0
        if self.phase == Phase.WAIT and t >= task.start_delay:
            self._enter(Phase.APPROACH, t)
            elapsed = 0.0
        if self.phase == Phase.APPROACH:
            s, ds = minimum_jerk(elapsed / task.approach_time)
            self._a = task.approach_distance * s
            self._da = task.approach_distance * ds / task.approach_time
            if felt > self.params.contact_threshold:
                self._enter(Phase.PRESS, t)
            elif elapsed >= task.approach_time + 1.0:
                self._enter(Phase.RETRACT, t)  # no wall found: give up
        elif self.phase == Phase.PRESS:
            self._regulate(felt)
            if elapsed >= task.press_time:
                self._enter(Phase.SLIDE, t)
        elif self.phase == Phase.SLIDE:
            self._regulate(felt)
            s, ds = minimum_jerk(elapsed / task.slide_time)
            self._b = task.slide_distance * s
            self._db = task.slide_distance * ds / task.slide_time
            if elapsed >= task.slide_time:
                self._enter(Phase.RETRACT, t)
        elif self.phase == Phase.RETRACT:
            s, ds = minimum_jerk(elapsed / task.retract_time)
            self._a = self._a0 * (1.0 - s)
            self._da = -self._a0 * ds / task.retract_time
            if elapsed >= task.retract_time:
                self._enter(Phase.DONE, t)
        # Written out per axis: this runs every haptic tick, and 3-vectors are cheaper
        # as floats than as NumPy arrays.
        a, b, da, db = self._a, self._b, self._da, self._db
        p = self.params
        target = [
            o + a * n + b * s for o, n, s in zip(self._start_xyz, self._n_xyz, self._s_xyz, strict=True)
        ]
        self._target = target
        return np.array(
            [
                p.stiffness * (tx - x) + p.damping * (da * n + db * s - v)
                for tx, x, v, n, s in zip(
                    target, position.tolist(), velocity.tolist(), self._n_xyz, self._s_xyz, strict=True
                )
            ]
        )
