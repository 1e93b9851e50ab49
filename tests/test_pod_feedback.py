"""The space paper's local environment model (lagless.systems.space.pod_feedback): the propagated
pod in free space, the local model on contact (no jump), the contact force to the device."""

from __future__ import annotations

import numpy as np
import pytest

from lagless.clock import TICK
from lagless.messages import Packet, PodPose
from lagless.systems.space.display import Display
from lagless.systems.space.local_contact import ContactLaw, LocalContactModel, PodShape
from lagless.systems.space.phantom.robot import VirtualRobot
from lagless.systems.space.pod import PodParams
from lagless.systems.space.pod_feedback import PodFeedback
from lagless.systems.space.pod_state import ButterworthVelocity
from lagless.systems.space.propagation import PodPropagator
from lagless.systems.space.switching import ActiveModel, ModelSwitch

DELAY = 0.5  # round trip [s]


def _feedback(**options: object) -> tuple[PodFeedback, np.ndarray]:
    robot = VirtualRobot()
    base = -robot.position  # put the end effector at the world origin
    robot = VirtualRobot(base=tuple(base.tolist()))
    pod = PodParams(ax=0.0, ay=0.0)
    shape = PodShape(height=0.0)
    feedback = PodFeedback(
        ButterworthVelocity(),
        PodPropagator(pod, DELAY),
        robot,
        LocalContactModel(pod, ContactLaw(), shape),
        ModelSwitch(DELAY),
        Display("full"),
        robot.position,
        1.0,
        0.0,
        pod,
        **options,  # type: ignore[arg-type]
    )
    return feedback, robot.position.copy()


def _push(feedback: PodFeedback, effector: np.ndarray) -> tuple[list, list, list]:
    """A pod gliding in -x at 0.2 m/s into the end effector (which faces it along x), its
    fiducial poses arriving half a round trip late; the models, forces and shown pods."""
    half = PodShape().pod_half[0] + PodShape().effector_half[0]
    start_x, speed = effector[0] + half + 0.25, 0.2
    models, forces, shown = [], [], []
    device = np.zeros(3)
    for k in range(3000):
        t = k * TICK
        if k % 33 == 0:
            capture = t - DELAY / 2
            if capture >= 0.0:
                feedback.on_packet(
                    Packet(k, t, PodPose(capture, start_x - speed * capture, effector[1], 0.0), 52)
                )
        force = feedback.force(t, device, np.zeros(3))
        models.append(feedback.model)
        forces.append(np.linalg.norm(force))
        shown.append(None if feedback.pod_shown is None else feedback.pod_shown.copy())
    return models, forces, shown


def test_the_force_to_the_device_is_bounded_by_its_peak() -> None:
    feedback, effector = _feedback(max_force=0.05)
    models, forces, _ = _push(feedback, effector)
    assert ActiveModel.LOCAL in models
    assert max(forces) == pytest.approx(0.05)


def test_the_propagated_pod_becomes_the_local_one_on_contact_without_a_jump() -> None:
    feedback, effector = _feedback()
    half = PodShape().pod_half[0] + PodShape().effector_half[0]
    # a pod gliding in -x at 0.2 m/s toward the end effector (which faces it along x)
    start_x, speed = effector[0] + half + 0.25, 0.2
    models, forces, shown = [], [], []
    device = np.zeros(3)
    for k in range(3000):
        t = k * TICK
        if k % 33 == 0:  # a fiducial pose of the remote pod, arriving half a round trip later
            capture = t - DELAY / 2
            if capture >= 0.0:
                pose = PodPose(capture, start_x - speed * capture, effector[1], 0.0)
                feedback.on_packet(Packet(k, t, pose, 52))
        force = feedback.force(t, device, np.zeros(3))
        models.append(feedback.model)
        forces.append(np.linalg.norm(force))
        shown.append(None if feedback.pod_shown is None else feedback.pod_shown.copy())
    switch = next(k for k, m in enumerate(models) if m is ActiveModel.LOCAL)
    assert all(f == 0.0 for f in forces[:switch])  # free space: nothing felt
    assert max(forces[switch:]) > 0.05  # the pod pushes the end effector
    before, after = shown[switch - 1], shown[switch]
    assert before is not None and after is not None
    assert np.linalg.norm(after[:2] - before[:2]) < 1e-3  # no jump at the switch (Fig. 3)
    # the prediction made the contact come early: the remote pod was still a round trip away
    assert start_x - speed * (switch * TICK) > effector[0] + half
    assert feedback.display.shown(2.999).pod_known
