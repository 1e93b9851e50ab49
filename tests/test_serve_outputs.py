"""A live side whose result fails late loses nothing: ``lagless serve`` keeps the recorded
series, the config and the error in ``--out``, and the command exits with status 3."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from lagless.cli import main
from lagless.errors import ResultError
from lagless.live import cli as live_cli
from lagless.live.options import LiveParams, ServeOptions
from lagless.live.serve import finish_side
from lagless.systems.direct.scenario import DirectConfig


def options(out: Path | None) -> ServeOptions:
    return ServeOptions(
        "local", "direct", "tcp/127.0.0.1:7447", "connect", DirectConfig(), LiveParams(), 4, "s", None, out
    )


def test_a_side_whose_result_fails_keeps_its_recording(tmp_path: Path) -> None:
    t = np.arange(5) * 1e-3
    series = {"display_force": np.ones((5, 3)), "phase": np.zeros(5)}

    def make() -> None:
        raise ValueError("no figure today")

    lines: list[str] = []
    with pytest.raises(
        ResultError, match=r"result failed \(ValueError: no figure today\); kept: .*series\.npz"
    ):
        finish_side(options(tmp_path / "l"), make, t, series, lines.append)  # type: ignore[arg-type]
    saved = np.load(tmp_path / "l" / "series.npz")
    assert np.array_equal(saved["time"], t) and saved["display_force"].shape == (5, 3)
    config = json.loads((tmp_path / "l" / "config.json").read_text())
    assert config["scenario"] == "direct" and config["side"] == "local" and config["live"]["seed"] == 4
    assert "no figure today" in (tmp_path / "l" / "error.txt").read_text()
    assert lines == []  # nothing claimed as written


def test_without_out_the_failure_still_says_so_in_one_line(tmp_path: Path) -> None:
    def make() -> None:
        raise KeyError("series")

    with pytest.raises(ResultError, match="kept: nowhere") as failed:
        finish_side(options(None), make, np.zeros(0), {}, print)  # type: ignore[arg-type]
    assert "\n" not in str(failed.value)


def test_the_command_exits_with_status_3(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def failing(args: argparse.Namespace) -> None:
        raise ResultError("lagless serve local: the run ended but its result failed (X); kept: here")

    monkeypatch.setattr(live_cli, "serve_command", failing)
    argv = ["serve", "local", "direct", "--connect", "tcp/127.0.0.1:7447", "--insecure"]
    assert main(argv) == 3
    assert capsys.readouterr().err.count("\n") == 1
