"""The geometry half of the point-cloud remote side (Sec. III-C and III-E.1 of the point-cloud
MMT paper): from ToF frames to the depth maps the local side models the objects from.

:class:`GeometryPipeline` takes one ToF frame per call, in free space, and returns the map
to send when one is due:

1. the robot's own pixels and the flying pixels at depth edges are removed
   (:mod:`lagless.systems.pointcloud.self_filter`); with ``prefilter = "centred"`` (our default) also
   every pixel whose ray passes the robot's known shape (:func:`robot_silhouette`);
2. the 5x5 median and the temporal average over N = round(50 / r) frames, r the geometry
   rate of eq. (4) for the tool's speed; our addition: the average restarts once the camera
   (which rides on the robot) has moved ``average_motion``, since frames from different
   places do not average per pixel;
3. at the rate r (:class:`lagless.systems.pointcloud.transmission.GeometryRateLimiter`), the inpainted map,
   quantised to ``depth_scale`` steps (uint16, 0 = invalid), with the camera's pose; our
   addition: a map averaged over fewer frames than the one sent last, from within
   ``new_view`` of where that one was taken, is not sent (it would replace a better model).

The prefilter, ``prefilter``:

* ``"paper"`` (:class:`.depth_filters.DepthPrefilter`): the 5x5 median of the valid pixels
  of each window, which also fills an invalid pixel from its valid neighbours;
* ``"centred"`` (our default, :class:`CentredPrefilter`): the robot's silhouette removed as
  well, and the median of a window centred on the pixel and wholly valid (5x5, else 3x3,
  else the pixel itself; :func:`centred_median`); the holes are left to the inpainting. Why:
  a tilted surface's depth changes by millimetres from pixel to pixel (3-4 mm per row on the
  book-and-plank scene), and a window cut by a hole holds only the pixels on one side of its
  centre, so its median is the depth a pixel or two away. Around the hole that the tool and
  its rod leave (where the tool is about to touch), ``"paper"`` puts the surface 1 mm too
  high on average and up to 6 mm in places; ``"centred"`` keeps it within 0.3 mm (25
  frames at the hover above point A). The two parts go together: pixels next to a hole are
  not median-filtered, so the robot's flying pixels must be gone first, which the
  silhouette (known geometry, measured pose) does whatever depth the camera reports there.

:class:`GeometryWorker` runs the same pipeline in a worker process (:mod:`lagless.worker`):
in a simulated run one frame behind (a frame's map is collected at the next ToF frame); in
a live run's robot side whenever it is ready, so that the control loop never waits for it.
"""

from __future__ import annotations

from typing import Literal, NamedTuple, Protocol

import mujoco
import numpy as np
import numpy.typing as npt
from numpy.lib.stride_tricks import sliding_window_view
from scipy import ndimage

from lagless.errors import ConfigError
from lagless.sensors.raycast import POSES, PosedScene
from lagless.systems.pointcloud.deprojection import RigidTransform, ToFIntrinsics
from lagless.systems.pointcloud.depth_filters import (
    DepthPrefilter,
)
from lagless.systems.pointcloud.self_filter import (
    Pinhole,
    RobotShape,
    robot_box,
    without_edges,
    without_robot,
)
from lagless.systems.pointcloud.tof import ToFCamera, ToFParams
from lagless.systems.pointcloud.transmission import GeometryRateLimiter
from lagless.worker import NodeWorker

