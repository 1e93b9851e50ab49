"""The hierarchical model estimator (Sec. IV of the vision-augmented MMT paper).

At every step one source is picked for the plane's location ``p`` and one for its inward
normal ``n``, by a fixed order of preference (:func:`select`). :class:`PlaneEstimator`
runs all the sources of Sec. III on the remote side's measurements and applies it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.sensors.camera import StereoCameraModel
from lagless.systems.planar.sources import (
    NO_ESTIMATE,
    HistorySource,
    SourceEstimate,
    contact_position,
    force_normal,
    planar,
)
from lagless.systems.planar.trajectory import ContactBuffer
from lagless.systems.planar.vision import VisionFrame, VisionPlaneSource

__all__ = ["Frame", "PlaneEstimate", "PlaneEstimator", "PlaneEstimatorParams", "Selection", "select"]

FloatArray = npt.NDArray[np.float64]
Frame = tuple[npt.ArrayLike, StereoCameraModel, npt.ArrayLike]
"""One camera frame: disparity (H, W) [px], the camera, and the tip in 3-D (3,) [m]."""


class Selection(NamedTuple):
    """The chosen model parameters and where they came from.

    p: the plane location (2,) [m] or None; n: the inward unit normal (2,) or None
    p_source: "position", "vision", "history" or "none"
    n_source: "trajectory", "vision", "history", "force" or "none"
    """

    p: FloatArray | None
    n: FloatArray | None
    p_source: str
    n_source: str


def select(
    in_contact: bool,
    p_P: SourceEstimate,
    p_V: SourceEstimate,
    p_H: SourceEstimate,
    n_T: SourceEstimate,
    n_V: SourceEstimate,
    n_H: SourceEstimate,
    n_F: SourceEstimate,
) -> Selection:
    """Pick ``p`` and ``n`` by the hierarchy of Sec. IV.

    p: in contact, the contact position ``p_P``; else, if reliable, vision ``p_V``; else the
    history ``p_H`` if it holds a value; else none.
    n: in contact, the trajectory normal ``n_T`` if reliable; else vision ``n_V`` if reliable
    (in contact or not); else the history ``n_H`` if reliable; else, as the last resort, the
    force normal ``n_F`` (the model is re-initialised from it) if it has a value; else none.
    """
    if in_contact and p_P.value is not None:
        p, p_source = p_P.value, "position"
    elif p_V.reliable and p_V.value is not None:
        p, p_source = p_V.value, "vision"
    elif p_H.value is not None:
        p, p_source = p_H.value, "history"
    else:
        p, p_source = None, "none"

    if in_contact and n_T.reliable and n_T.value is not None:
        n, n_source = n_T.value, "trajectory"
    elif n_V.reliable and n_V.value is not None:
        n, n_source = n_V.value, "vision"
    elif n_H.reliable and n_H.value is not None:
        n, n_source = n_H.value, "history"
    elif n_F.value is not None:
        n, n_source = n_F.value, "force"
    else:
        n, n_source = None, "none"
    return Selection(p, n, p_source, n_source)


@dataclass(frozen=True)
class PlaneEstimatorParams:
    """The plane estimator's parameters (defaults: the paper's experiments)."""

    force_threshold: float = param(1.0, "N", "F_thres: contact when |F_e| exceeds it", low=0.0, high=1000.0)
    buffer_size: int = param(50, "-", "n_b: contact points kept for the trajectory normal", low=2, high=10000)
    spatial_constant: float = param(
        0.015, "m", "d_T: path span behind the trajectory normal", low=1e-4, high=1.0
    )
    max_trajectory_measure: float = param(
        0.25, "-", "n_T is reliable only if the eq. (1) measure is below this", low=0.0, high=100.0
    )
    min_spread: float = param(
        0.75, "-", "n_T is reliable only if its point pair spans this fraction of d_T", low=0.0, high=1.0
    )
    vision_threshold: float = param(0.004, "m", "RANSAC inlier distance", low=1e-5, high=0.5)
    region_width: int = param(40, "px", "width of the plane search region", low=3, high=4096)
    region_height: int = param(20, "px", "height of the plane search region", low=3, high=4096)
    min_inlier_ratio: float = param(
        0.65, "-", "vision is reliable only if the inlier ratio exceeds this", low=0.0, high=1.0
    )
    min_valid_fraction: float = param(
        0.3, "-", "vision needs this fraction of the region's pixels valid", low=0.0, high=1.0
    )
    trajectory_force_gate: float = param(
        45.0,
        "°",
        "n_T is unreliable if it is farther than this from n_F (our addition; 180: off, as published)",
        low=0.0,
        high=180.0,
    )
    max_plane_tilt: float = param(
        30.0,
        "°",
        "vision ignores planes tilted more than this from vertical (our addition)",
        low=0.0,
        high=90.0,
    )
    vision_cutoff: float = param(1.0, "Hz", "bandwidth of the vision low-pass filter", low=1e-3, high=1000.0)
    history_radius: float = param(
        0.02, "m", "d_H: the history is reliable this close to the last contact", low=0.0, high=10.0
    )

    def __post_init__(self) -> None:
        check(self)


class PlaneEstimate(NamedTuple):
    """The estimator's output at one step.

    p, n, p_source, n_source: as in :class:`Selection`
    in_contact: whether ``|F_e| > F_thres``
    sources: every source's estimate, keyed "p_P", "p_V", "p_H", "n_T", "n_V", "n_H", "n_F"
    """

    p: FloatArray | None
    n: FloatArray | None
    p_source: str
    n_source: str
    in_contact: bool
    sources: dict[str, SourceEstimate]

    @property
    def valid(self) -> bool:
        """Whether there is a model: both ``p`` and ``n`` are known."""
        return self.p is not None and self.n is not None


class PlaneEstimator:
    """The remote side's multi-source estimator of the local plane (Sec. III and IV).

    params: the parameters; rng: the RANSAC sample source (None: ``default_rng(0)``).

    Each :meth:`step` decides contact from the force, feeds the contact buffer (clearing it
    when contact is lost), processes a camera frame if one came, asks every source, selects
    ``p`` and ``n``, and, while in contact, remembers the selection as the history. The force
    normal is offered only in contact, so the model is re-initialised from it on touching,
    never from sensor noise in free space. The trajectory normal takes its sign from ``n_F``.
    """

    def __init__(
        self, params: PlaneEstimatorParams | None = None, *, rng: np.random.Generator | None = None
    ) -> None:
        self.params = params = PlaneEstimatorParams() if params is None else params
        self.buffer = ContactBuffer(
            params.buffer_size, params.spatial_constant, params.max_trajectory_measure, params.min_spread
        )
        self.vision = VisionPlaneSource(
            params.vision_threshold,
            (params.region_width, params.region_height),
            params.min_inlier_ratio,
            params.vision_cutoff,
            min_valid_fraction=params.min_valid_fraction,
            max_tilt_deg=params.max_plane_tilt,
            rng=rng,
        )
        self.history = HistorySource(params.history_radius)

    def reset(self) -> None:
        """Forget everything: buffer, vision filter and history."""
        self.buffer.clear()
        self.vision.reset()
        self.history.clear()

    def _gate(self, n_T: SourceEstimate, n_F: SourceEstimate) -> SourceEstimate:
        """Our addition to Sec. III-C: friction keeps the force within 45° of the true normal
        (at µ ≤ 1, Sec. III-A), so a trajectory normal much farther from the force's is not
        the surface's; it is what an arm that gives under load traces while pressing in."""
        if not n_T.reliable or n_T.value is None or n_F.value is None:
            return n_T
        cosine = float(n_T.value @ n_F.value)
        if cosine < math.cos(math.radians(self.params.trajectory_force_gate)):
            return SourceEstimate(n_T.value, False, n_T.measure)
        return n_T

    def step(
        self,
        t: float,
        tip_position: npt.ArrayLike,
        force: npt.ArrayLike,
        frame: Frame | VisionFrame | None = None,
    ) -> PlaneEstimate:
        """One estimation step at time ``t`` [s].

        tip_position: the tip position from the joint encoders, x/y (2,) [m]
        force: the measured environment force on the tip ``F_e``, x/y (2,) [N]
        frame: a new camera frame ``(disparity, camera, tip_position_3d)``, or the outcome of
            its plane search done elsewhere (a :class:`VisionFrame`), or None
        """
        tip = planar(tip_position, "tip_position")
        threshold = self.params.force_threshold
        p_P = contact_position(tip, force, threshold)  # Sec. III-B
        in_contact = p_P.reliable
        n_F = force_normal(force, threshold)  # Sec. III-A, offered only in contact
        if in_contact:
            self.buffer.add(tip)
            n_T = self._gate(self.buffer.estimate(n_F.value), n_F)  # Sec. III-C
        else:
            self.buffer.clear()
            n_T = NO_ESTIMATE
        if isinstance(frame, VisionFrame):
            self.vision.accept(t, frame)
        elif frame is not None:
            self.vision.update(t, *frame)
        p_V, n_V = self.vision.estimate()  # Sec. III-D
        p_H, n_H = self.history.estimate(tip)  # Sec. III-E
        chosen = select(in_contact, p_P, p_V, p_H, n_T, n_V, n_H, n_F)  # Sec. IV
        if in_contact and chosen.p is not None and chosen.n is not None:
            self.history.remember(chosen.p, chosen.n, tip)
        sources = {"p_P": p_P, "p_V": p_V, "p_H": p_H, "n_T": n_T, "n_V": n_V, "n_H": n_H, "n_F": n_F}
        return PlaneEstimate(chosen.p, chosen.n, chosen.p_source, chosen.n_source, in_contact, sources)
