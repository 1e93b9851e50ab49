"""A simulated operator who explores a surface along a planned path, pressing where told.

The plan is a sequence of :class:`Waypoint` moves of the hand target, each a
minimum-jerk move of a given duration. On a move marked ``press`` the operator regulates
the force it feels: it takes the felt force's direction (one reaction time ago) as the
surface normal, and shifts its hand target along that normal until the felt force
reaches ``press_force`` (if it loses the surface, it keeps pushing along the last felt
normal to find it again). Elsewhere the shift relaxes back to zero. The arm is the same
spring-damper as in :mod:`lagless.operators.human`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from lagless.operators.human import OperatorParams, minimum_jerk

__all__ = ["ContourOperator", "Waypoint"]


@dataclass(frozen=True)
class Waypoint:
    """One move of the hand target.

    position: where the move ends, device frame [m]
    duration: how long the move takes [s] (> 0)
    press: regulate the felt force to ``press_force`` during the move
    press_force: the force aimed for [N]
    """

    position: tuple[float, float, float]
    duration: float
    press: bool = False
    press_force: float = 2.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"Waypoint.duration must be > 0 s, got {self.duration}")
        if len(self.position) != 3 or not all(math.isfinite(x) for x in self.position):
            raise ValueError(f"Waypoint.position must be three finite numbers [m], got {self.position}")


class ContourOperator:
    """Follows a plan of waypoints and returns the hand force on the handle, tick by tick.

    params: the arm and reflexes (stiffness, damping, hand mass, reaction time, contact
        threshold, force gain)
    plan: the moves, in order; the last position is held afterwards
    dt: the tick [s]; start: the hand target before the first move [m]
    relax_time: time constant with which the pressing shift fades outside press moves [s]
    max_shift: the farthest the regulation moves the hand target off the plan [m]
    """

    def __init__(
        self,
        params: OperatorParams,
        plan: tuple[Waypoint, ...],
        dt: float,
        start: np.ndarray | None = None,
        relax_time: float = 0.2,
        max_shift: float = 0.015,
    ) -> None:
        if not plan:
            raise ValueError("a plan needs at least one waypoint")
        self.params = params
        self.dt = dt
        self.relax_time = relax_time
        self.max_shift = max_shift
        origin = np.zeros(3) if start is None else np.asarray(start, dtype=float)
        # Per-axis floats: this runs every haptic tick, where 3-vectors are cheaper as floats.
        starts = [origin.tolist(), *(list(w.position) for w in plan[:-1])]
        self._moves = [
            (begin, w, start, [e - b for e, b in zip(w.position, start, strict=True)])
            for begin, w, start in zip(
                np.cumsum([0.0, *(w.duration for w in plan[:-1])]).tolist(), plan, starts, strict=True
            )
        ]
        lag = max(1, round(params.reaction_time / dt))
        self._percept: deque[list[float]] = deque([[0.0, 0.0, 0.0]] * lag, maxlen=lag)
        self._shift = 0.0  # how far the target is moved along the felt normal, into the surface [m]
        self._normal = [0.0, 0.0, 0.0]  # the felt outward normal, last known
        self.segment = 0
        self.target = origin.copy()

    def _plan_at(self, t: float) -> tuple[list[float], list[float], Waypoint]:
        """The planned hand target [m] and its velocity [m/s] at ``t``, and the move."""
        k = self.segment  # time only moves forward: search from the current move
        while k + 1 < len(self._moves) and t >= self._moves[k + 1][0]:
            k += 1
        while k > 0 and t < self._moves[k][0]:
            k -= 1
        self.segment = k
        begin, move, start, delta = self._moves[k]
        s, ds = minimum_jerk((t - begin) / move.duration)
        rate = ds / move.duration
        return [a + s * d for a, d in zip(start, delta, strict=True)], [rate * d for d in delta], move

    def hand_force(
        self, t: float, position: np.ndarray, velocity: np.ndarray, felt_force: np.ndarray
    ) -> np.ndarray:
        """The force of the hand on the handle [N] at ``t`` [s].

        position, velocity: the handle's state [m], [m/s]
        felt_force: the force the device applies to the hand now [N]
        """
        self._percept.append(felt_force.tolist())
        felt = self._percept[0]
        magnitude = math.hypot(*felt)
        planned, planned_velocity, move = self._plan_at(t)
        p = self.params
        if move.press:
            if magnitude > p.contact_threshold:
                self._normal = [f / magnitude for f in felt]
            # Integral force regulation along the last felt normal (positive shift: push in).
            # With nothing felt it keeps pushing in, searching for the surface it lost.
            self._shift += p.force_gain * (move.press_force - magnitude) * self.dt
            self._shift = max(-self.max_shift, min(self.max_shift, self._shift))
        else:
            self._shift *= math.exp(-self.dt / self.relax_time)
        target = [a - self._shift * n for a, n in zip(planned, self._normal, strict=True)]
        self.target = np.array(target)
        force = np.array(
            [
                p.stiffness * (g - x) + p.damping * (u - v)
                for g, x, u, v in zip(
                    target, position.tolist(), planned_velocity, velocity.tolist(), strict=True
                )
            ]
        )
        return force
