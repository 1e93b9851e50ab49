"""The local side's point-cloud model (point-cloud paper, Sec. III-E and III-G).

The remote side sends the environment as a point cloud; the local side renders it
directly on the points (:class:`~lagless.systems.pointcloud.proxy.CloudProxy`), and the rendering's
neighbour queries go through a KD-tree (:class:`scipy.spatial.cKDTree`).

Building the tree of a 19,200-point cloud takes milliseconds, longer than a 1 ms haptic
tick, so it is built off the haptic path: :meth:`CloudModel.submit` hands new points to a
background thread, which builds the tree and then publishes a new
:class:`CloudSnapshot` by one reference assignment under a lock. The haptic tick reads
:meth:`CloudModel.current` once per tick and so always sees one whole snapshot, never a
half-built tree: the old one until the new one is complete, then the new one.

A snapshot holds its points in the model's own frame plus an ``offset``: the world
position of a point is ``point + offset``. :meth:`CloudModel.shift` moves the whole model
(Sec. IV, position error compensation) by publishing a snapshot with the same points and
tree and a new offset, without a rebuild.

For simulations, ``deterministic=True`` builds every tree synchronously inside
:meth:`CloudModel.submit`, so which snapshot a tick sees depends on the tick only and
runs are bit-reproducible.

A background thread alone does not keep the haptic thread free: SciPy builds the tree
without releasing the interpreter's lock, so the haptic thread cannot run for the whole
build (here 3.4 ms for 19,200 points of a ToF surface, 5.7 ms for 19,200 random points).
:class:`ProcessTreeBuilder` builds it in a worker process instead (:mod:`lagless.worker`)
and sends it back pickled; unpickling it holds the lock for 0.1-0.3 ms. Live runs use it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from lagless.errors import ConfigError, LaglessError
from lagless.priority import background_thread
from lagless.worker import NodeWorker

__all__ = ["CloudModel", "CloudSnapshot", "ProcessTreeBuilder", "build_tree"]

FloatArray = npt.NDArray[np.float64]
TreeBuilder = Callable[[FloatArray], cKDTree]


class CloudSnapshot(NamedTuple):
    """One published state of the point-cloud model; never changed once published.

    points: the model's points in its own frame (N, 3) [m], read-only
    tree: the KD-tree of ``points``; None for an empty cloud
    revision: increases by one with every snapshot published (new points or a shift)
    offset: the model's shift (3,) [m]: a point's world position is ``point + offset``
    """

    points: FloatArray
    tree: cKDTree | None
    revision: int
    offset: FloatArray

    @property
    def size(self) -> int:
        """The number of points."""
        return int(self.points.shape[0])

    def world_points(self) -> FloatArray:
        """The points in the world frame (N, 3) [m] (a new array)."""
        world: FloatArray = self.points + self.offset
        return world


def build_tree(points: FloatArray) -> cKDTree:
    """The KD-tree used for rendering: balanced, 32 points a leaf. Measured on a 19,200-point
    ToF-like surface, its small ball queries (a few hundred points) are a third faster
    than those of the default 16 a leaf, and faster than an unbalanced tree's, which
    builds twice as fast; the build is off the haptic path, the query is not."""
    return cKDTree(points, leafsize=32)


class _TreeNode:
    """The worker process's node: :func:`build_tree` of the points it is given."""

    def __call__(self, points: FloatArray) -> cKDTree:
        return build_tree(points)


