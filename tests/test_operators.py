import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lagless.errors import ConfigError
from lagless.operators import (
    DEVICE_PRESETS,
    DeviceParams,
    HapticDevice,
    OperatorParams,
    Phase,
    SimulatedOperator,
    WallTask,
    device_preset,
    minimum_jerk,
)

DT = 0.001


def test_minimum_jerk_profile():
    assert minimum_jerk(0.0) == (0.0, 0.0)
    assert minimum_jerk(1.0) == (1.0, 0.0)
    assert minimum_jerk(-1.0) == (0.0, 0.0) and minimum_jerk(2.0) == (1.0, 0.0)
    s_half, ds_half = minimum_jerk(0.5)
    assert s_half == pytest.approx(0.5) and ds_half == pytest.approx(1.875)  # peak speed 15/8
    taus = np.linspace(0.0, 1.0, 1001)
    s = np.array([minimum_jerk(t)[0] for t in taus])
    ds = np.array([minimum_jerk(t)[1] for t in taus])
    assert np.all(np.diff(s) >= 0)
    # the derivative matches a finite difference of the position
    np.testing.assert_allclose(np.gradient(s, taus)[1:-1], ds[1:-1], atol=1e-3)


@given(st.lists(st.floats(-1e6, 1e6), min_size=3, max_size=3), st.sampled_from(sorted(DEVICE_PRESETS)))
def test_device_force_never_exceeds_its_peak(force, preset):
    device = HapticDevice(device_preset(preset))
    out = device.saturate(np.array(force))
    assert np.linalg.norm(out) <= device.params.max_force * (1 + 1e-12)


def test_device_rejects_non_finite_force():
    device = HapticDevice(device_preset("omni"))
    device.step_inplace(DT, np.zeros(3), np.array([np.nan, 1.0, 0.0]))
    assert np.all(device.force == 0.0) and np.all(np.isfinite(device.position))


def test_device_integrates_and_stops_at_its_workspace():
    device = HapticDevice(device_preset("omni"))
    for _ in range(50):
        device.step_inplace(DT, np.array([0.2, 0.0, 0.0]), np.zeros(3))
    # a constant push against viscous damping: v = F/b (1 - exp(-b t / m))
    m, b = device.params.mass, device.params.damping
    assert device.velocity[0] == pytest.approx(0.2 / b * (1 - np.exp(-b * 0.05 / m)), rel=0.02)
    for _ in range(2000):
        device.step_inplace(DT, np.array([0.0, 0.0, -5.0]), np.zeros(3))
    assert device.position[2] == pytest.approx(-0.035)
    assert device.velocity[2] == 0.0
    assert np.all(np.abs(device.position) <= np.array(device.params.workspace))


def test_device_presets_and_errors():
    assert device_preset("omni").max_force == pytest.approx(3.3)
    assert device_preset("omega6").max_force == pytest.approx(12.0)
    with pytest.raises(ConfigError, match="omega6"):
        device_preset("falcon")
    with pytest.raises(ConfigError):
        DeviceParams("bad", -1.0, 0.0, 1.0, (0.1, 0.1, 0.1), 100.0)


def test_operator_parameters_are_validated():
    with pytest.raises(ConfigError):
        OperatorParams(stiffness=-1.0)
    with pytest.raises(ValueError, match="unit"):
        WallTask(normal=(2.0, 0.0, 0.0))


def _press_on_local_wall(reaction_time: float) -> tuple[SimulatedOperator, list[float], list[int]]:
    """The operator against an ideal spring wall at x = 0.05 m, rendered without delay."""
    operator = SimulatedOperator(OperatorParams(reaction_time=reaction_time), WallTask(), DT)
    device = HapticDevice(device_preset("omega6"))
    forces, phases = [], []
    for k in range(9000):
        wall = -3000.0 * max(0.0, device.position[0] - 0.05) - 5.0 * device.velocity[0] * (
            device.position[0] > 0.05
        )
        motor = np.array([wall, 0.0, 0.0])
        hand = operator.hand_force(k * DT, device.position, device.velocity, device.force)
        device.step_inplace(DT, hand, motor, operator.params.hand_mass)
        forces.append(-device.force[0])
        phases.append(operator.phase)
    return operator, forces, phases


def test_operator_runs_the_whole_task_and_presses_with_the_target_force():
    operator, forces, phases = _press_on_local_wall(0.15)
    assert operator.phase == Phase.DONE
    seen = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert seen == [Phase.WAIT, Phase.APPROACH, Phase.PRESS, Phase.SLIDE, Phase.RETRACT, Phase.DONE]
    pressing = [f for f, p in zip(forces, phases, strict=True) if p == Phase.SLIDE]
    assert np.mean(pressing[-500:]) == pytest.approx(WallTask().press_force, rel=0.2)
    assert abs(forces[-1]) < 1e-9  # retracted off the wall


def test_operator_notices_contact_only_after_its_reaction_time():
    _, forces, phases = _press_on_local_wall(0.3)
    first_force = next(i for i, f in enumerate(forces) if f > OperatorParams().contact_threshold)
    first_press = phases.index(Phase.PRESS)
    assert first_press - first_force == pytest.approx(300, abs=2)
