"""The xu_exploration scenario against the point-cloud MMT paper (Figs. 12-14, Tables II-IV)."""

import math

import numpy as np
import pytest

from lagless.clock import TICK
from lagless.config import apply_overrides
from lagless.scenarios import get_scenario
from lagless.systems.pointcloud.report import stable_model_mask


@pytest.fixture(scope="module")
def run(default_run):
    return default_run("xu_exploration", 0)


def test_the_exploration_stays_stable_and_bounded(run):
    m = run.metrics
    assert m["stable"] is True
    assert m["max_operator_force_N"] <= 12.0 + 1e-9  # the Omega.6's peak force
    masked = {"forces_agree", "stable_model"}  # NaN off the compared contact samples, by design
    assert all(np.isfinite(v).all() for name, v in run.series.items() if name not in masked)
    assert m["rejected_updates"] == 0 and m["frame_errors"] == 0


def test_the_two_objects_are_told_apart(run):
    k, mu = run.metrics["stiffness_estimates"], run.metrics["friction_estimates"]
    assert k["book_samples"] > 500 and k["plank_samples"] > 500
    # the plank on its foam is softer and rougher than the book on its hard base (Table II)
    assert k["plank_mean"] < k["book_mean"]
    assert mu["book_mean"] < mu["plank_mean"]


def test_the_difference_between_the_objects_is_significant_as_in_the_paper(run):
    """Sec. V-B: t-test and rank-sum p < 0.01 for k and for µ, book against plank; here
    also on samples 0.1 s apart (the ticks' estimates are correlated)."""
    for kind in ("stiffness_difference_tests", "friction_difference_tests"):
        tests = run.metrics[kind]
        for name in ("t_test_p", "rank_sum_p", "t_test_p_thinned", "rank_sum_p_thinned"):
            assert 0.0 <= tests[name] < 0.01, (kind, name)


def test_the_difference_tests_find_no_difference_where_there_is_none():
    from lagless.systems.pointcloud.report import THINNED, difference_tests

    rng = np.random.default_rng(4)
    same = difference_tests({"book": rng.normal(1000.0, 50.0, 4000), "plank": rng.normal(1000.0, 50.0, 4000)})
    assert same["t_test_p"] > 0.01 and same["rank_sum_p"] > 0.01
    apart = difference_tests({"book": rng.normal(1400.0, 50.0, 400), "plank": rng.normal(870.0, 50.0, 400)})
    assert apart["t_test_p"] < 1e-6 and apart["rank_sum_p"] < 1e-6
    short = difference_tests({"book": rng.normal(size=THINNED), "plank": rng.normal(size=5 * THINNED)})
    assert "t_test_p" in short and "t_test_p_thinned" not in short  # one book sample 0.1 s apart
    assert difference_tests({"book": np.zeros(1), "plank": np.zeros(9)}) == {}
    assert difference_tests({"book": np.ones(50), "plank": np.ones(50)}) == {}  # neither varies


def test_the_estimates_lie_within_15_percent_of_the_truth(run):
    # Table II's quantities against the simulated world's own k and µ (estimated from the
    # remote side's sensors and its copy of the cloud only)
    for kind in ("stiffness_estimates", "friction_estimates"):
        estimates = run.metrics[kind]
        for obj in ("book", "plank"):
            ratio = estimates[f"{obj}_mean"] / estimates[f"{obj}_true"]
            assert abs(ratio - 1.0) < 0.15, (kind, obj, ratio)


