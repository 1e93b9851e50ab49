"""The information sources of the local plane model (Sec. III of the vision-augmented MMT
paper), except the trajectory and vision sources, which have their own modules.

Every source gives a :class:`SourceEstimate`: a value (a point or an inward unit normal in
the x/y plane, world frame) or None, whether the paper's reliability rule accepts it, and
the number that rule looks at. Here: the force normal ``n_F`` (III-A), the contact position
``p_P`` (III-B) and the history ``p_H``, ``n_H`` (III-E).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.config import check_range
from lagless.errors import ConfigError

__all__ = ["NO_ESTIMATE", "HistorySource", "SourceEstimate", "contact_position", "force_normal", "planar"]

FloatArray = npt.NDArray[np.float64]


class SourceEstimate(NamedTuple):
    """What one information source says about a model parameter.

    value: the estimate, a point [m] or an inward unit normal [-], shape (2,); None if the
        source has nothing
    reliable: whether the source's reliability rule accepts the estimate
    measure: the number the rule judges (its unit depends on the source), nan if none
    """

    value: FloatArray | None
    reliable: bool
    measure: float


NO_ESTIMATE = SourceEstimate(None, False, math.nan)
"""A source with nothing to say."""


def planar(vector: npt.ArrayLike, name: str) -> FloatArray:
    """``vector`` as a finite float array of shape (2,); :class:`ConfigError` otherwise."""
    v = np.array(vector, dtype=float)
    if v.shape != (2,) or not (math.isfinite(v[0]) and math.isfinite(v[1])):
        raise ConfigError(f"{name} must be 2 finite numbers (x, y), got {vector!r}")
    return v


def force_normal(force: npt.ArrayLike, threshold: float = 0.0) -> SourceEstimate:
    """The force normal ``n_F = -F_e / |F_e|`` (Sec. III-A).

    force: the force the environment applies to the tip ``F_e`` (2,) [N]; it points out of
    the surface, so its opposite points into it.
    threshold: the value is given only when ``|F_e|`` exceeds this [N] (0: whenever there is
    any force). The measure is ``|F_e|`` [N].

    With friction the force tilts away from the true normal (up to 45° for a friction
    coefficient of 1), so the selector uses ``n_F`` only as the last resort; ``reliable``
    here just says that a direction exists.
    """
    f = planar(force, "force")
    magnitude = math.hypot(f[0], f[1])
    if not magnitude > threshold or magnitude == 0.0:
        return SourceEstimate(None, False, magnitude)
    return SourceEstimate(-f / magnitude, True, magnitude)


def contact_position(
    tip_position: npt.ArrayLike, force: npt.ArrayLike, threshold: float = 1.0
) -> SourceEstimate:
    """The contact position ``p_P`` (Sec. III-B): the measured tip position while in contact.

    tip_position: the tip position from the joint encoders (2,) [m]
    force: the measured environment force ``F_e`` (2,) [N]
    threshold: ``F_thres`` [N]; the tip is in contact, and ``p_P`` reliable, iff
        ``|F_e| > F_thres``. The measure is ``|F_e|`` [N].
    """
    f = planar(force, "force")
    magnitude = math.hypot(f[0], f[1])
    if not magnitude > threshold:
        return SourceEstimate(None, False, magnitude)
    return SourceEstimate(planar(tip_position, "tip_position"), True, magnitude)


class HistorySource:
    """The history ``p_H``, ``n_H`` (Sec. III-E): the model at the last contact.

    radius: ``d_H`` [m]; the history is reliable iff the tip is at most this far from where
    the object was last touched. How long ago that was is not considered (as in the paper's
    experiments). The measure is that distance [m].
    """

    def __init__(self, radius: float = 0.02) -> None:
        check_range("history radius [m]", radius, 0.0, 10.0)
        self.radius = float(radius)
        self._p: FloatArray | None = None
        self._n: FloatArray | None = None
        self._touched = np.zeros(2)

    @property
    def empty(self) -> bool:
        """Whether nothing has been remembered yet (or it was cleared)."""
        return self._p is None

    def remember(self, p: npt.ArrayLike, n: npt.ArrayLike, tip_position: npt.ArrayLike) -> None:
        """Store the model ``(p, n)`` (2,) [m], [-] in use while touching at ``tip_position`` (2,) [m]."""
        self._p = planar(p, "p")
        self._n = planar(n, "n")
        self._touched = planar(tip_position, "tip_position")

    def clear(self) -> None:
        """Forget the remembered model."""
        self._p = None
        self._n = None

    def estimate(self, tip_position: npt.ArrayLike) -> tuple[SourceEstimate, SourceEstimate]:
        """``(p_H, n_H)`` for the tip at ``tip_position`` (2,) [m]."""
        if self._p is None or self._n is None:
            return NO_ESTIMATE, NO_ESTIMATE
        tip = planar(tip_position, "tip_position")
        distance = math.hypot(tip[0] - self._touched[0], tip[1] - self._touched[1])
        reliable = distance <= self.radius
        return (
            SourceEstimate(self._p.copy(), reliable, distance),
            SourceEstimate(self._n.copy(), reliable, distance),
        )
