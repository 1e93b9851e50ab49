"""``lagless merge``: two sides' folders of a live run back into one run.

The two halves are made here from a simulated run split by each half's layout (what each
process records), so the merged run must give back the simulated run's joint metrics
exactly; the live test (tests/test_live.py) merges two real processes' outputs.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lagless.cli import main
from lagless.config import apply_overrides
from lagless.errors import ConfigError
from lagless.link import ChannelConfig, SimulatedLink
from lagless.live.merge import load_side, merge_sides
from lagless.live.registry import get_servable, servable
from lagless.report import write_mcap
from lagless.results import RunResult
from lagless.run import run_plan
from lagless.scenarios import get_scenario, scenarios
from lagless.systems.direct.scenario import DirectLocalHalf, DirectRemoteHalf, DirectScenario, direct_result


@pytest.fixture(scope="module")
def simulated() -> RunResult:
    scenario = DirectScenario()
    return scenario.run(apply_overrides(scenario.default_config(), ["duration=0.4"]), seed=3)


def _remote_layout() -> dict[str, int]:
    """The series the robot's half of ``direct`` records at its defaults (its layout depends
    on the coupling, so it is an instance's)."""
    link = SimulatedLink(ChannelConfig(), ChannelConfig(), np.random.default_rng(0))
    return DirectRemoteHalf(DirectScenario().default_config(), link.remote, np.random.default_rng(1)).layout


def write_half(result: RunResult, side: str, folder: Path, **live: object) -> Path:
    remote = _remote_layout()
    names = DirectLocalHalf.layout if side == "local" else remote
    series = {name: result.series[name] for name in names if name in result.series}
    if side == "local":
        series.update({k: v for k, v in result.series.items() if k not in remote})
    metrics = {"sim_time_s": 0.4, f"{side}_only": 1.0, "lateness_p99_s": 0.001 if side == "local" else 0.002}
    half = direct_result(DirectScenario().default_config(), result.seed, result.time, series, metrics)
    half.config = {**result.config, "live": {"side": side, "session": "default", **live}}
    half.save(folder)
    return folder


def test_the_merged_halves_give_the_simulated_runs_joint_metrics(
    simulated: RunResult, tmp_path: Path
) -> None:
    local = write_half(simulated, "local", tmp_path / "l")
    remote = write_half(simulated, "remote", tmp_path / "r")
    merged = merge_sides(remote, local)  # either order
    for name in ("position_error_rms_m", "force_error_rms_N"):
        assert merged.metrics[name] == pytest.approx(simulated.metrics[name], rel=1e-12)
    assert set(simulated.series) <= set(merged.series)
    np.testing.assert_array_equal(merged.series["robot_position"], simulated.series["robot_position"])
    # one value when the sides agree, one per side when they differ, a side's own as it is
    assert merged.metrics["sim_time_s"] == 0.4 and merged.metrics["local_only"] == 1.0
    assert (
        merged.metrics["local_lateness_p99_s"] == 0.001 and merged.metrics["remote_lateness_p99_s"] == 0.002
    )
    assert merged.metrics["merged_samples"] == simulated.time.size
    assert merged.config["live"]["local"]["side"] == "local"


def test_the_command_writes_the_merged_run_beside_the_sides(simulated: RunResult, tmp_path: Path) -> None:
    write_half(simulated, "local", tmp_path / "runs" / "l")
    write_half(simulated, "remote", tmp_path / "runs" / "r")
    assert main(["merge", str(tmp_path / "runs" / "r"), str(tmp_path / "runs" / "l"), "--json"]) == 0
    written = {p.name for p in (tmp_path / "runs" / "merged").iterdir()}
    assert {"metrics.json", "run.mcap", "position.png"} <= written