def test_the_two_forces_agree_within_a_jnd_on_most_contact_samples(run):
    # 0.54 measured; what remains is the start at A (rendered with k0 until the first
    # estimate is back), the boundary and the first second on the plank (its k not yet back)
    assert run.metrics["force_error_within_jnd_fraction"] >= 0.5
    # Sec. V-C compared the forces once the model is stable: 0.97 measured on those samples
    # (0.19 of the contact samples)
    assert run.metrics["force_error_within_jnd_fraction_stable_model"] >= 0.9
    assert run.metrics["stable_model_share"] > 0.1
    # the transparency figure's series: agreement and stable model on the compared samples only
    agree, stable = run.series["forces_agree"], run.series["stable_model"]
    compared = ~np.isnan(agree)
    assert (np.isnan(stable) == ~compared).all()
    assert (run.series["slave_contact"].ravel()[compared] > 0.5).all()
    assert np.nanmean(agree) == pytest.approx(run.metrics["force_error_within_jnd_fraction"])
    assert np.nanmean(stable) == pytest.approx(run.metrics["stable_model_share"])
    assert "transparency" in {f.name for f in run.figures}


def test_a_model_is_stable_once_an_estimate_arrived_and_no_update_is_due():
    n = round(10.0 / TICK)
    t = np.arange(n) * TICK
    contact = (t >= 1.0) & (t < 9.0)
    k_true = 1000.0
    rendered_k = np.where(t < 2.0, 500.0, k_true)  # k0 until the first estimate is back at 2 s
    estimated_k = np.full(n, k_true)
    estimated_k[(t >= 5.0) & (t < 5.1)] = 1300.0  # a change beyond the JND: an update is due
    rendered_mu = np.full(n, 0.2)
    valid = (np.ones(n, dtype=bool), np.zeros(n, dtype=bool))  # µ not valid: not compared
    mask = stable_model_mask(
        contact, (rendered_k, rendered_mu), (estimated_k, rendered_mu), valid, (0.1, 0.1), hold=0.5
    )
    # rendered 500 against 1000 before 2 s: no estimate yet, and not agreeing
    assert not mask[t < 2.49].any()
    assert mask[(t >= 2.5) & (t < 5.0)].all()  # 0.5 s of agreement after the estimate came
    assert not mask[(t >= 5.0) & (t < 5.59)].any()  # the update due, then 0.5 s to settle
    assert mask[(t >= 5.6) & (t < 9.0)].all()
    assert not mask[t >= 9.0].any()  # out of contact
    # a new contact starts with no estimate of its own, even if k never changes again
    again = contact | (t >= 9.5)
    mask = stable_model_mask(
        again, (rendered_k, rendered_mu), (estimated_k, rendered_mu), valid, (0.1, 0.1), hold=0.5
    )
    assert not mask[t >= 9.5].any()


def test_properties_go_back_only_when_they_change_by_a_jnd(run):
    m = run.metrics
    assert 0 < m["packet_rate_contact_hz"] <= 103.0  # the paper's 103 packets/s, against 1 kHz
    assert m["property_updates"] > 0
    assert m["geometry_frames"] > 0 and 0 < m["depth_bytes_per_frame"] < 120 * 160 * 2
    assert m["packet_rate_contact_wave_hz"] > m["packet_rate_contact_hz"]  # Table IV


def test_geometry_is_sent_only_in_free_space(run):
    contact = run.series["slave_contact"].ravel() > 0.5
    assert contact.any() and not contact.all()
    assert math.isclose(run.metrics["packet_rate_contact_baseline_hz"], 1000.0)


def test_a_lossy_link_loses_geometry_frames_but_nothing_breaks():
    scenario = get_scenario("xu_exploration")
    config = apply_overrides(scenario.default_config(), ["duration=6", "loss=0.3", "wave_comparison=false"])
    m = scenario.run(config, seed=1).metrics
    assert m["stable"] is True and m["rejected_updates"] == 0


def test_reproduce_writes_the_figures_and_the_paper_table(tmp_path):
    from lagless.systems.pointcloud.reproduce import XU_FIGURES, reproduce_xu

    summary = reproduce_xu(tmp_path, overrides=["duration=2", "wave_comparison=false"])
    text = summary.read_text()
    for row in (
        "Table II",
        "Table III",
        "Table IV",
        "Fig. 14",
        "1410 ± 140",
        "103 /s",
        "245 /s",
        "rank-sum p",
    ):
        assert row in text, row
    for name in XU_FIGURES:
        assert (tmp_path / name).stat().st_size > 1000
