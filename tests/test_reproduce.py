"""``lagless reproduce``: the claim check of the Willaert paper, its outputs, and the CLI contract."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lagless import cli
from lagless.cli import main
from lagless.report.reproduce import PaperReproduction
from lagless.scenarios.papers import PAPERS
from lagless.systems.planar import reproduce
from lagless.systems.planar.claims import FELT_LEAD_KEY, FELT_VISION_KEY, felt_before_contact, willaert_claims
from lagless.systems.planar.reproduce import WILLAERT_FIGURES, reproduce_willaert

SHORT = ["duration=2"]


def estimator_metrics(**changes: Any) -> dict[str, Any]:
    """Metrics of a ``willaert_estimator`` run that bear out every Fig. 3 claim."""
    metrics: dict[str, Any] = {
        "angle_rms_error_deg_force": 15.0,
        "angle_rms_error_deg_vision": 5.0,
        "angle_rms_error_deg_trajectory": 4.0,
        "reliable_share_vision": 0.9,
        "reliable_share_trajectory": 0.6,
        "contact_time_s": 8.0,
    }
    return metrics | changes


def bilateral_metrics(**changes: Any) -> dict[str, Any]:
    """Metrics of a ``willaert_bilateral`` run (with the derived feel measures) that bear out
    every Fig. 4 claim."""
    metrics: dict[str, Any] = {
        "n_source_sequence": "force>history>vision>history>vision>trajectory>vision",
        "stable": True,
        "normal_rms_error_deg": 7.0,
        "source_share": {"force": 0.001, "history": 0.2, "vision": 0.77, "trajectory": 0.03},
        "max_model_penetration_m": 0.006,
        "energy_generated_J": 0.03,
        "mean_latency_forward_s": 0.5,
        "mean_latency_backward_s": 0.5,
        FELT_LEAD_KEY: 0.46,
        FELT_VISION_KEY: 1.0,
    }
    return metrics | changes


def holds(estimator: dict[str, Any], bilateral: dict[str, Any]) -> list[bool | None]:
    return [c.holds for c in willaert_claims(estimator, bilateral)]


def invoke(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1


def assert_one_error_line(err: str) -> None:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("lagless: error: "), err
    assert "Traceback" not in err


# --- the claims, from hand-made metrics -----------------------------------------------------------


def test_every_claim_holds_on_metrics_that_bear_it_out() -> None:
    claims = willaert_claims(estimator_metrics(), bilateral_metrics())
    assert [c.figure for c in claims] == ["Fig. 3"] * 3 + ["Fig. 4"] * 3
    assert [c.holds for c in claims] == [True] * 6
    assert all(c.claim and c.measured for c in claims)
    assert "15°" in claims[0].measured and "0.46 s" in claims[5].measured


@pytest.mark.parametrize(
    ("index", "estimator", "bilateral"),
    [
        # 1: the force normal is not the worst source
        (0, {"angle_rms_error_deg_force": 4.5}, {}),
        # 2: the camera (or the trajectory) is off the truth by 10° or more
        (1, {"angle_rms_error_deg_vision": 12.0}, {}),
        (1, {"angle_rms_error_deg_trajectory": 10.0}, {}),
        # 3: the camera is reliable throughout (or never)
        (2, {"reliable_share_vision": 1.0}, {}),
        (2, {"reliable_share_vision": 0.0}, {}),
        # 4: the sources come in another order, or trajectory never supplies n
        (3, {}, {"n_source_sequence": "force>trajectory>vision"}),
        (3, {}, {"n_source_sequence": "force>history>vision"}),
        (3, {}, {"n_source_sequence": ""}),
        # 5: unstable, or the curvature not rendered (at whatever delay: the paper states none)
        (4, {}, {"stable": False}),
        (4, {}, {"normal_rms_error_deg": 14.0}),
        # 6: felt only after the slave touched, or felt a plane the camera did not place
        (5, {}, {FELT_LEAD_KEY: 0.0, FELT_VISION_KEY: 0.0}),
        (5, {}, {FELT_VISION_KEY: 0.2}),
    ],
)
def test_each_claim_fails_on_metrics_that_contradict_it(
    index: int, estimator: dict[str, Any], bilateral: dict[str, Any]
) -> None:
    expected: list[bool | None] = [True] * 6
    expected[index] = False
    assert holds(estimator_metrics(**estimator), bilateral_metrics(**bilateral)) == expected


def test_a_claim_without_its_measurement_is_not_measured() -> None:
    bilateral = bilateral_metrics()
    del bilateral[FELT_LEAD_KEY], bilateral[FELT_VISION_KEY]
    claims = willaert_claims(estimator_metrics(), bilateral)
    assert claims[5].holds is None and claims[5].measured == "not measured"
    # a source never reliable: its error is undefined, so the comparisons are not made
    assert holds(estimator_metrics(angle_rms_error_deg_vision=None), bilateral_metrics())[:2] == [None, None]
    assert holds(estimator_metrics(contact_time_s=0.0), bilateral_metrics())[2] is None
    assert holds(estimator_metrics(), bilateral_metrics(stable=None))[4] is None
    # the slave never touched: neither the order of the sources nor the lead can be judged
    untouched = willaert_claims(
        estimator_metrics(), bilateral_metrics(contact_time_s=0.0, n_source_sequence="")
    )
    assert [c.holds for c in untouched][3:] == [None, True, None]
    assert untouched[3].measured == untouched[5].measured == "the slave never touched the surface"


def test_felt_before_contact_measures_the_lead_and_who_placed_the_plane() -> None:
    time = np.arange(1000) * 1e-3
    display = np.zeros((1000, 3))
    display[300:700, 0] = 3.0  # the operator feels the model from 0.3 s ...
    contact = np.zeros(1000)
    contact[500:] = 1.0  # ... the slave touches at 0.5 s
    p_source = np.full(1000, 3.0)  # the camera places the plane
    series = {"display_force": display, "estimator_contact": contact, "p_source": p_source}
    lead, share = felt_before_contact(time, series, backward_delay_s=0.1)
    assert lead == pytest.approx(0.2)
    assert share == 1.0
    p_source[:] = 5.0  # the slave's position places it instead
    lead, share = felt_before_contact(time, series, backward_delay_s=0.1)
    assert lead == pytest.approx(0.2)
    assert share == 0.0
    display[:500] = 0.0  # felt only once the slave touched
    assert felt_before_contact(time, series, backward_delay_s=0.1) == (0.0, 0.0)


# --- the command line -----------------------------------------------------------------------------


@pytest.fixture
def no_run(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if the reproduction runs at all (bad input must be refused first)."""

    def refuse(*args: object, **kwargs: object) -> Path:
        raise AssertionError("the reproduction ran despite bad input")

    monkeypatch.setitem(PAPERS, "willaert", PaperReproduction(refuse, WILLAERT_FIGURES))


