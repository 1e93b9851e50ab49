"""The direct scenario: stable without delay, measurably unstable with it."""

import numpy as np
import pytest

from lagless.config import apply_overrides
from lagless.scenarios import get_scenario


def run(*settings: str, seed: int = 0):
    scenario = get_scenario("direct")
    return scenario.run(apply_overrides(scenario.default_config(), list(settings)), seed=seed)


def test_no_delay_is_stable_and_presses_as_asked(default_run):
    result = default_run("direct", 0)  # its defaults: no delay
    assert result.config["delay"] == 0.0
    m = result.metrics
    assert m["stable"] is True
    assert m["energy_generated_J"] < 0.01
    # the operator pressed with about the target force while in contact
    assert m["mean_contact_force_N"] == pytest.approx(2.0, rel=0.3)
    assert m["contact_time_s"] > 2.0
    # the robot followed the operator to within a few millimetres
    assert m["position_error_rms_m"] < 0.005
    assert m["packet_rate_forward_hz"] == pytest.approx(1000.0)
    assert m["packet_rate_backward_hz"] == pytest.approx(1000.0)
    assert m["bitrate_forward_bps"] == pytest.approx(1000 * 8 * 97)


@pytest.mark.parametrize("delay", [0.2, 0.5])
def test_delay_generates_energy_and_oscillates(delay, default_run):
    result = run(f"delay={delay}")
    m = result.metrics
    assert m["stable"] is False
    assert m["energy_generated_J"] > 1.0
    assert m["mean_latency_forward_s"] == pytest.approx(delay / 2)
    # the oscillation: the operator's hand is pushed back and forth far more than at 0 s
    x = result.series["operator_position"][:, 0]
    calm = default_run("direct", 0).series["operator_position"][:, 0]  # no delay
    assert np.std(np.diff(x)) > 3 * np.std(np.diff(calm))


def test_forces_stay_bounded_and_finite_even_when_unstable():
    result = run("delay=1.0", "loss=0.2", "jitter=0.01")
    display = np.linalg.norm(result.series["display_force"], axis=1)
    assert np.isfinite(result.series["display_force"]).all()
    assert display.max() <= 12.0 + 1e-9  # the omega6 preset's peak force
    assert result.metrics["loss_rate_forward"] == pytest.approx(0.2, abs=0.03)


def test_energy_is_the_integral_of_hand_power():
    result = run("delay=0.5", "duration=3")
    s = result.series
    power = np.einsum("ij,ij->i", s["hand_force"], s["operator_velocity"])
    np.testing.assert_allclose(s["operator_energy"], np.cumsum(power) * 1e-3)
