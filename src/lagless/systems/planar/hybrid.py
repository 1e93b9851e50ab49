"""Hybrid force/position task execution (vision-augmented MMT paper, Sec. V-D).

Against the model plane with inward normal ``n``, the slave is force controlled along
``n`` and position controlled tangent to the plane, eq. (4)::

    F_s = n |F_task| + (I - n nᵀ) (K_p (x_task - x_s) - K_v v_s)

With no model, or while the operator is not touching the model, it is position controlled
in every direction: ``F_s = K_p (x_task - x_s) - K_v v_s``.

Our addition: eq. (4) leaves the motion along ``n`` undamped, so a compliant arm that hits
the surface bounces. ``normal_damping`` B_n adds ``-B_n n nᵀ v_s``; with B_n = 0 the law is
the paper's exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lagless.config import check, param

__all__ = ["HybridGains", "hybrid_force"]


@dataclass(frozen=True)
class HybridGains:
    """Gains and limit of the hybrid controller."""

    stiffness: float = param(600.0, "N/m", "position gain K_p tangent to the model plane", low=0.0, high=1e5)
    damping: float = param(25.0, "N·s/m", "velocity gain K_v", low=0.0, high=1e4)
    force_limit: float = param(15.0, "N", "largest commanded force magnitude", low=0.01, high=1e4)
    normal_damping: float = param(
        0.0, "N·s/m", "damping along the model normal (0: eq. (4) as published)", low=0.0, high=1e4
    )

    def __post_init__(self) -> None:
        check(self)


def hybrid_force(
    gains: HybridGains,
    task_position: np.ndarray,
    task_force: np.ndarray,
    position: np.ndarray,
    velocity: np.ndarray,
    normal: np.ndarray | None,
) -> np.ndarray:
    """The force the slave applies [N], eq. (4), bounded by ``gains.force_limit``.

    task_position: x_task [m]; task_force: F_task, the operator's force [N];
    position, velocity: the slave's measured x_s [m] and v_s [m/s];
    normal: the model's inward unit normal n_s, or None for pure position control.
    Any non-finite input gives zero force.
    """
    # Written per axis in floats: this runs every control tick.
    k, b = gains.stiffness, gains.damping
    v = velocity.tolist()
    force = [
        k * (g - x) - b * u for g, x, u in zip(task_position.tolist(), position.tolist(), v, strict=True)
    ]
    if normal is not None:
        n = normal.tolist()
        length = math.sqrt(sum(c * c for c in n))
        n = [c / length for c in n]
        along = sum(f * c for f, c in zip(force, n, strict=True))  # n · (position term)
        pressing = math.sqrt(sum(f * f for f in task_force.tolist()))  # |F_task|
        speed = sum(u * c for u, c in zip(v, n, strict=True))  # n · v_s
        push = pressing - gains.normal_damping * speed
        force = [f - along * c + push * c for f, c in zip(force, n, strict=True)]
    magnitude = math.sqrt(sum(f * f for f in force))
    if not math.isfinite(magnitude):
        return np.zeros(len(force))
    if magnitude > gains.force_limit:
        scale = gains.force_limit / magnitude
        force = [f * scale for f in force]
    return np.array(force)