__all__ = [
    "PREFILTERS",
    "CentredPrefilter",
    "GeometryFrame",
    "GeometryPipeline",
    "GeometrySettings",
    "GeometryWorker",
    "centred_median",
    "robot_silhouette",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Prefilter = Literal["paper", "centred"]
PREFILTERS: tuple[Prefilter, ...] = ("paper", "centred")
"""The prefilters of the module docstring."""
_TOF_POSES = (*POSES, "site_xpos")  # the camera rides on a site of the robot


class GeometrySettings(NamedTuple):
    """What the pipeline needs of the remote side's parameters (SI: m, m/s, px)."""

    shape: RobotShape
    edge_jump: float
    average_motion: float
    new_view: float
    depth_scale: float
    timestep: float
    prefilter: Prefilter = "centred"


class GeometryFrame(NamedTuple):
    """A depth map to send: counts of ``depth_scale`` (H, W) uint16, 0 = invalid, and the
    camera's pose (world from camera) when it was taken."""

    counts: npt.NDArray[np.uint16]
    camera_in_world: RigidTransform


def robot_silhouette(camera: Pinhole, tool: FloatArray, shape: RobotShape) -> BoolArray:
    """The pixels (H, W) whose ray passes within ``shape.margin`` [m] of the tool sphere (centre
    ``tool`` (3,) [m], world) or of its rod (a vertical segment ``rod_length`` [m] up from the
    tool centre), grown by ``shape.dilation`` pixels: the pixels that see the robot, found from
    its known geometry and measured pose, whatever depth the camera reports there (a noisy
    depth on the robot's outline can put its point outside any margin)."""
    mask = np.zeros((camera.height, camera.width), dtype=bool)
    box = robot_box(camera, tool, shape)
    if box is None:
        return mask
    r0, r1, c0, c1 = box
    rows, cols = np.mgrid[r0:r1, c0:c1]
    local = np.stack(
        ((cols - camera.cx) / camera.fx, (rows - camera.cy) / camera.fy, np.ones(rows.shape)), axis=-1
    )
    d = local @ camera.rotation.T
    d /= np.linalg.norm(d, axis=-1, keepdims=True)  # unit ray directions, world frame
    r = camera.position - tool  # from the tool centre to the optical centre [m]
    along = d @ r
    # the sphere: the ray's closest approach to the tool centre (rays only go forward, t >= 0)
    t = np.maximum(-along, 0.0)
    near_tool = np.sum((r + t[..., None] * d) ** 2, axis=-1) < (shape.tool_radius + shape.margin) ** 2
    # the rod, segment tool + s w, 0 <= s <= 1: the closest points of ray and segment
    w = np.array((0.0, 0.0, shape.rod_length))
    ww = float(w @ w)
    if ww > 0.0:
        b = d @ w
        f = float(r @ w)
        denom = np.maximum(ww - b * b, 1e-12)
        s_ = np.clip((f - along * b) / denom, 0.0, 1.0)
        t = np.maximum(s_ * b - along, 0.0)
        s_ = np.clip((t * b + f) / ww, 0.0, 1.0)
        gap = r + t[..., None] * d - s_[..., None] * w
        near_rod = np.sum(gap**2, axis=-1) < (shape.rod_radius + shape.margin) ** 2
        near_tool |= near_rod
    mask[r0:r1, c0:c1] = near_tool
    if shape.dilation > 0 and mask.any():
        mask = ndimage.binary_dilation(mask, iterations=shape.dilation)
    return mask


def centred_median(depth: FloatArray) -> FloatArray:
    """A median of ``depth`` (H, W) [m] (NaN: invalid) over windows centred on each pixel:
    5x5 where all 25 pixels are valid, else 3x3 where all 9 are, else the pixel's own depth;
    invalid pixels stay invalid (NaN) and beyond the image border nothing is valid.

    Unlike :func:`.depth_filters.median5` (the median of the valid pixels of a window,
    which fills holes), a window here is never cut, so on a tilted surface, whose depth
    ramps across the image, the median stays the depth at its centre."""
    d = np.asarray(depth, dtype=float)
    valid = np.isfinite(d)
    whole = 1.0 - 1e-9  # a window's share of valid pixels when all are valid
    full5 = ndimage.uniform_filter(valid.astype(float), 5, mode="constant") > whole
    out: FloatArray = d.copy()
    rows, cols = np.nonzero(full5)  # whole windows: their 13th of 25 values, median5's value there
    if rows.size:
        windows = sliding_window_view(d, (5, 5))[rows - 2, cols - 2].reshape(-1, 25)
        out[rows, cols] = np.partition(windows, 12, axis=-1)[:, 12]
    full3 = valid & ~full5 & (ndimage.uniform_filter(valid.astype(float), 3, mode="constant") > whole)
    rows, cols = np.nonzero(full3)  # the few pixels near holes and borders
    if rows.size:
        window = np.stack([d[rows + dr, cols + dc] for dr in (-1, 0, 1) for dc in (-1, 0, 1)], axis=-1)
        out[rows, cols] = np.median(window, axis=-1)
    out[~valid] = np.nan
    return out


class CentredPrefilter(DepthPrefilter):
    """The prefilter chain of Sec. III-C with :func:`centred_median` in place of the 5x5
    median: median → temporal average over N = round(50 / r) frames → inpainting of eq. (1);
    everything but the median is :class:`lagless.systems.pointcloud.depth_filters.DepthPrefilter`'s."""

    @staticmethod
    def median(depth: np.ndarray) -> np.ndarray:
        """:func:`centred_median`."""
        return centred_median(depth)


class _Camera(Protocol):
    position: FloatArray


class GeometryPipeline:
    """The pipeline of the module docstring, for the ToF camera ``camera``."""

    def __init__(self, camera: ToFCamera, settings: GeometrySettings) -> None:
        self.camera = camera
        self.settings = settings
        fx, fy, cx, cy = camera.intrinsics
        tof = camera.params
        self.intrinsics = ToFIntrinsics(tof.width, tof.height, fx, fy, cx, cy, tof.min_range, tof.max_range)
        if settings.prefilter not in PREFILTERS:
            raise ConfigError(f"prefilter must be one of {', '.join(PREFILTERS)}, got {settings.prefilter!r}")
        self.prefilter: DepthPrefilter = (
            DepthPrefilter(self.intrinsics)
            if settings.prefilter == "paper"
            else CentredPrefilter(self.intrinsics)
        )
        self.limiter = GeometryRateLimiter(settings.timestep)
        self.frame_errors = 0
        self._window_start = camera.position
        self._sent_frames = 0  # frames averaged into the map sent last
        self._sent_from = np.full(3, np.inf)  # where the camera was then [m]
        # the camera rides on the robot without turning: the robot's silhouette in its image
        # stays the same while the tool keeps its place relative to the camera
        self._silhouette: tuple[FloatArray, BoolArray] | None = None

    def reset(self) -> None:
        """Forget the frames averaged so far (the next frame starts a new average)."""
        self.prefilter.reset()
        self._window_start = self.camera.position

    def frame(self, tick: int, tool: FloatArray, speed: float) -> GeometryFrame | None:
        """One ToF frame at ``tick``, the tool at ``tool`` (3,) [m] moving at ``speed`` [m/s]:
        the map to send now, or None."""
        s = self.settings
        camera = self.camera
        rate = 1.0 / (self.limiter.interval_ticks(speed) * s.timestep)
        fx, fy, cx, cy = camera.intrinsics
        pinhole = Pinhole(
            camera.position, camera.rotation, fx, fy, cx, cy, self.intrinsics.width, self.intrinsics.height
        )
        depth = camera.capture()
        if s.prefilter == "centred":
            depth[self._robot_pixels(pinhole, tool)] = np.nan
        depth = without_edges(without_robot(depth, pinhole, tool, s.shape), s.edge_jump)
        here = camera.position
        if float(np.linalg.norm(here - self._window_start)) > s.average_motion:
            self.prefilter.reset()
            self._window_start = here
        try:
            self.prefilter.push(depth, rate)  # median and temporal average: every frame
        except ConfigError:  # an empty or invalid frame: skip it, keep the loop running
            self.frame_errors += 1
            return None
        if not self.limiter.is_due(tick, speed):
            return None
        self.limiter.sent(tick)
        averaged = self.prefilter.averaged_frames
        if averaged < self._sent_frames and float(np.linalg.norm(here - self._sent_from)) < s.new_view:
            return None
        self._sent_frames, self._sent_from = averaged, here
        filtered = self.prefilter.current().depth  # inpainting: only for the maps sent
        counts = np.clip(np.rint(np.nan_to_num(filtered, nan=0.0) / s.depth_scale), 0, 65535)
        return GeometryFrame(counts.astype(np.uint16), RigidTransform(camera.rotation, camera.position))

    def _robot_pixels(self, pinhole: Pinhole, tool: FloatArray) -> BoolArray:
        """:func:`robot_silhouette`, recomputed only when the tool has moved relative to the
        camera (by more than 1 µm) or the camera has turned."""
        relative = np.concatenate(
            (np.asarray(tool, dtype=float) - pinhole.position, pinhole.rotation.ravel())
        )
        cached = self._silhouette
        if cached is None or float(np.max(np.abs(cached[0] - relative))) > 1e-6:
            cached = self._silhouette = (relative, robot_silhouette(pinhole, tool, self.settings.shape))
        return cached[1]


class _GeometryNode:
    """What the worker process holds for one :class:`GeometryWorker`: one call a ToF frame."""

    def __init__(
        self, model: mujoco.MjModel, params: ToFParams, rng: np.random.Generator, settings: GeometrySettings
    ) -> None:
        self.scene = PosedScene(model)
        self.pipeline = GeometryPipeline(ToFCamera(self.scene, params, rng), settings)

    def __call__(
        self, poses: tuple[np.ndarray, ...], tick: int, tool: FloatArray, speed: float
    ) -> tuple[GeometryFrame | None, int]:
        self.scene.pose(poses, _TOF_POSES)
        return self.pipeline.frame(tick, tool, speed), self.pipeline.frame_errors


class GeometryWorker:
    """:class:`GeometryPipeline` in a worker process: :meth:`submit` a frame now,
    :meth:`collect` its result later (in order). ``model``: the scene's model (the process
    poses its own copy); ``params``, ``rng``: the ToF camera's; ``settings``: the pipeline's."""

    def __init__(
        self, model: mujoco.MjModel, params: ToFParams, rng: np.random.Generator, settings: GeometrySettings
    ) -> None:
        self._worker = NodeWorker("ToF", _GeometryNode, model, params, rng, settings)
        self.frame_errors = 0

    @property
    def pending(self) -> int:
        """Frames submitted and not yet collected."""
        return self._worker.pending

    @property
    def ready(self) -> bool:
        """Whether the oldest frame's result has come (:meth:`collect` then does not wait for
        the pipeline); never waits."""
        return self._worker.ready()

    def submit(self, data: mujoco.MjData, tick: int, tool: FloatArray, speed: float) -> None:
        """A ToF frame of the scene as ``data`` poses it now (see :meth:`GeometryPipeline.frame`)."""
        poses = tuple(getattr(data, name).copy() for name in _TOF_POSES)
        self._worker.submit(poses, tick, np.array(tool, dtype=float), float(speed))

    def collect(self) -> GeometryFrame | None:
        """The result of the oldest frame not yet collected (waits for it)."""
        frame, self.frame_errors = self._worker.collect()
        return frame  # type: ignore[no-any-return]

    def close(self) -> None:
        """Hand the process back to the pool (idempotent)."""
        self._worker.close()
