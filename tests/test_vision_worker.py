"""Tests of the vision worker process (lagless.systems.planar.vision_worker): it gives the frames
the camera and the plane search give in this process, in order, and fails loudly."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from lagless import worker as worker_module
from lagless.errors import LaglessError
from lagless.systems.planar.stereo import StereoCamera, StereoParams, default_camera_model
from lagless.systems.planar.vision import VisionFrame, VisionPlaneSource
from lagless.systems.planar.vision_worker import VisionWorker
from lagless.systems.planar.world import build_curved_world

ANGLES = (0.3, 0.1, -0.2, -0.6, 0.45)  # arc angles of the tip [rad], touching the surface


def _same(a: VisionFrame, b: VisionFrame) -> bool:
    def equal(x: np.ndarray | None, y: np.ndarray | None) -> bool:
        return (x is None and y is None) or (x is not None and y is not None and np.array_equal(x, y))

    ratios_equal = a.inlier_ratio == b.inlier_ratio or (
        math.isnan(a.inlier_ratio) and math.isnan(b.inlier_ratio)
    )
    return (
        a.reliable == b.reliable
        and ratios_equal
        and a.valid_fraction == b.valid_fraction
        and equal(a.p, b.p)
        and equal(a.n, b.n)
    )


def test_the_worker_gives_the_frames_of_the_camera_here_in_order() -> None:
    world = build_curved_world()
    model, params = default_camera_model(), StereoParams()
    here = StereoCamera(world, model, np.random.default_rng(3), params)
    search_here = VisionPlaneSource(rng=np.random.default_rng(4))
    worker = VisionWorker(
        world.model, model, params, np.random.default_rng(3), VisionPlaneSource(rng=np.random.default_rng(4))
    )
    expected = []
    try:
        for angle in ANGLES:
            tip = world.arc_point(angle, 0.003)
            world.set_joint_positions(world.kinematics.inverse(tip))
            expected.append(search_here.search(here.capture(), model, world.tip_position()))
            worker.submit(world.data, world.tip_position())
            assert worker.pending >= 1
            if worker.pending == 2:  # collected one exposure late, as the remote side does
                assert _same(worker.collect(), expected[-2])
        assert _same(worker.collect(), expected[-1])
        assert worker.pending == 0
    finally:
        worker.close()
    assert sum(f.reliable for f in expected) >= 3  # the frames say something


def test_misuse_and_failures_raise_a_clear_error() -> None:
    world = build_curved_world()
    model, params = default_camera_model(), StereoParams()
    worker = VisionWorker(world.model, model, params, np.random.default_rng(0), VisionPlaneSource())
    with pytest.raises(LaglessError, match="no vision call is pending"):
        worker.collect()
    worker.submit(world.data, (math.nan, 0.0, 0.0))  # the search refuses a NaN tip
    with pytest.raises(LaglessError, match="vision process failed: ConfigError: tip_position"):
        worker.collect()
    with pytest.raises(LaglessError, match="closed"):
        worker.submit(world.data, world.tip_position())
    worker.close()  # idempotent after a failure


def test_a_closed_worker_hands_its_process_to_the_next() -> None:
    world = build_curved_world()
    model, params = default_camera_model(), StereoParams()
    first = VisionWorker(world.model, model, params, np.random.default_rng(0), VisionPlaneSource())
    first.submit(world.data, world.tip_position())  # closed with an outcome not collected
    process = first._worker._process
    first.close()
    first.close()
    second = VisionWorker(world.model, model, params, np.random.default_rng(0), VisionPlaneSource())
    try:
        assert second._worker._process is process
        second.submit(world.data, world.tip_position())
        assert isinstance(second.collect(), VisionFrame)
    finally:
        second.close()
    assert process in worker_module._idle


def test_ready_says_without_waiting_when_a_result_has_come() -> None:
    """``ready`` is false with nothing pending, turns true once the oldest call's result has
    come (the set-up's reply read on the way), and ``collect`` then gives that result; a
    second call's readiness is its own."""
    from lagless.systems.pointcloud.cloud_model import _TreeNode

    points = np.random.default_rng(0).uniform(size=(2000, 3))
    worker = worker_module.NodeWorker("KD-tree", _TreeNode)
    try:
        assert not worker.ready()
        for k in range(2):
            worker.submit(points[: 1000 * (k + 1)])
            looks = 0
            while not worker.ready():
                looks += 1
                assert looks < 100_000, "no result within about 10 s"
                time.sleep(1e-4)
            assert worker.ready() and worker.pending == 1  # it stays ready until collected
            assert worker.collect().n == 1000 * (k + 1)
            assert not worker.ready()
    finally:
        worker.close()
