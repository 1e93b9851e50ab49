"""The stereo camera and the local plane search in a process of their own.

On a robot, disparity images come from a stereo node that works beside the controller, and
an image reaches the estimator some time after its exposure. :class:`VisionWorker` is that
node: at each exposure the remote side hands it the scene's poses and the tip's position; a
separate Python process renders the disparity image
(:class:`~lagless.systems.planar.stereo.StereoCamera`) and runs the local plane search
(:meth:`~lagless.systems.planar.vision.VisionPlaneSource.search`), and the outcome, a
:class:`~lagless.systems.planar.vision.VisionFrame`, is collected at the next exposure: one
frame period of latency (the ``latency`` of
:class:`~lagless.systems.planar.stereo.StereoParams`).

The process has its own copies of the scene, the camera's noise generator and the search's
RANSAC generator, and serves one exposure at a time in order, so a run is as reproducible
as with the camera in the same process, and gives the same frames (the tests check it). It
shares nothing with the remote side but the poses going in and the outcomes coming back;
the simulation waits for an outcome only when the process has not finished it within the
frame period.

The process, its pool and its protocol are :class:`lagless.worker.NodeWorker`'s.
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from lagless.sensors.camera import StereoCameraModel
from lagless.sensors.raycast import POSES, PosedScene
from lagless.systems.planar.stereo import StereoCamera, StereoParams
from lagless.systems.planar.vision import VisionFrame, VisionPlaneSource
from lagless.worker import NodeWorker

__all__ = ["VisionWorker"]


class _VisionNode:
    """What the worker process holds for one :class:`VisionWorker`: one call a frame."""

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: StereoCameraModel,
        params: StereoParams,
        rng: np.random.Generator,
        search: VisionPlaneSource,
    ) -> None:
        self.scene = PosedScene(model)
        self.camera = camera
        self.stereo = StereoCamera(self.scene, camera, rng, params)
        self.search = search

    def __call__(self, poses: tuple[np.ndarray, ...], tip: np.ndarray) -> VisionFrame:
        self.scene.pose(poses)
        return self.search.search(self.stereo.capture(), self.camera, tip)


class VisionWorker:
    """The stereo camera and the plane search of ``search``, in a worker process.

    model: the scene's MuJoCo model (the process poses its own copy)
    camera, params, rng: as for :class:`~lagless.systems.planar.stereo.StereoCamera`
    search: the vision source whose search parameters and RANSAC generator the process
        uses (a copy goes to the process; the caller's own is left alone)

    :meth:`submit` an exposure, :meth:`collect` its outcome later (in order); :meth:`close`
    when done. A failure of the process raises :class:`~lagless.errors.LaglessError`.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: StereoCameraModel,
        params: StereoParams,
        rng: np.random.Generator,
        search: VisionPlaneSource,
    ) -> None:
        self.camera = camera
        self.params = params
        self._worker = NodeWorker("vision", _VisionNode, model, camera, params, rng, search)

    @property
    def pending(self) -> int:
        """Exposures submitted and not yet collected."""
        return self._worker.pending

    def submit(self, data: mujoco.MjData, tip_position: npt.ArrayLike) -> None:
        """Expose a frame of the scene as ``data`` poses it now (after ``mj_step`` or
        ``mj_forward``), the tool tip at ``tip_position`` (3,) world [m]."""
        poses = tuple(getattr(data, name).copy() for name in POSES)
        self._worker.submit(poses, np.array(tip_position, dtype=float))

    def collect(self) -> VisionFrame:
        """The plane search of the oldest exposure not yet collected (waits for it)."""
        frame: VisionFrame = self._worker.collect()
        return frame

    def close(self) -> None:
        """Hand the process back to the pool (idempotent)."""
        self._worker.close()
