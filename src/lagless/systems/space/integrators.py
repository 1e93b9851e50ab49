"""Explicit Runge-Kutta steps for autonomous models ``dx/dt = f(x)``, as the space paper
uses them (Sec. III-C.3): Ralston's second-order method propagates the pod model over the
delay, the Bogacki-Shampine method integrates the local (contact) model.

Each step is a pure function: it returns the new state and never changes ``x``. Time does
not enter ``f``: the models are autonomous (a model with time-varying input is closed
over its input by the caller).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

__all__ = ["BS3Step", "Derivative", "bogacki_shampine_fsal", "bogacki_shampine_step", "ralston_step"]

FloatArray = npt.NDArray[np.float64]
Derivative = Callable[[FloatArray], FloatArray]
"""A model's right-hand side: the state's time derivative at a state."""


def ralston_step(f: Derivative, x: FloatArray, h: float) -> FloatArray:
    """One step of Ralston's second-order Runge-Kutta method: the state after ``h`` [s].

    k1 = f(x), k2 = f(x + 2/3 h k1), x_new = x + h (1/4 k1 + 3/4 k2). Local error O(h³),
    global error O(h²).
    """
    k1 = f(x)
    k2 = f(x + (2.0 / 3.0 * h) * k1)
    return x + h * (0.25 * k1 + 0.75 * k2)


class BS3Step(NamedTuple):
    """One Bogacki-Shampine step."""

    x: FloatArray  # the third-order solution after the step
    error: FloatArray  # the third-order minus the embedded second-order solution (per component)
    derivative: FloatArray  # f(x): the first stage of the next step (first same as last, FSAL)


def bogacki_shampine_fsal(f: Derivative, x: FloatArray, h: float, fx: FloatArray) -> BS3Step:
    """One step of the Bogacki-Shampine RK3(2) method from ``x`` over ``h`` [s], given
    ``fx = f(x)``: three new evaluations of ``f``, and the last is handed back for the next
    step (FSAL). The step is taken with the third-order solution (local extrapolation);
    ``error`` estimates the local error of the second-order one, O(h³).
    """
    k1 = fx
    k2 = f(x + (0.5 * h) * k1)
    k3 = f(x + (0.75 * h) * k2)
    x_new = x + h * ((2.0 / 9.0) * k1 + (1.0 / 3.0) * k2 + (4.0 / 9.0) * k3)
    k4 = f(x_new)
    # x_new − x + h (7/24 k1 + 1/4 k2 + 1/3 k3 + 1/8 k4), the embedded second-order solution
    error = h * ((-5.0 / 72.0) * k1 + (1.0 / 12.0) * k2 + (1.0 / 9.0) * k3 - 0.125 * k4)
    return BS3Step(x_new, error, k4)


def bogacki_shampine_step(f: Derivative, x: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
    """One Bogacki-Shampine RK3(2) step over ``h`` [s]: ``(x_new, error_estimate)``
    (see :func:`bogacki_shampine_fsal`, which also hands back f(x_new) for the next step)."""
    step = bogacki_shampine_fsal(f, x, h, f(x))
    return step.x, step.error