@pytest.mark.usefixtures("no_run")
def test_an_unknown_paper_is_refused_with_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(["reproduce", "nosuchpaper"]) == 2
    captured = capsys.readouterr()
    assert_one_error_line(captured.err)
    assert "willaert" in captured.err and captured.out == ""


@pytest.mark.usefixtures("no_run")
def test_an_unwritable_out_is_refused_with_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert invoke(["reproduce", "willaert", "--out", str(blocker / "sub")]) == 2
    assert_one_error_line(capsys.readouterr().err)


def test_the_parser_offers_every_known_paper() -> None:
    assert set(cli._PAPERS) == set(PAPERS)


# --- end to end, with the runs shortened ----------------------------------------------------------


def test_reproduce_willaert_writes_runs_figures_and_summary(tmp_path: Path) -> None:
    summary = reproduce_willaert(tmp_path / "out", seed=3, overrides=SHORT)
    out = tmp_path / "out"
    assert summary == out / "summary.md"
    for name in WILLAERT_FIGURES:
        assert (out / name).read_bytes().startswith(b"\x89PNG")
    for run, figures in (
        ("willaert_estimator", ("trajectory", "normal")),
        ("willaert_bilateral", ("trajectory", "normal", "sources", "force_orientation")),
    ):
        for name in ("metrics.json", "run.mcap", *(f"{f}.png" for f in figures)):
            assert (out / run / name).stat().st_size > 0, (run, name)
    text = summary.read_text()
    assert "Seed 3" in text and "`duration=2`" in text
    assert "| # | Figure | The paper's claim (paraphrased) | Measured | Result |" in text
    rows = [line for line in text.splitlines() if line.startswith(("| 1 |", "| 2 |", "| 3 |"))]
    rows += [line for line in text.splitlines() if line.startswith(("| 4 |", "| 5 |", "| 6 |"))]
    assert len(rows) == 6
    assert all(line.rstrip().endswith(("| pass |", "| **FAIL** |", "| not measured |")) for line in rows)
    assert all(name in text for name in WILLAERT_FIGURES)
    assert str(tmp_path) not in text  # paths in the report are relative to its folder


def test_the_cli_prints_where_the_summary_and_figures_are(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    short = functools.partial(reproduce.reproduce_willaert, overrides=["duration=0.5"])
    monkeypatch.setitem(PAPERS, "willaert", PaperReproduction(short, WILLAERT_FIGURES))
    assert invoke(["reproduce", "willaert", "--out", str(tmp_path), "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert f"summary: {tmp_path / 'summary.md'}" in out
    assert all(str(tmp_path / name) in out for name in WILLAERT_FIGURES)
    assert "Seed 1" in (tmp_path / "summary.md").read_text()
