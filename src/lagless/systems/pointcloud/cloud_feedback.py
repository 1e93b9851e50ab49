"""The local point-cloud model of the point-cloud MMT paper: its update messages, and its
rendering on the local side (Sec. III-F and III-G).

Three kinds of :class:`~lagless.messages.ModelUpdate` come back from the remote side:

* ``"cloud"`` (geometry, sent in free space): ``data`` is one frame of a depth stream
  (:mod:`lagless.codecs.stream`: a uint16 depth map in units of ``depth_scale``, 0 =
  invalid); ``values`` are the camera's pose when it took the frame, world-from-camera
  (translation (3,), rotation (9,) row by row), its intrinsics ``fx, fy, cx, cy`` [px] and
  ``depth_scale`` [m per count]. The local side decodes it, deprojects it (eq. (2)) and
  moves it to the world frame (eq. (3)), and swaps the new cloud in.
* ``"properties"`` (sent in contact, when they change by more than a JND, eq. (9)):
  ``values = (k, µ)``; the local side blends to them over 500 ms (Fig. 7 right).
* ``"shift"`` (Sec. IV): ``values = (dx, dy, dz)``, a move of the whole model [m].

Positions on the local side are the device's, in its frame; the model lives in the robot's
world frame, and the device maps onto it as ``x = origin + scale · x_device``. Forces are
not scaled: the operator feels the force the model gives the robot's tool at that point.
"""

from __future__ import annotations

import math
import queue
import threading
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.codecs.stream import DepthStreamDecoder
from lagless.errors import DecodeError, LaglessError
from lagless.messages import Message, ModelUpdate, OperatorCommand, Packet
from lagless.operators.device import HapticDevice
from lagless.priority import background_thread
from lagless.systems.pointcloud.blend import ParameterBlend
from lagless.systems.pointcloud.cloud_model import CloudModel, ProcessTreeBuilder
from lagless.systems.pointcloud.deprojection import RigidTransform, ToFIntrinsics, deproject
from lagless.systems.pointcloud.proxy import CloudProxy, CloudProxyParams, CloudRenderState

__all__ = [
    "CLOUD_MODEL",
    "PROPERTIES_MODEL",
    "SHIFT_MODEL",
    "CloudFeedback",
    "CloudFrame",
    "cloud_points",
    "cloud_update",
    "parse_cloud_update",
    "properties_update",
    "shift_update",
]

CLOUD_MODEL = "cloud"
PROPERTIES_MODEL = "properties"
SHIFT_MODEL = "shift"
_CLOUD_VALUES = 3 + 9 + 4 + 1


class CloudFrame(NamedTuple):
    """A geometry update, decoded: the camera's pose, intrinsics and depth scale, and the
    stream packet of its depth map."""

    camera_in_world: RigidTransform
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale: float
    packet: bytes


def cloud_update(
    revision: int,
    packet: bytes,
    camera_in_world: RigidTransform,
    intrinsics: tuple[float, float, float, float],
    depth_scale: float,
) -> ModelUpdate:
    """The ``"cloud"`` update carrying one depth-stream ``packet`` taken by a camera at
    ``camera_in_world`` with intrinsics ``(fx, fy, cx, cy)`` [px], ``depth_scale`` [m/count]."""
    values = (
        *np.asarray(camera_in_world.translation, dtype=float).tolist(),
        *np.asarray(camera_in_world.rotation, dtype=float).reshape(-1).tolist(),
        *(float(v) for v in intrinsics),
        float(depth_scale),
    )
    return ModelUpdate(CLOUD_MODEL, revision, tuple(values), packet)


def parse_cloud_update(update: ModelUpdate) -> CloudFrame:
    """The frame of a ``"cloud"`` update; :class:`DecodeError` if it is not a well-formed one."""
    v = update.values
    if update.model != CLOUD_MODEL or len(v) != _CLOUD_VALUES:
        raise DecodeError(f"a cloud update has {_CLOUD_VALUES} values, got {len(v)} for {update.model!r}")
    try:
        pose = RigidTransform(np.array(v[3:12]).reshape(3, 3), np.array(v[0:3]))
    except LaglessError as exc:
        raise DecodeError(f"cloud update carries a bad camera pose: {exc}") from None
    fx, fy, cx, cy, scale = v[12:17]
    if not (fx > 0 and fy > 0 and scale > 0 and all(math.isfinite(x) for x in (cx, cy))):
        raise DecodeError("cloud update carries bad intrinsics or depth scale")
    return CloudFrame(pose, fx, fy, cx, cy, scale, update.data)


def cloud_points(frame: CloudFrame, counts: npt.NDArray[np.integer]) -> npt.NDArray[np.float64]:
    """The world points (N, 3) [m] of a decoded depth map ``counts`` (H, W) of ``frame``."""
    height, width = counts.shape
    intrinsics = ToFIntrinsics(width, height, frame.fx, frame.fy, frame.cx, frame.cy, 1e-6, 1e6)
    depth = np.where(counts > 0, counts.astype(float) * frame.depth_scale, np.nan)
    points: npt.NDArray[np.float64] = frame.camera_in_world.apply(deproject(depth, intrinsics))  # eq. (3)
    return points


def properties_update(revision: int, stiffness: float, friction: float) -> ModelUpdate:
    """The ``"properties"`` update: stiffness k [N/m] and friction coefficient µ [-]."""
    return ModelUpdate(PROPERTIES_MODEL, revision, (float(stiffness), float(friction)))


