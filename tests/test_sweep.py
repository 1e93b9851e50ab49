"""``lagless sweep`` and ``lagless report``: a sweep on Dask gives the runs of a plain loop, bit
for bit; a dead worker loses no finished run; a resumed sweep runs only what is left; a failed
run is an error row; a trial runs alone as among the others; the report's intervals."""

from __future__ import annotations

import json
import math
import os
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from distributed import Client, LocalCluster
from hypothesis import given
from hypothesis import strategies as st

from lagless.cli import main
from lagless.config import apply_overrides
from lagless.results import jsonable
from lagless.scenarios import NONDETERMINISTIC_METRICS, get_scenario
from lagless.sweep import SweepSpec, parse_grid, parse_seeds, run_sweep
from lagless.sweep.engine import connect
from lagless.sweep.grid import flatten
from lagless.sweep.labels import metric_words
from lagless.sweep.report import make_report, stable_region
from lagless.sweep.stats import mean_interval, wilson_interval
from lagless.sweep.table import cell_rows, read_parts, read_table, write_table
from lagless.systems.direct.scenario import DirectScenario

SHORT = ("duration=0.4",)
GRID = {"delay": ("0", "0.2"), "coupling": ("direct", "tdpa1")}
TIMING = NONDETERMINISTIC_METRICS | {f"metric.{name}" for name in NONDETERMINISTIC_METRICS}


def _spec(seeds: str = "0-1", grid: dict[str, tuple[str, ...]] = GRID) -> SweepSpec:
    return SweepSpec.of_grid("direct", grid, SHORT, parse_seeds(seeds))


