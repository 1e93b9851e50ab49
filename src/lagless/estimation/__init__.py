"""Remote-side estimation of the local plane model from force, position, path and vision.

The sources of Sec. III of the vision-augmented MMT paper (:mod:`.sources`,
:mod:`.trajectory`, :mod:`.vision`, with the RANSAC plane fit of :mod:`.ransac`) and the
hierarchical selection of Sec. IV that combines them (:mod:`.selector`).
"""

from lagless.estimation.ransac import DegenerateInput, PlaneFit, fit_plane
from lagless.estimation.ransac_reference import fit_plane_reference
from lagless.estimation.selector import (
    Frame,
    PlaneEstimate,
    PlaneEstimator,
    PlaneEstimatorParams,
    Selection,
    select,
)
from lagless.estimation.sources import (
    NO_ESTIMATE,
    HistorySource,
    SourceEstimate,
    contact_position,
    force_normal,
)
from lagless.estimation.trajectory import ContactBuffer
from lagless.estimation.vision import VisionFrame, VisionPlaneSource
from lagless.estimation.vision_worker import VisionWorker

__all__ = [
    "NO_ESTIMATE",
    "ContactBuffer",
    "DegenerateInput",
    "Frame",
    "HistorySource",
    "PlaneEstimate",
    "PlaneEstimator",
    "PlaneEstimatorParams",
    "PlaneFit",
    "Selection",
    "SourceEstimate",
    "VisionFrame",
    "VisionPlaneSource",
    "VisionWorker",
    "contact_position",
    "fit_plane",
    "fit_plane_reference",
    "force_normal",
    "select",
]
