"""The willaert scenarios against the paper's qualitative results (Figs. 3 and 4)."""

import pytest

from lagless.config import apply_overrides
from lagless.scenarios import get_scenario
from lagless.systems.planar.report import SOURCE_CODES


@pytest.fixture(scope="module")
def estimator_run(default_run):
    return default_run("willaert_estimator", 0)


@pytest.fixture(scope="module")
def bilateral_run(default_run):
    return default_run("willaert_bilateral", 0)


def test_estimator_sources_behave_as_in_fig_3(estimator_run):
    m = estimator_run.metrics
    # friction biases the force normal (the paper's hysteresis); camera and trajectory agree
    # with the truth far better
    assert m["angle_rms_error_deg_force"] > 10.0
    assert m["angle_rms_error_deg_vision"] < m["angle_rms_error_deg_force"]
    assert m["angle_rms_error_deg_trajectory"] < 10.0
    # the camera loses the surface where it turns parallel to the camera axis
    assert 0.5 < m["reliable_share_vision"] < 1.0
    assert m["reliable_share_trajectory"] > 0.2
    assert "vision" in m["n_source_sequence"] and "trajectory" in m["n_source_sequence"]


def test_bilateral_at_1s_delay_is_stable_and_renders_the_curvature(bilateral_run):
    m = bilateral_run.metrics
    assert m["mean_latency_forward_s"] == pytest.approx(0.5)
    assert m["stable"] is True
    assert m["normal_rms_error_deg"] < 10.0
    # first contact on the badly seen side: the force initialises n, the history holds it;
    # at the centre the camera takes over, and while sliding the trajectory (Fig. 4)
    sequence = m["n_source_sequence"]
    assert sequence.startswith("force>history>vision")
    assert "trajectory" in sequence.split(">", 3)[-1]
    assert m["max_model_penetration_m"] < 0.01


def test_the_figures_are_declared(bilateral_run, estimator_run, tmp_path):
    paths = bilateral_run.save(tmp_path / "bilateral")
    assert {"trajectory", "normal", "sources", "force_orientation"} <= set(paths)
    assert all(p.stat().st_size > 0 for p in paths.values())
    assert {"trajectory", "normal"} <= set(estimator_run.save(tmp_path / "estimator"))


def test_the_camera_in_process_or_in_its_worker_places_the_plane_one_frame_apart():
    scenario = get_scenario("willaert_bilateral")
    first_vision = {}
    for latency in (0, 1):
        config = apply_overrides(scenario.default_config(), ["duration=1", f"camera.latency={latency}"])
        run = scenario.run(config, seed=0)
        times = run.time[run.series["n_source"].ravel() == SOURCE_CODES["vision"]]
        assert times.size > 0
        first_vision[latency] = float(times[0])
    # the worker's first frame arrives with the second exposure, 67 ms after the first
    assert first_vision[1] - first_vision[0] == pytest.approx(0.067, abs=0.005)
