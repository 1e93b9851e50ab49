import numpy as np
import pytest

from lagless.operators import HapticDevice, OperatorParams, device_preset
from lagless.operators.contour import ContourOperator, Waypoint

DT = 1e-3
CENTRE = np.array([0.0, 0.1, 0.0])
RADIUS = 0.05


def circle_force(x: np.ndarray) -> np.ndarray:
    """A stiff cylinder of RADIUS around CENTRE, rendered without delay."""
    r = x - CENTRE
    r[2] = 0.0
    d = float(np.linalg.norm(r))
    depth = RADIUS - d
    return 3000.0 * depth * r / d if depth > 0 else np.zeros(3)


def run(plan):
    operator = ContourOperator(OperatorParams(), plan, DT)
    device = HapticDevice(device_preset("omega6"))
    felt, positions, segments = [], [], []
    for k in range(int(sum(w.duration for w in plan) / DT) + 500):
        hand = operator.hand_force(k * DT, device.position, device.velocity, device.force)
        device.step_inplace(DT, hand, circle_force(device.position), operator.params.hand_mass)
        felt.append(np.linalg.norm(device.force))
        positions.append(device.position.copy())
        segments.append(operator.segment)
    return np.array(felt), np.array(positions), np.array(segments)


def test_presses_with_the_target_force_and_follows_the_contour():
    inside = 0.01  # the plan aims 1 cm inside the surface; regulation holds the force
    angle = np.deg2rad(40)
    plan = (
        Waypoint((0.0, 0.1 - RADIUS + inside, 0.0), 1.5),
        Waypoint((0.0, 0.1 - RADIUS + inside, 0.0), 1.5, press=True, press_force=2.0),
        Waypoint(
            tuple(CENTRE + (RADIUS - inside) * np.array([np.sin(angle), -np.cos(angle), 0.0])),
            3.0,
            press=True,
        ),
        Waypoint((0.0, 0.0, 0.0), 1.0),
    )
    felt, positions, segments = run(plan)
    held = felt[(segments == 1)][-500:]
    assert np.mean(held) == pytest.approx(2.0, rel=0.25)
    # while sliding, the handle stays on the surface (within a few mm of the circle)
    sliding = positions[segments == 2][500:]
    distance = np.linalg.norm((sliding - CENTRE)[:, :2], axis=1)
    assert np.all(np.abs(distance - RADIUS) < 0.004)
    assert felt[-1] == 0.0  # lifted off at the end


def test_waypoints_are_validated():
    with pytest.raises(ValueError):
        Waypoint((0.0, 0.0, 0.0), 0.0)
    with pytest.raises(ValueError):
        ContourOperator(OperatorParams(), (), DT)
