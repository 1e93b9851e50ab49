import numpy as np
import pytest

from lagless.messages import ModelUpdate, Packet, TaskCommand, decode, encode
from lagless.operators import HapticDevice, device_preset
from lagless.systems.planar.plane_model import PlaneFeedback, parse_plane_update, plane_update


def packet(message):
    return decode(encode(message, 0, 0.0))


def test_plane_update_round_trip():
    update = plane_update(3, np.array([0.1, 0.2, 0.0]), np.array([0.0, 2.0, 0.0]))
    point, normal = parse_plane_update(packet(update).message)
    np.testing.assert_allclose(point, (0.1, 0.2, 0.0))
    np.testing.assert_allclose(normal, (0.0, 1.0, 0.0))
    assert parse_plane_update(plane_update(4, None, None)) is None
    assert parse_plane_update(ModelUpdate("plane", 1, (0.0,) * 6)) is None
    assert parse_plane_update(ModelUpdate("points", 1, (0.0,) * 6)) is None


def test_feedback_renders_the_newest_model_and_estimates_the_task():
    feedback = PlaneFeedback(1000.0)
    device = HapticDevice(device_preset("omega6"))
    device.position = np.array([0.0, 0.05, 0.0])
    # no model yet: free space, the task follows the device
    assert np.all(feedback.force(0.0, device.position, device.velocity) == 0)
    command = feedback.command(device)
    assert isinstance(command, TaskCommand) and not command.in_contact
    feedback.on_packet(packet(plane_update(2, np.array([0.0, 0.04, 0.0]), np.array([0.0, 1.0, 0.0]))))
    force = feedback.force(0.0, device.position, device.velocity)
    np.testing.assert_allclose(force, (0.0, -10.0, 0.0))
    device.step_inplace(1e-3, np.zeros(3), force)
    command = feedback.command(device)
    assert command.in_contact
    np.testing.assert_allclose(command.position, (0.0, 0.04, 0.0))
    np.testing.assert_allclose(command.force, (0.0, 10.0, 0.0))
    # an older revision arriving late is ignored; a withdrawal clears the model
    inside = np.array([0.0, 0.05, 0.0])
    feedback.on_packet(packet(plane_update(1, np.zeros(3), np.array([1.0, 0.0, 0.0]))))
    np.testing.assert_allclose(feedback.force(0.0, inside, np.zeros(3)), (0.0, -10.0, 0.0))
    feedback.on_packet(packet(plane_update(5, None, None)))
    assert np.all(feedback.force(0.0, inside, np.zeros(3)) == 0)


def test_other_messages_are_ignored():
    feedback = PlaneFeedback(1000.0)
    feedback.on_packet(Packet(0, 0.0, TaskCommand((0.0,) * 3, (0.0,) * 3), 0))
    assert not feedback.proxy.has_model


def test_smoothing_follows_a_new_model_at_the_set_time_constant():
    feedback = PlaneFeedback(1000.0, smoothing_time=0.05)
    normal = np.array([1.0, 0.0, 0.0])
    feedback.on_packet(packet(plane_update(1, np.zeros(3), normal)))
    inside = np.array([0.02, 0.0, 0.0])
    np.testing.assert_allclose(feedback.force(0.0, inside, np.zeros(3)), (-20.0, 0.0, 0.0))  # first: at once
    feedback.on_packet(packet(plane_update(2, np.array([0.01, 0.0, 0.0]), normal)))
    for k in range(1, 51):
        force = feedback.force(k * 1e-3, inside, np.zeros(3))
    # after one time constant the plane has moved 1 - 1/e of the way: depth 20 mm -> ~13.7 mm
    assert force[0] == pytest.approx(-1000.0 * (0.02 - 0.01 * (1 - np.exp(-1.0))), rel=1e-3)
