"""A simulated operator who follows a timed plan of reaches: the hand target moves from one
device position to the next with minimum-jerk profiles (Flash & Hogan, 1985), and the hand
holds the handle through the arm's spring-damper around it.

Used for the space paper's contact experiment (Sec. IV-B: push a pod from rest, stop an
approaching one and push it back, push sideways), where the operator's plan is timed to the
pod's launch. Simplification: the plan is fixed before the run (the same person launched
the pod, Sec. IV-A, so the operator knows when it comes); the operator does not re-plan
from what it sees or feels. What it feels still acts on the hand through the arm impedance,
so a push that the local model resists deflects the hand.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError
from lagless.operators.human import OperatorParams, minimum_jerk

__all__ = ["Reach", "ScriptedHand"]

FloatArray = npt.NDArray[np.float64]


class Reach(NamedTuple):
    """One move of the hand target: it starts at ``start`` [s], lasts ``duration`` [s] and
    ends at ``goal`` (3,), device frame [m]."""

    start: float
    duration: float
    goal: tuple[float, float, float]


class ScriptedHand:
    """The hand of a timed plan (the :class:`lagless.scenarios.loop.Hand` protocol).

    params: the arm (stiffness, damping); reaches: the moves, in time order, none starting
    before the previous one ends; home: the hand target before the first move, device (3,) [m]
    """

    def __init__(
        self, params: OperatorParams, reaches: Sequence[Reach], home: npt.ArrayLike = (0.0, 0.0, 0.0)
    ) -> None:
        self.params = params
        start = np.asarray(home, dtype=float).reshape(-1)
        if start.shape != (3,) or not np.isfinite(start).all():
            raise ConfigError(f"home must be a finite device position (3,) [m], got {home!r}")
        moves: list[tuple[float, float, FloatArray, FloatArray]] = []
        previous, end = start, -math.inf
        for reach in reaches:
            goal = np.asarray(reach.goal, dtype=float).reshape(-1)
            if goal.shape != (3,) or not np.isfinite(goal).all():
                raise ConfigError(
                    f"a reach's goal must be a finite device position (3,) [m], got {reach.goal!r}"
                )
            if not (math.isfinite(reach.start) and reach.duration > 0 and math.isfinite(reach.duration)):
                raise ConfigError(f"a reach needs a finite start and a duration > 0 [s], got {reach!r}")
            if reach.start < end - 1e-12:
                raise ConfigError(
                    f"reach at {reach.start:g} s starts before the previous one ends ({end:g} s)"
                )
            moves.append((reach.start, reach.duration, previous, goal))
            previous, end = goal, reach.start + reach.duration
        self._moves = moves
        self._home = start
        self.target = start.copy()
        """The hand target now, device frame (3,) [m]."""
        self.target_velocity = np.zeros(3)
        """Its velocity (3,) [m/s]."""

    def _at(self, t: float) -> tuple[FloatArray, FloatArray]:
        position, velocity = self._home, np.zeros(3)
        for start, duration, begin, goal in self._moves:
            if t < start:
                break
            s, ds = minimum_jerk((t - start) / duration)
            position = begin + s * (goal - begin)
            velocity = (ds / duration) * (goal - begin)
        return position, velocity

    def hand_force(
        self, t: float, position: np.ndarray, velocity: np.ndarray, felt_force: np.ndarray
    ) -> np.ndarray:
        """The arm's spring-damper force [N] on the handle at ``position`` [m], ``velocity``
        [m/s], around the plan's hand target at ``t`` [s]; the felt force acts through it."""
        self.target, self.target_velocity = self._at(t)
        p = self.params
        force: FloatArray = p.stiffness * (self.target - position) + p.damping * (
            self.target_velocity - velocity
        )
        return force