def test_a_shorter_side_shortens_the_merged_run(simulated: RunResult, tmp_path: Path) -> None:
    short = dataclasses.replace(simulated)
    n = simulated.time.size // 2
    short.time = simulated.time[:n]
    short.series = {k: v[:n] for k, v in simulated.series.items()}
    merged = merge_sides(
        write_half(short, "local", tmp_path / "l"), write_half(simulated, "remote", tmp_path / "r")
    )
    assert merged.time.size == n and merged.metrics["merged_samples"] == n


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("same side", "both folders hold the local side"),
        ("other session", "different sessions"),
        ("other seed", "different runs"),
        ("other config", "different configs: wall_stiffness="),
        ("no run", "no run.mcap here"),
        ("not live", "not one side of a live run"),
    ],
)
def test_folders_that_do_not_belong_together_are_refused_in_one_line(
    simulated: RunResult, tmp_path: Path, case: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    local = write_half(simulated, "local", tmp_path / "l")
    other = tmp_path / "o"
    if case == "same side":
        write_half(simulated, "local", other)
    elif case == "other session":
        write_half(simulated, "remote", other, session="lab")
        half = load_side(other)
        assert half.live["session"] == "lab"
    elif case == "other seed":
        write_half(dataclasses.replace(simulated, seed=4), "remote", other)
    elif case == "other config":
        stiffer = {**simulated.config, "wall_stiffness": 1234.0}
        write_half(dataclasses.replace(simulated, config=stiffer), "remote", other)
    elif case == "no run":
        other.mkdir()
    else:
        simulated.save(other)  # a simulated run: no live side
    with pytest.raises(ConfigError, match=message):
        merge_sides(local, other)
    assert main(["merge", str(local), str(other), "--out", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


# --- every servable scenario ---------------------------------------------------------------------

SHORT = {
    "direct": ["duration=0.5"],
    "willaert_estimator": ["duration=2.5"],
    "willaert_bilateral": ["duration=2.5"],
    "xu_exploration": ["duration=1.0", "wave_comparison=false"],
    "xu_wave": ["duration=1.0"],
    "catching": ["duration=1.5"],
    "contact": ["duration=1.5"],
}


def test_every_scenario_is_servable() -> None:
    assert set(servable()) == set(scenarios()) == set(SHORT)


@pytest.mark.parametrize("name", list(SHORT))
def test_each_scenarios_merged_halves_give_its_simulated_joint_metrics(name: str, tmp_path: Path) -> None:
    """A simulated run of the scenario's plan, its series split as its two halves record
    them, each half written as a live side writes it: merged, they give the simulated run's
    joint metrics."""
    plan = get_servable(name)
    built: dict[str, Any] = {}

    def remote(config: Any, endpoint: Any, rngs: Any, live: bool) -> Any:
        built["remote"] = plan.build_remote(config, endpoint, rngs, live)
        return built["remote"]

    def local(config: Any, endpoint: Any, rngs: Any, live: bool) -> Any:
        built["local"] = plan.build_local(config, endpoint, rngs, live)
        return built["local"]

    spied = dataclasses.replace(plan, build_remote=remote, build_local=local)
    config = apply_overrides(get_scenario(name).default_config(), SHORT[name])
    simulated = run_plan(spied, config, seed=1)
    joint = plan.joint_metrics(config, dict(simulated.series))
    assert joint  # every scenario has metrics that need both halves
    folders = {}
    for side in ("local", "remote"):
        mine = set(built[side].layout)
        other = set(built["remote" if side == "local" else "local"].layout)
        # the derived series (added by the metrics) go with the local half
        series = {
            k: v for k, v in simulated.series.items() if k in mine or (side == "local" and k not in other)
        }
        half = plan.result(config, 1, simulated.time, series, {"sim_time_s": config.duration})
        half.config = {**half.config, "live": {"side": side, "session": "default"}}
        folders[side] = folder = tmp_path / side
        folder.mkdir()
        (folder / "metrics.json").write_text(half.to_json())  # as a side writes it, but no figures
        write_mcap(half, folder / "run.mcap")
    merged = merge_sides(folders["remote"], folders["local"])
    for key, value in joint.items():
        got = merged.metrics[key]
        if isinstance(value, float):
            assert got == pytest.approx(value, rel=1e-9, nan_ok=True), key
        elif isinstance(value, dict):
            assert got == pytest.approx(value, rel=1e-9), key
        else:
            assert got == value, key
