"""The ``lagless`` command line: output, JSON, --out files, seeds and the exit-2 error contract."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from lagless.cli import main
from lagless.config import describe
from lagless.scenarios import NONDETERMINISTIC_METRICS, STANDARD_METRICS, scenarios
from lagless.systems.direct.scenario import DirectScenario

SHORT = ["--duration", "0.3"]
REQUIRED_METRICS = set(STANDARD_METRICS)
FORCE_METRICS = ("max_operator_force_N", "force_error_rms_N")


@pytest.fixture
def no_run(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a scenario is run at all (bad input must be refused first)."""

    def refuse(self: object, *args: object, **kwargs: object) -> None:
        raise AssertionError("the scenario ran despite bad input")

    monkeypatch.setattr(DirectScenario, "run", refuse)


def invoke(argv: list[str]) -> int:
    """``main(argv)``'s exit status, whether it returns it or (argparse) raises SystemExit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1


def run_json(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, object]:
    assert invoke(["run", "direct", *SHORT, "--json", *args]) == 0
    out = capsys.readouterr().out
    return json.loads(out)


def assert_one_error_line(err: str) -> None:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("lagless: error: "), err
    assert "Traceback" not in err


def table_rows(text: str) -> dict[str, list[str]]:
    """The rows of a table printed into a pipe (TAB-separated lines), by their first cell."""
    rows = {}
    for line in text.splitlines():
        assert not set(line) & set("│┃─━┏┡└"), line  # no box drawing outside a terminal
        if not line.startswith("# "):
            cells = line.split("\t")
            rows[cells[0]] = cells
    return rows


# --- list and params ------------------------------------------------------------------------------


def test_list_shows_direct(capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(["list"]) == 0
    captured = capsys.readouterr()
    rows = table_rows(captured.out)
    assert "direct" in rows
    assert "teleoperation" in rows["direct"][1]
    assert captured.err == ""


def test_list_in_a_pipe_is_one_name_tab_description_line_per_scenario(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert invoke(["list"]) == 0
    expected = [f"{name}\t{s.description}" for name, s in scenarios().items()]
    assert capsys.readouterr().out.splitlines() == expected  # no title, header or wrapping


def test_list_json_gives_the_same_as_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(["list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert listed == [{"name": name, "description": s.description} for name, s in scenarios().items()]


def test_params_json_gives_every_parameter(capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(["params", "direct", "--json"]) == 0
    listed = {row["name"]: row for row in json.loads(capsys.readouterr().out)}
    assert listed["delay"] == {
        "name": "delay",
        "default": 0.0,
        "unit": "s",
        "valid": "0 .. 10",
        "meaning": "round-trip delay, split equally between the directions",
    }
    assert listed["device"]["default"] == "omega6"
    assert listed.keys() == {info.name for info in describe(DirectScenario().default_config())}


def test_params_in_a_pipe_has_its_title_and_header(capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(["params", "direct"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "# parameters of direct (set with --set NAME=VALUE)"
    assert lines[1] == "name\tdefault\tunit\tvalid\tmeaning"
    assert all(len(line.split("\t")) == 5 for line in lines[1:])


def test_params_lists_names_defaults_and_units(capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(["params", "direct"]) == 0
    rows = table_rows(capsys.readouterr().out)
    # columns: name, default, unit, valid, meaning
    assert rows["delay"][1:3] == ["0", "s"]
    assert rows["wall_stiffness"][1:3] == ["3000", "N/m"]
    assert rows["operator.stiffness"][2] == "N/m"
    assert rows["task.press_force"][2] == "N"
    assert rows["device"][3] == "one of omni, omega6"
    assert rows["delay"][3] == "0 .. 10"


# --- run --json and --out -------------------------------------------------------------------------


def test_run_json_prints_only_the_metrics(capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(["run", "direct", *SHORT, "--json"]) == 0
    captured = capsys.readouterr()
    metrics = json.loads(captured.out)  # the whole of stdout is one JSON document
    assert isinstance(metrics, dict)
    assert metrics.keys() >= REQUIRED_METRICS
    assert isinstance(metrics["stable"], bool)
    assert metrics["packet_rate_forward_hz"] == pytest.approx(1000.0, rel=0.02)
    assert metrics["packet_rate_backward_hz"] == pytest.approx(1000.0, rel=0.02)
    assert metrics["bitrate_forward_bps"] > 0
    assert metrics["bitrate_backward_bps"] > 0
    assert captured.err == ""


def test_run_without_json_prints_a_metrics_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(["run", "direct", *SHORT]) == 0
    rows = table_rows(capsys.readouterr().out)
    assert REQUIRED_METRICS <= rows.keys()


def test_run_out_writes_files_and_set_reaches_the_config(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "new" / "run"  # created, parents included
    argv = ["run", "direct", *SHORT, "--seed", "7", "--delay", "0.2", "--json", "--out", str(out)]
    argv += ["--set", "wall_stiffness=5000", "--set", "operator.stiffness=400"]
    assert invoke(argv) == 0
    captured = capsys.readouterr()
    printed = json.loads(captured.out)  # the "wrote ..." note goes to stderr with --json
    assert "metrics.json" in captured.err

    for name in ("metrics.json", "run.mcap", "position.png", "force.png", "energy.png"):
        assert (out / name).stat().st_size > 0, name
    for name in ("position.png", "force.png", "energy.png"):
        assert (out / name).read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert not (out / ".lagless-write-test").exists()

    saved = json.loads((out / "metrics.json").read_text())
    assert saved.keys() == {"scenario", "seed", "config", "metrics"}
    assert saved["scenario"] == "direct"
    assert saved["seed"] == 7
    assert saved["config"]["wall_stiffness"] == 5000.0
    assert saved["config"]["operator"]["stiffness"] == 400.0
    assert saved["config"]["delay"] == 0.2
    assert saved["config"]["duration"] == 0.3
    assert saved["metrics"] == printed


# --- seeds ----------------------------------------------------------------------------------------


def test_same_seed_gives_same_metrics(capsys: pytest.CaptureFixture[str]) -> None:
    first = run_json(capsys, "--seed", "3")
    second = run_json(capsys, "--seed", "3")
    assert NONDETERMINISTIC_METRICS <= first.keys()
    assert first.keys() == second.keys()
    for name in first.keys() - NONDETERMINISTIC_METRICS:
        assert first[name] == second[name], name


def test_different_seed_gives_different_force_metrics(capsys: pytest.CaptureFixture[str]) -> None:
    first = run_json(capsys, "--seed", "3")
    other = run_json(capsys, "--seed", "4")
    for name in FORCE_METRICS:
        assert first[name] != other[name], name


# --- bad input: exit 2, one line on stderr, nothing run -------------------------------------------


BAD_INPUT = {
    "negative delay": ["run", "direct", "--delay", "-1"],
    "non-numeric delay": ["run", "direct", "--delay", "abc"],
    "nan delay": ["run", "direct", "--delay", "nan"],
    "infinite delay": ["run", "direct", "--delay", "inf"],
    "delay above maximum": ["run", "direct", "--delay", "20"],
    "zero duration": ["run", "direct", "--duration", "0"],
    "non-integer seed": ["run", "direct", "--seed", "1.5"],
    "unknown scenario for run": ["run", "nope"],
    "unknown scenario for params": ["params", "nope"],
    "unknown --set name": ["run", "direct", "--set", "nope=1"],
    "unknown --set group member": ["run", "direct", "--set", "operator.nope=1"],
    "--set value below range": ["run", "direct", "--set", "wall_stiffness=1"],
    "--set value above range": ["run", "direct", "--set", "wall_stiffness=1e9"],
    "--set value not a number": ["run", "direct", "--set", "wall_stiffness=stiff"],
    "--set value not finite": ["run", "direct", "--set", "wall_stiffness=nan"],
    "--set value not a choice": ["run", "direct", "--set", "device=foo"],
    "--set rate not 1000/n": ["run", "direct", "--set", "command_rate=300"],
    "malformed --set, no =": ["run", "direct", "--set", "wall_stiffness"],
    "malformed --set, no name": ["run", "direct", "--set", "=5"],
    "serve --priority unknown": ["serve", "local", "direct", "--connect", "tcp/h:1", "--priority", "high"],
    "bench --repeat 0": ["bench", "--repeat", "0"],
    "bench --repeat negative": ["bench", "--repeat", "-2"],
    "missing subcommand": [],
    "unknown subcommand": ["frobnicate"],
    "run without scenario": ["run"],
}


@pytest.mark.parametrize("argv", list(BAD_INPUT.values()), ids=list(BAD_INPUT))
@pytest.mark.usefixtures("no_run")
def test_bad_input_exits_2_with_one_error_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(argv) == 2
    captured = capsys.readouterr()
    assert_one_error_line(captured.err)
    assert captured.out == ""


@pytest.mark.usefixtures("no_run")
def test_unwritable_out_exits_2_before_running(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("a regular file\n")
    assert invoke(["run", "direct", *SHORT, "--out", str(blocker / "sub")]) == 2
    captured = capsys.readouterr()
    assert_one_error_line(captured.err)
    assert "--out" in captured.err
    assert captured.out == ""
    assert blocker.read_text() == "a regular file\n"


@pytest.mark.usefixtures("no_run")
def test_out_that_is_a_file_exits_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    target = tmp_path / "file"
    target.write_text("")
    assert invoke(["run", "direct", *SHORT, "--out", str(target)]) == 2
    assert_one_error_line(capsys.readouterr().err)


def test_negative_seed_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    try:
        status = invoke(["run", "direct", "--duration", "0.05", "--seed", "-1"])
    except ValueError:
        status = None
    assert status == 2
    assert_one_error_line(capsys.readouterr().err)


# --- the real process: python -m lagless.cli ------------------------------------------------------


def run_process(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "lagless.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.mark.parametrize(
    "argv",
    [["run", "direct", "--delay", "-1"], ["run", "direct", "--set", "wall_stiffness=1"]],
    ids=["argparse error", "config error"],
)
def test_process_bad_input_exits_2_with_one_line(argv: list[str]) -> None:
    proc = run_process(*argv)
    assert proc.returncode == 2, proc.stderr
    assert_one_error_line(proc.stderr)
    assert proc.stdout == ""


def test_process_run_json_exits_0_with_only_json_on_stdout() -> None:
    proc = run_process("run", "direct", "--duration", "0.1", "--json")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert json.loads(proc.stdout).keys() >= REQUIRED_METRICS


def test_bench_live_refuses_a_run_too_short_to_measure(capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(["bench", "--live", "--live-seconds", "0.5"]) == 2
    assert "--live-seconds must be >= 1" in capsys.readouterr().err


def test_run_refuses_mode_and_trials_for_scenarios_without_them(capsys: pytest.CaptureFixture[str]) -> None:
    assert invoke(["run", "direct", "--trials", "3"]) == 2
    assert "unknown parameter 'trials'" in capsys.readouterr().err
    assert invoke(["run", "catching", "--mode", "bogus"]) == 2
    assert "mode='bogus' is not valid" in capsys.readouterr().err