class ProcessTreeBuilder:
    """A tree builder (for :class:`CloudModel`) that runs :func:`build_tree` in a worker
    process, so that the build holds no lock the haptic thread needs (module notes). The
    same points give the same tree. One build at a time; :meth:`close` when done.

    If the worker process fails (it cannot start, or dies), this and every later build is
    made in the calling thread instead (the old way, with its pauses), and the failure is
    kept in :attr:`failure`: geometry keeps coming either way."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.failure: LaglessError | None = None
        self._worker: NodeWorker | None = None
        try:
            self._worker = NodeWorker("KD-tree", _TreeNode)
        except LaglessError as exc:
            self.failure = exc

    def __call__(self, points: FloatArray) -> cKDTree:
        with self._lock:
            if self._worker is not None:
                try:
                    self._worker.submit(points)
                    tree: cKDTree = self._worker.collect()
                    return tree
                except LaglessError as exc:
                    self.failure, worker, self._worker = exc, self._worker, None
                    worker.close()
            return build_tree(points)

    def close(self) -> None:
        """Hand the worker process back (idempotent)."""
        with self._lock:
            if self._worker is not None:
                self._worker.close()


def _frozen(array: FloatArray) -> FloatArray:
    array.setflags(write=False)
    return array


def _as_points(points: npt.ArrayLike) -> FloatArray:
    """``points`` as a fresh read-only (N, 3) float64 array, rows with a non-finite
    coordinate dropped; a ConfigError for another shape."""
    array = np.array(points, dtype=np.float64)
    if array.size == 0:
        return _frozen(np.empty((0, 3)))
    if array.ndim != 2 or array.shape[1] != 3:
        raise ConfigError(f"a point cloud must have shape (N, 3), got {array.shape}")
    keep = np.isfinite(array).all(axis=1)
    return _frozen(array if keep.all() else array[keep])


class CloudModel:
    """The point-cloud model that the local side renders, with its KD-tree.

    deterministic: build trees synchronously in :meth:`submit` (simulations), instead of
        in a background thread (live runs)
    tree_builder: makes the KD-tree of an (N, 3) array [m]; :func:`build_tree` by default
        (tests pass a slow one to watch a rebuild in progress)

    The background thread keeps only the newest submission: points submitted while a
    tree is being built replace any submission still waiting, so a slow build never
    queues up stale geometry; and a build that completes after a later submission was
    published (by :meth:`rebuild_now`) is dropped. A build that fails keeps the old
    snapshot and is kept in :attr:`last_error`. Use the model as a context manager, or
    call :meth:`close`, to stop the thread.
    """

    def __init__(self, *, deterministic: bool = False, tree_builder: TreeBuilder | None = None) -> None:
        self.deterministic = deterministic
        self._build: TreeBuilder = tree_builder or build_tree
        self._publish_lock = threading.Lock()
        self._snapshot = CloudSnapshot(_frozen(np.empty((0, 3))), None, 0, _frozen(np.zeros(3)))
        self._work = threading.Condition()
        self._pending: tuple[int, FloatArray] | None = None
        self._submitted = 0  # submissions so far; each one's number orders it
        self._published = 0  # the number of the submission now published
        self._busy = False
        self._closed = False
        self._worker: threading.Thread | None = None
        self.last_error: BaseException | None = None

    def current(self) -> CloudSnapshot:
        """The newest complete snapshot (one attribute read: safe from any thread)."""
        return self._snapshot

    def submit(self, points: npt.ArrayLike) -> None:
        """New geometry (N, 3) [m] in the model's frame; non-finite rows are dropped.

        Deterministic: built and published before this returns. Otherwise the tree is
        built in the background and :meth:`current` switches to it once it is complete.
        """
        cloud = _as_points(points)
        if self.deterministic or cloud.shape[0] == 0:
            self._publish(self._number(), cloud, self._build(cloud) if cloud.shape[0] else None)
            return
        with self._work:
            if self._closed:
                raise ConfigError("this CloudModel is closed; make a new one to submit points")
            self._pending = (self._number(), cloud)
            if self._worker is None:
                self._worker = background_thread(self._run, "cloud-tree")
                self._worker.start()
            self._work.notify_all()

    def rebuild_now(self, points: npt.ArrayLike) -> CloudSnapshot:
        """Build the tree of ``points`` [m] here and now and publish it; the new snapshot."""
        cloud = _as_points(points)
        self._publish(self._number(), cloud, self._build(cloud) if cloud.shape[0] else None)
        return self._snapshot

    def shift(self, delta: npt.ArrayLike) -> CloudSnapshot:
        """Move the whole model by ``delta`` (3,) [m] (Sec. IV), keeping its tree; the new
        snapshot. The shift adds up, and it carries over to geometry submitted later."""
        step = np.array(delta, dtype=np.float64).reshape(-1)
        if step.shape != (3,) or not np.isfinite(step).all():
            raise ConfigError(f"a model shift must be 3 finite numbers [m], got {delta!r}")
        with self._publish_lock:
            old = self._snapshot
            self._snapshot = old._replace(revision=old.revision + 1, offset=_frozen(old.offset + step))
            return self._snapshot

    def wait(self, timeout: float | None = None) -> bool:
        """Block until no submission is waiting or being built; False on ``timeout`` [s]."""
        with self._work:
            return self._work.wait_for(lambda: self._pending is None and not self._busy, timeout)

    def close(self) -> None:
        """Stop the background thread (after the build in progress, if any)."""
        with self._work:
            self._closed = True
            self._pending = None
            self._work.notify_all()
            worker = self._worker
        if worker is not None:
            worker.join()

    def __enter__(self) -> CloudModel:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _number(self) -> int:
        with self._publish_lock:
            self._submitted += 1
            return self._submitted

    def _publish(self, number: int, points: FloatArray, tree: cKDTree | None) -> None:
        """Publish submission ``number`` unless a later one is already published (a
        background build that ends after a later :meth:`rebuild_now` is dropped)."""
        with self._publish_lock:
            if number < self._published:
                return
            self._published = number
            old = self._snapshot
            self._snapshot = CloudSnapshot(points, tree, old.revision + 1, old.offset)  # the swap

    def _run(self) -> None:
        while True:
            with self._work:
                self._work.wait_for(lambda: self._pending is not None or self._closed)
                if self._pending is None:  # closed, nothing left
                    return
                (number, cloud), self._pending = self._pending, None
                self._busy = True
            try:
                self._publish(number, cloud, self._build(cloud))
            except Exception as exc:  # keep the old model; the haptic loop must go on
                self.last_error = exc
            finally:
                with self._work:
                    self._busy = False
                    self._work.notify_all()