@pytest.fixture(scope="module")
def cluster() -> Iterator[LocalCluster]:
    """Two worker processes, one thread each, shared by the tests that need a cluster."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        yield c


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory, cluster: LocalCluster) -> Path:
    """The grid at seeds 0-1, swept on the cluster."""
    out = tmp_path_factory.mktemp("sweep")
    done = run_sweep(_spec(), out, scheduler=cluster.scheduler_address, progress=False)
    assert (done.tasks, done.ran, done.errors) == (8, 8, 0)
    return out


def test_a_sweep_on_dask_gives_the_runs_of_a_plain_loop_bit_for_bit(swept: Path) -> None:
    rows = read_table(swept / "results.parquet")
    scenario = get_scenario("direct")
    spec = _spec()
    assert [(r["cell"], r["seed"]) for r in rows] == [(c, s) for c in range(4) for s in (0, 1)]
    for row in rows:
        config = apply_overrides(scenario.default_config(), spec.cell_overrides(row["cell"]))
        metrics = flatten(jsonable(scenario.run(config, seed=row["seed"]).metrics))
        assert row["coupling"] == config.coupling and row["delay"] == config.delay
        for name, value in metrics.items():
            if name not in NONDETERMINISTIC_METRICS:
                assert row[name] == value or (math.isnan(value) and math.isnan(row[name])), name
        assert row["error"] == "" and row["wall_time_s"] > 0
    assert (swept / "results.csv").read_text().count("\n") == 9
    assert json.loads((swept / "sweep.json").read_text())["grid"] == {k: list(v) for k, v in GRID.items()}


def test_without_a_scheduler_the_sweep_starts_worker_processes_of_its_own() -> None:
    with connect(None, 1) as client:
        (pid,) = client.run(os.getpid).values()
    assert pid != os.getpid()


def test_a_resumed_sweep_runs_only_the_tasks_not_done(swept: Path, cluster: LocalCluster) -> None:
    again: list[dict[str, Any]] = []
    done = run_sweep(_spec(), swept, scheduler=cluster.scheduler_address, progress=False, on_row=again.append)
    assert (done.tasks, done.ran) == (8, 0) and again == []
    parts = read_parts(swept)
    gone = sorted(parts)[0]
    (swept / "parts" / f"{gone}.json").unlink()
    done = run_sweep(
        _spec("0-2"), swept, scheduler=cluster.scheduler_address, progress=False, on_row=again.append
    )
    assert (done.tasks, done.ran, done.errors) == (12, 5, 0)  # the lost part and the 4 cells at seed 2
    assert gone in {r["digest"] for r in again} and sorted(r["seed"] for r in again).count(2) == 4


def test_killing_a_worker_loses_no_finished_run_and_the_sweep_completes(
    tmp_path: Path, cluster: LocalCluster
) -> None:
    with Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
    before_kill: dict[str, str] = {}

    def kill_after_two(row: dict[str, Any]) -> None:
        if len(before_kill) < 2:
            before_kill[row["digest"]] = (tmp_path / "parts" / f"{row['digest']}.json").read_text()
            if len(before_kill) == 2:
                os.kill(pids[0], signal.SIGKILL)  # its running task goes to the other worker

    spec = SweepSpec.of_grid("direct", {"delay": ("0", "0.1", "0.2")}, ("duration=0.5",), parse_seeds("0-3"))
    done = run_sweep(
        spec, tmp_path, scheduler=cluster.scheduler_address, progress=False, on_row=kill_after_two
    )
    assert (done.tasks, done.ran, done.errors) == (12, 12, 0)
    with pytest.raises(ProcessLookupError):
        os.kill(pids[0], 0)
    parts = {digest: (tmp_path / "parts" / f"{digest}.json").read_text() for digest in before_kill}
    assert parts == before_kill
    assert len(read_table(tmp_path / "results.parquet")) == 12


def test_a_failing_run_is_an_error_row_and_runs_again_on_resume(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real_run = DirectScenario.run

    def fail_at_seed_1(self: DirectScenario, config: Any, *, seed: int = 0, **kwargs: Any) -> Any:
        if seed == 1:
            raise RuntimeError("the wall fell\nover")
        return real_run(self, config, seed=seed, **kwargs)

    spec = SweepSpec.of_grid("direct", {"delay": ("0.1",)}, SHORT, (0, 1))
    # an in-process cluster: its worker threads see the patched scenario
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as local:
        monkeypatch.setattr(DirectScenario, "run", fail_at_seed_1)
        done = run_sweep(spec, tmp_path, scheduler=local.scheduler_address, progress=False)
        ok, failed = read_table(tmp_path / "results.parquet")
        assert (done.ran, done.errors) == (2, 1)
        assert failed["error"] == "RuntimeError: the wall fell over" and failed["stable"] is None
        assert ok["error"] == "" and ok["stable"] is not None and failed["delay"] == 0.1
        monkeypatch.setattr(DirectScenario, "run", real_run)
        done = run_sweep(spec, tmp_path, scheduler=local.scheduler_address, progress=False)
    assert (done.ran, done.errors) == (1, 0)


def test_one_catching_trial_alone_is_the_same_trial_among_others() -> None:
    scenario = get_scenario("catching")
    short = ["delay=0", "travel=0.3", "launch_time=0.1", "duration=1.2", "max_attempts=2", "after_catch=0.05"]

    def run(*extra: str) -> dict[str, Any]:
        config = apply_overrides(scenario.default_config(), [*short, *extra])
        return scenario.run(config, seed=3).metrics

    whole = run("trials=3")
    alone = [run("trials=1", f"first_trial={k}") for k in range(3)]
    assert ",".join(str(m["trial_outcomes"]) for m in alone) == whole["trial_outcomes"]
    for name in ("catches", "misses", "hits", "attempts"):
        assert sum(int(m[name]) for m in alone) == whole[name]  # type: ignore[call-overload]
    assert max(float(m["energy_generated_J"]) for m in alone) == whole["energy_generated_J"]  # type: ignore[arg-type]
    assert run("trials=2", "first_trial=1")["trial_outcomes"] == ",".join(
        str(m["trial_outcomes"]) for m in alone[1:]
    )


def test_a_cell_of_trials_is_one_task_per_trial_and_its_rows_combine() -> None:
    spec = SweepSpec.of_grid("catching", {"mode": ("none", "full")}, ("trials=3", "first_trial=2"), (0, 1))
    tasks = spec.tasks()
    assert len(tasks) == 12 and len({t.digest for t in tasks}) == 12
    assert [t.trial for t in tasks[:3]] == [2, 3, 4]
    assert tasks[1].overrides[-2:] == ("trials=1", "first_trial=3")
    rows = [
        {
            "scenario": "catching",
            "cell": 0,
            "seed": 0,
            "trial": k,
            "catches": c,
            "misses": 1 - c,
            "hits": h,
            "stable": s,
            "energy_generated_J": e,
            "trial_outcomes": o,
            "error": err,
            "wall_time_s": 1.0,
        }
        for k, c, h, s, e, o, err in [
            (2, 1, 0, True, 1.0, "catch", ""),
            (3, 0, 2, False, 3.0, "miss", ""),
            (4, 1, 0, True, 9.0, "catch", "E: x"),
        ]
    ]
    metrics = ["catches", "misses", "hits", "stable", "energy_generated_J", "trial_outcomes"]
    (cell,) = cell_rows(rows, {0: {"trials": 3}}, metrics)
    assert cell["trials_done"] == 2 and (cell["catches"], cell["misses"], cell["hits"]) == (1, 1, 2)
    assert (
        cell["stable"] is False
        and cell["energy_generated_J"] == 2.0
        and cell["trial_outcomes"] == "catch,miss"
    )
    assert cell["error"] == "trial 4: E: x" and cell["wall_time_s"] == 3.0


def test_the_report_draws_every_metric_and_the_stable_region(swept: Path) -> None:
    report = make_report(swept)
    names = {p.name for p in report.figures}
    assert {"metric-energy_generated_J.png", "packet_rates.png", "stability.png"} <= names
    assert "metric-real_time_factor.png" not in names and "metric-stable.png" not in names
    assert all(p.stat().st_size > 1000 for p in report.figures)
    assert report.x_label == "round-trip delay [s]"
    assert set(report.stable_up_to) == {"coupling: direct", "coupling: tdpa1"}


def test_the_catch_rate_and_stability_of_a_known_table(tmp_path: Path) -> None:
    spec = SweepSpec.of_grid("catching", {"delay": ("0.5", "1"), "mode": ("none", "full")}, (), (0, 1))
    (tmp_path / "sweep.json").write_text(json.dumps(spec.to_json()))
    counts = {
        (0.5, "none"): [(3, 2), (1, 4)],
        (1.0, "none"): [(0, 5), (0, 5)],
        (0.5, "full"): [(5, 0), (5, 0)],
        (1.0, "full"): [(5, 0), (4, 1)],
    }
    rows = [
        {
            **{"scenario": "catching", "cell": 0, "seed": seed, "delay": delay, "mode": mode},
            **{"catches": c, "misses": m, "error": ""},
            "stable": not (mode == "none" and delay == 1.0 and seed == 1),
        }
        for (delay, mode), seeds in counts.items()
        for seed, (c, m) in enumerate(seeds)
    ]
    write_table(tmp_path, "cells", rows)
    report = make_report(tmp_path)
    assert report.catch_rate[("mode: none", 0.5)] == wilson_interval(4, 10)
    assert report.catch_rate[("mode: full", 1.0)] == wilson_interval(9, 10)
    assert report.stable_share[("mode: none", 1.0)] == 0.5
    assert report.stable_up_to == {"mode: none": 0.5, "mode: full": 1.0}
    assert (tmp_path / "figures" / "catch_rate.png").stat().st_size > 1000


def test_intervals_on_known_numbers() -> None:
    # Wilson (1927), z = 1.96: 0 of 10 -> [0, 0.2775]; 5 of 10 -> [0.2366, 0.7634]
    assert wilson_interval(0, 10)[1:] == pytest.approx((0.0, 0.27753), abs=1e-5)
    assert wilson_interval(5, 10)[1:] == pytest.approx((0.23659, 0.76341), abs=1e-5)
    # Student t: 1, 2, 3 -> mean 2, s = 1, t(0.975, 2) = 4.302653
    assert mean_interval([1.0, 2.0, 3.0]) == pytest.approx(
        (2.0, 2 - 4.302653 / 3**0.5, 2 + 4.302653 / 3**0.5)
    )
    assert math.isnan(mean_interval([1.0]).low) and math.isnan(wilson_interval(0, 0).value)
    assert stable_region({0.0: 1.0, 0.1: 0.5, 0.2: 1.0}) == 0.0 and stable_region({0.0: 0.9}) is None


@given(st.integers(1, 10_000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_a_wilson_interval_holds_the_rate_within_zero_and_one(case: tuple[int, int]) -> None:
    k, n = case
    rate, low, high = wilson_interval(k, n)
    assert 0.0 <= low <= rate <= high <= 1.0 and rate == k / n


@given(st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=50))
def test_a_t_interval_holds_the_mean(values: list[float]) -> None:
    mean, low, high = mean_interval(values)
    assert low <= mean <= high
    assert min(values) - 1e-6 <= mean <= max(values) + 1e-6


def test_metric_names_in_words() -> None:
    assert metric_words("energy_generated_J") == "energy generated [J]"
    assert metric_words("packet_rate_forward_hz") == "packet rate forward [Hz]"
    assert metric_words("prediction_rmse_m_ukf.x") == "prediction RMS error ukf, x [m]"
    assert metric_words("catches") == "catches"


@pytest.mark.parametrize(
    "args",
    [
        ["--grid", "nosuch=1,2"],
        ["--grid", "delay=0,-1"],
        ["--grid", "delay"],
        ["--seeds", "5-2"],
        ["--seeds", "0-x"],
        ["--grid", "delay=0,1", "--set", "delay=1"],
    ],
)
def test_bad_sweep_input_is_one_line_and_exit_2(
    args: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sweep", "direct", "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("lagless: error: ")
    assert not (tmp_path / "sweep.json").exists()


def test_grid_and_seed_specs() -> None:
    assert parse_seeds("0-3,7,9-10") == (0, 1, 2, 3, 7, 9, 10)
    assert parse_grid(["delay=0, 0.5", "coupling=direct"]) == {"delay": ("0", "0.5"), "coupling": ("direct",)}
    assert (
        len(SweepSpec.of_grid("direct", parse_grid(["delay=0,1", "coupling=direct,tdpa1"]), (), (0,)).cells)
        == 4
    )