def shift_update(revision: int, delta: npt.ArrayLike) -> ModelUpdate:
    """The ``"shift"`` update: move the whole model by ``delta`` (3,) [m]."""
    return ModelUpdate(SHIFT_MODEL, revision, tuple(np.asarray(delta, dtype=float).reshape(3).tolist()))


class CloudFeedback:
    """Renders the newest point cloud with the friction-cone proxy, with blended k and µ.

    proxy: the proxy's parameters (k0 and µ0 are its stiffness and friction)
    blend_period: the updating period over which new k and µ are blended in [s] (0.5)
    origin, scale: the device-to-world mapping ``x = origin + scale · x_device`` [m], [-]

    Simulations decode each new cloud and build its KD-tree at once (``deterministic``).
    Live runs keep both off the haptic path: a decoding thread decodes the depth frames in
    their order (a P-frame needs its reference) and deprojects them, and the model's own
    thread has the tree built in a worker process and swaps it in
    (:class:`~lagless.systems.pointcloud.cloud_model.CloudModel`,
    :class:`~lagless.systems.pointcloud.cloud_model.ProcessTreeBuilder`); call
    :meth:`close` at the end to stop them. Malformed or undecodable updates are counted in
    :attr:`rejected` and ignored.
    """

    renders_model = True  # a local model: it stays valid while the link is down

    def __init__(
        self,
        proxy: CloudProxyParams,
        blend_period: float,
        origin: npt.ArrayLike,
        scale: float,
        *,
        deterministic: bool = True,
    ) -> None:
        self._builder = None if deterministic else ProcessTreeBuilder()
        self.model = CloudModel(deterministic=deterministic, tree_builder=self._builder)
        self.proxy = CloudProxy(self.model, proxy)
        self.blend = ParameterBlend(blend_period, k0=proxy.stiffness, mu0=proxy.friction)
        self.origin = np.asarray(origin, dtype=np.float64)
        self.scale = float(scale)
        self._decoder = DepthStreamDecoder()
        self._pending: list[tuple[float, float]] = []  # received (k, µ), applied at the next tick
        self.revision = -1
        self.rejected = 0
        self.geometry_frames = 0
        self.state: CloudRenderState | None = None  # of the last tick
        self.rendered = self.blend.value(0.0)  # (k [N/m], µ [-]) of the last tick
        self._force = np.zeros(3)
        self.last_error: BaseException | None = None  # of the decoding thread, if any
        self._frames: queue.SimpleQueue[CloudFrame | None] | None = None
        self._decoding: threading.Thread | None = None
        if not deterministic:
            self._frames = queue.SimpleQueue()
            self._decoding = background_thread(self._decode_frames, "cloud-decode")
            self._decoding.start()

    def _add_frame(self, frame: CloudFrame) -> None:
        """Decode and deproject one geometry frame and submit its points; raises
        :class:`~lagless.errors.LaglessError` for a frame that cannot be decoded."""
        counts = self._decoder.decode(frame.packet)
        if counts is None:  # its reference frame was lost: wait for the next I-frame
            return
        self.model.submit(cloud_points(frame, counts))
        self.geometry_frames += 1

    def _decode_frames(self) -> None:
        """The decoding thread of a live run: the frames in their order, until None."""
        frames = self._frames
        assert frames is not None
        while (frame := frames.get()) is not None:
            try:
                self._add_frame(frame)
            except Exception as exc:  # a bad frame is dropped; the thread, and the loop, go on
                self.rejected += 1
                self.last_error = exc

    def close(self) -> None:
        """Stop the decoding and tree-building threads (a live run's) once the frames
        received are decoded and the newest cloud is built and swapped in."""
        if self._frames is not None and self._decoding is not None:
            self._frames.put(None)
            self._decoding.join()
            self._frames = None
            self.model.wait()
        self.model.close()
        if self._builder is not None:
            self._builder.close()

    def on_packet(self, packet: Packet) -> None:
        msg = packet.message
        if not isinstance(msg, ModelUpdate) or msg.revision <= self.revision:
            return
        self.revision = msg.revision
        try:
            if msg.model == CLOUD_MODEL:
                frame = parse_cloud_update(msg)
                if self._frames is not None:
                    self._frames.put(frame)  # decoded off the haptic path
                else:
                    self._add_frame(frame)
            elif msg.model == PROPERTIES_MODEL and len(msg.values) == 2:
                self._pending.append((msg.values[0], msg.values[1]))
            elif msg.model == SHIFT_MODEL and len(msg.values) == 3:
                self.model.shift(msg.values)
            else:
                self.rejected += 1
        except LaglessError:
            self.rejected += 1

    def hip(self, position: np.ndarray) -> np.ndarray:
        """The haptic interaction point [m], world frame, of a device position [m]."""
        return self.origin + self.scale * np.asarray(position, dtype=np.float64)

    def force(self, t: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        for k, mu in self._pending:
            self.blend.receive(t, k, mu)
        self._pending.clear()
        k, mu = self.rendered = self.blend.value(t)
        self.proxy.set_stiffness(k)
        self.proxy.set_friction(mu)
        self.state = self.proxy.render(self.hip(position))
        self._force = self.state.force
        return self._force

    def command(self, device: HapticDevice) -> Message:
        # The operator's force on the handle is the force the device resists it with
        # (quasi-static), the master force f_m of Sec. IV, world frame.
        return OperatorCommand(
            tuple(device.position.tolist()),  # type: ignore[arg-type]
            tuple(device.velocity.tolist()),  # type: ignore[arg-type]
            tuple(self._force.tolist()),  # type: ignore[arg-type]
        )
