"""The local side's point-cloud model: a live run's decoding thread and tree-building worker
process give the same model, in the same order, as a simulation's decoding at once."""

import dataclasses

import numpy as np
import pytest

from lagless.codecs.stream import DepthStreamEncoder
from lagless.errors import LaglessError
from lagless.messages import ModelUpdate, Packet
from lagless.systems.pointcloud.cloud_feedback import CloudFeedback, cloud_update, properties_update
from lagless.systems.pointcloud.cloud_model import ProcessTreeBuilder, build_tree
from lagless.systems.pointcloud.deprojection import RigidTransform
from lagless.systems.pointcloud.proxy import CloudProxyParams
from lagless.worker import NodeWorker

INTRINSICS = (100.0, 100.0, 39.5, 29.5)  # fx, fy, cx, cy [px] of an 80 x 60 map
SCALE = 1e-4  # [m per count]


def depth_frames(n: int) -> list[np.ndarray]:
    """A tilted plane seen by a camera, moving a little from frame to frame, with holes."""
    rng = np.random.default_rng(3)
    rows, cols = np.mgrid[0:60, 0:80]
    frames = []
    for i in range(n):
        counts = (3000 + 4 * rows + 2 * cols + 5 * i).astype(np.uint16)
        counts[rng.random(counts.shape) < 0.05] = 0  # invalid pixels
        frames.append(counts)
    return frames


def packets(frames: list[np.ndarray], drop: int | None = None) -> list[Packet]:
    encoder = DepthStreamEncoder(codec="rvl", gop=4)
    pose = RigidTransform(np.eye(3), np.array((0.0, 0.0, 0.5)))
    out = []
    for i, counts in enumerate(frames):
        update = cloud_update(i + 1, encoder.encode(counts), pose, INTRINSICS, SCALE)
        if i != drop:  # a lost P-frame's reference: the next ones wait for the I-frame
            out.append(Packet(i, 0.001 * i, update, 0))
    out.append(Packet(len(frames), 0.1, properties_update(len(frames) + 1, 900.0, 0.3), 0))
    return out


def feed(live: bool, stream: list[Packet]) -> CloudFeedback:
    feedback = CloudFeedback(CloudProxyParams(), 0.5, (0.0, 0.0, 0.0), 1.0, deterministic=not live)
    for packet in stream:
        feedback.on_packet(packet)
    feedback.close()  # waits for the threads' work in progress
    return feedback


def test_live_decoding_off_the_haptic_loop_gives_the_simulations_model() -> None:
    for drop in (None, 5):
        stream = packets(depth_frames(10), drop)
        plain, live = feed(False, stream), feed(True, stream)
        assert live.geometry_frames == plain.geometry_frames == (10 if drop is None else 7)
        assert live.rejected == plain.rejected == 0
        a, b = plain.model.current(), live.model.current()
        assert a.points.shape[0] > 1000
        assert np.array_equal(a.points, b.points)  # the newest frame, built and swapped in
        assert b.tree is not None and b.tree.n == b.points.shape[0]


def test_a_corrupted_frame_is_rejected_off_the_loop_too() -> None:
    stream = packets(depth_frames(3))
    bad = stream[1].message
    assert isinstance(bad, ModelUpdate)
    stream[1] = stream[1]._replace(message=dataclasses.replace(bad, data=bad.data[:-7] + b"garbage"))
    plain, live = feed(False, stream), feed(True, stream)
    assert live.rejected == plain.rejected == 1
    assert live.geometry_frames == plain.geometry_frames


def test_an_unexpected_error_in_the_decoding_thread_drops_one_frame_only() -> None:
    stream = packets(depth_frames(6))  # groups of 4: I P P P I P
    feedback = CloudFeedback(CloudProxyParams(), 0.5, (0.0, 0.0, 0.0), 1.0, deterministic=False)
    add = feedback._add_frame
    calls = []

    def flaky(frame):  # the first frame's decoding fails in a way no decoder foresaw
        calls.append(frame)
        if len(calls) == 1:
            raise ValueError("boom")
        add(frame)

    feedback._add_frame = flaky  # type: ignore[method-assign]
    for packet in stream:
        feedback.on_packet(packet)
    feedback.close()
    assert feedback.rejected == 1 and isinstance(feedback.last_error, ValueError)
    # the lost I-frame's P-frames wait for the next I-frame (never decoded wrongly)
    assert len(calls) == 6 and feedback.geometry_frames == 2


def test_a_tree_built_in_the_worker_process_answers_as_one_built_here() -> None:
    points = np.random.default_rng(4).normal(size=(5000, 3))
    builder = ProcessTreeBuilder()
    try:
        there = builder(points)
        again = builder(points[:100])  # the worker serves one build after another
    finally:
        builder.close()
    here = build_tree(points)
    probes = points[:50] + 0.01
    (d_here, i_here), (d_there, i_there) = here.query(probes, k=3), there.query(probes, k=3)
    np.testing.assert_array_equal(d_here, d_there)
    np.testing.assert_array_equal(i_here, i_there)
    assert sorted(here.query_ball_point(probes[0], 0.3)) == sorted(there.query_ball_point(probes[0], 0.3))
    assert again.n == 100


def test_a_failed_worker_process_falls_back_to_building_here(monkeypatch: pytest.MonkeyPatch) -> None:
    points = np.random.default_rng(5).normal(size=(500, 3))
    builder = ProcessTreeBuilder()

    def gone(self: NodeWorker) -> object:
        raise LaglessError("the KD-tree process is gone (test)")

    monkeypatch.setattr(NodeWorker, "collect", gone)
    try:
        tree = builder(points)
        again = builder(points[:10])
    finally:
        builder.close()
    assert builder.failure is not None and "gone" in str(builder.failure)
    assert tree.n == 500 and again.n == 10
    np.testing.assert_array_equal(tree.query(points[:5])[1], build_tree(points).query(points[:5])[1])
