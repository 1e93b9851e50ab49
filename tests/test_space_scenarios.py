"""The space paper's scenarios end to end: ``catching`` (Table I's trend at 2 s, the on-line
prediction equal to its replay) and ``contact`` (the switch to the local model without a jump,
bounded forces, the pod pushed)."""

from __future__ import annotations

import numpy as np
import pytest

from lagless.config import apply_overrides
from lagless.link import SimulatedLink
from lagless.scenarios import get_scenario
from lagless.systems.space.cad import FACE_POINTS, robot_home
from lagless.systems.space.catching import SpaceCatching, draw_launch
from lagless.systems.space.halves import PodLocalHalf, PodRemoteHalf
from lagless.systems.space.interceptor import InterceptingOperator
from lagless.systems.space.pusher import ScriptedHand
from lagless.systems.space.report import prediction_errors
from lagless.systems.space.setup import Launch, make_estimator, pod_params
from lagless.systems.space.trial import replay_predictions, run_trial


def _catching(*overrides: str, seed: int = 1):
    scenario = SpaceCatching()
    config = apply_overrides(scenario.default_config(), list(overrides))
    return scenario.run(config, seed=seed)


@pytest.mark.parametrize("mode", ["full", "none"])
def test_catching_at_two_seconds_needs_the_full_prediction(mode: str) -> None:
    """Table I at 2 s round trip: with the propagated pod shown the operator catches, with the
    delayed view it does not (the paper: 5 of 5 against 0 of 5)."""
    metrics = _catching("delay=2", f"mode={mode}", "trials=3").metrics
    if mode == "full":
        assert metrics["catches"] >= 2, metrics["trial_outcomes"]
    else:
        assert metrics["catches"] <= 1, metrics["trial_outcomes"]
    assert metrics["stable"] and metrics["max_operator_force_N"] <= 3.3 + 1e-9  # the Omni's peak


def test_the_on_line_prediction_equals_its_replay_and_is_near_the_truth() -> None:
    """The local side's propagated predictions, recorded in the loop, are those of the
    estimator and propagator replayed after the run on the poses it received; converged, they
    are within a few centimetres of the true pod (the paper: 0.9-1.6 cm RMSE at 1 s)."""
    scenario = SpaceCatching()
    config = apply_overrides(scenario.default_config(), ["delay=1", "trials=1"])
    home = robot_home()
    rng = np.random.default_rng(5)
    draw, trial = rng.spawn(2)
    launch = draw_launch(config, home, draw)

    def hand(display, mapping, r):
        return InterceptingOperator(config.arm, display, config.intercept, mapping, rng=r)

    record = run_trial(config.setup(), launch, hand, launch.time + 3.0, trial)
    pod = pod_params(config.world)
    estimator = make_estimator("butterworth", config.setup())
    trace = replay_predictions(record.arrivals, estimator, pod, 1.0, float(record.time[-1]) + 1e-3)
    index = np.round(record.time / 0.002).astype(int)
    recorded = record.series["pod_predicted"]
    known = np.isfinite(recorded[:, 0])
    assert known.sum() > 1000
    np.testing.assert_allclose(trace.position[index][known], recorded[known], rtol=0, atol=1e-12)
    times = record.series["prediction_time"]
    np.testing.assert_allclose(trace.target_time[index][known], times[known], rtol=0, atol=1e-12)
    errors = prediction_errors(record, recorded, record.series["prediction_time"], 1.0, 0.64, -np.inf)
    assert len(errors) > 200
    assert np.sqrt(np.mean(errors**2, axis=0)).max() < 0.04


@pytest.fixture(scope="module")
def pushed():
    scenario = get_scenario("contact")
    config = apply_overrides(scenario.default_config(), ["trials=1", "estimator=ukf"])
    return config, scenario.run(config, seed=0)


def test_contact_switches_to_the_local_model_without_a_jump(pushed) -> None:
    _, result = pushed
    s = result.series
    local = s["local_active"] > 0.5
    assert local.any() and result.metrics["switches_to_local"] >= 1
    k = int(np.argmax(local))  # the first sample on the local model
    step = np.linalg.norm(s["pod_shown"][k] - s["pod_shown"][k - 1])
    assert step < 1e-3  # the local model starts from the propagated state (Fig. 3)
    # it ends one round trip after the local model's contact does (Fig. 3): back to propagated
    assert not local[-1]


def test_contact_pushes_the_pod_with_bounded_finite_forces(pushed) -> None:
    config, result = pushed
    s = result.series
    assert all(np.isfinite(v[~np.isnan(v)]).all() for v in s.values())
    assert np.linalg.norm(s["local_contact_force"], axis=1).max() <= config.world.force_limit + 1e-9
    moved = s["pod_true"][-1, 1] - s["pod_true"][0, 1]
    assert moved > 0.1  # pushed in +y, and gliding on
    error = result.metrics["local_model_error_m"]
    assert error is not None and max(error.values()) < 0.05
    assert result.metrics["stable"]


def test_a_cad_mismatch_reaches_the_operator_side_and_not_the_test_bed() -> None:
    """The local half builds its pod model and local contact model from the declared test-bed
    (the CAD, with the mismatch asked for); the remote half's world stays the true one."""
    config = apply_overrides(
        get_scenario("contact").default_config(), ["cad.pod_mass=2", "cad.stiffness=0.5"]
    )
    setup = config.setup()
    link = SimulatedLink.symmetric(setup.delay, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    launch = Launch((0.0, 0.4, 0.0), (0.0, 0.0, 0.0), 0.5)
    remote = PodRemoteHalf(setup, launch, link.remote, rng, rng)
    local = PodLocalHalf(setup, link.local, lambda display, mapping, r: ScriptedHand(config.arm, []), rng)
    world = config.world
    assert local.feedback.pod.mass == 2.0 * world.pod_mass
    assert local.feedback.local.law.stiffness * FACE_POINTS == pytest.approx(0.5 * world.pad_stiffness)
    model = remote.world.model
    assert float(model.body("pod").mass[0]) == pytest.approx(world.pod_mass)
