"""The report: MCAP log, PNG figures and the comparison plot of runs."""

from __future__ import annotations

import json
import re
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis.extra import numpy as hnp
from mcap.reader import make_reader

from lagless.config import apply_overrides, describe
from lagless.errors import ConfigError, DecodeError
from lagless.report import figures, plot_comparison, plot_figures, read_mcap, write_mcap
from lagless.report.figures import figure_labels, line_labels, series_words
from lagless.results import FigureSpec, Panel, RunResult, XYFigure, narrowed
from lagless.scenarios import scenarios

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
N = 2001  # 0 .. 2 s at 1 ms


def make_result(delay: float = 0.0, topics: dict[str, tuple[str, ...]] | None = None) -> RunResult:
    """A hand-built run: a 1-D force, an (N, 3) position and an integer mode."""
    t = np.arange(N) * 1e-3
    force = np.sin(2 * np.pi * t) + delay
    position = np.stack([np.cos(t), np.sin(t), 0.1 * t + delay], axis=1)
    mode = (t > 1.0).astype(np.int64)
    figures = (
        FigureSpec(
            name="tracking",
            title="Tracking",
            panels=(
                Panel(series=("position",), ylabel="position [m]"),
                Panel(series=("position[2]", "force"), ylabel="z [m], force [N]"),
            ),
        ),
        FigureSpec(name="force", title="Force", panels=(Panel(("force",), "force [N]"),)),
    )
    return RunResult(
        scenario="synthetic",
        config={"delay": delay, "gains": np.array([1.0, 2.0]), "bad": float("nan")},
        seed=7,
        time=t,
        series={"force": force, "position": position, "mode": mode},
        units={"force": "N", "position": "m", "mode": "1"},
        metrics={"rmse": 0.25, "steps": N, "stable": True, "note": "ok", "undefined": np.nan},
        figures=figures,
        topics={"/robot": ("position", "force"), "/status": ("mode",)} if topics is None else topics,
    )


def test_save_writes_metrics_mcap_and_pngs(tmp_path: Path) -> None:
    result = make_result()
    paths = result.save(tmp_path / "out")
    assert set(paths) == {"metrics", "mcap", "tracking", "force"}
    assert json.loads(paths["metrics"].read_text())["metrics"]["undefined"] is None
    assert paths["mcap"] == tmp_path / "out" / "run.mcap"
    for name in ("tracking", "force"):
        png = paths[name]
        assert png == tmp_path / "out" / f"{name}.png"
        data = png.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 1000


def test_plot_figures_returns_paths_in_spec_order(tmp_path: Path) -> None:
    paths = plot_figures(make_result(), tmp_path)
    assert [p.name for p in paths] == ["tracking.png", "force.png"]


def test_read_mcap_gives_channels_counts_and_values(tmp_path: Path) -> None:
    result = make_result()
    logged = read_mcap(write_mcap(result, tmp_path / "run.mcap"))
    assert set(logged) == {"/config", "/robot", "/status", "/metrics"}
    assert [len(logged[c]) for c in ("/config", "/robot", "/status", "/metrics")] == [1, N, N, 1]
    config = logged["/config"][0]
    assert config == {
        "scenario": "synthetic",
        "seed": 7,
        "config": {"delay": 0.0, "gains": [1.0, 2.0], "bad": None},
    }
    robot = logged["/robot"]
    assert set(robot[0]) == {"t", "position", "force"}
    np.testing.assert_array_equal([m["t"] for m in robot], result.time)
    np.testing.assert_array_equal([m["position"] for m in robot], result.series["position"])
    np.testing.assert_array_equal([m["force"] for m in robot], result.series["force"])
    assert [m["mode"] for m in logged["/status"]] == result.series["mode"].tolist()
    assert logged["/metrics"] == [{"rmse": 0.25, "steps": N, "stable": True, "note": "ok", "undefined": None}]


def test_mcap_times_schemas_and_units(tmp_path: Path) -> None:
    result = make_result()
    path = write_mcap(result, tmp_path / "run.mcap")
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        by_topic = {c.topic: c for c in summary.channels.values()}
        assert all(c.message_encoding == "json" for c in by_topic.values())
        schemas = {}
        for topic, channel in by_topic.items():
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "jsonschema"
            schemas[topic] = json.loads(schema.data)
        stamps: dict[str, list[int]] = {}
        for _, channel, message in reader.iter_messages():
            assert message.publish_time == message.log_time
            stamps.setdefault(channel.topic, []).append(message.log_time)
    robot = schemas["/robot"]["properties"]
    assert robot["t"]["description"] == "time [s]"
    assert robot["force"] == {"type": "number", "description": "force [N]"}
    assert robot["position"]["type"] == "array"
    assert robot["position"]["minItems"] == robot["position"]["maxItems"] == 3
    assert robot["position"]["description"] == "position [m]"
    assert schemas["/status"]["properties"]["mode"]["type"] == "integer"
    assert schemas["/metrics"]["properties"]["stable"] == {"type": "boolean"}
    assert stamps["/config"] == [0]
    assert stamps["/metrics"] == [2_000_000_000]
    assert stamps["/robot"] == [round(t * 1e9) for t in result.time]


def test_empty_topics_log_everything_on_run(tmp_path: Path) -> None:
    logged = read_mcap(write_mcap(make_result(topics={}), tmp_path / "run.mcap"))
    assert set(logged) == {"/config", "/run", "/metrics"}
    assert set(logged["/run"][5]) == {"t", "force", "position", "mode"}


def test_nan_and_inf_are_written_as_null(tmp_path: Path) -> None:
    result = make_result(topics={})
    result.series["force"][[3, 10]] = [np.nan, np.inf]
    result.series["position"][4, 1] = -np.inf
    path = write_mcap(result, tmp_path / "run.mcap")
    run = read_mcap(path)["/run"]
    assert run[3]["force"] is None and run[10]["force"] is None
    assert run[4]["position"] == [
        result.series["position"][4, 0],
        None,
        result.series["position"][4, 2],
    ]
    assert run[5]["force"] == result.series["force"][5]
    assert plot_figures(result, tmp_path)[0].stat().st_size > 0


def test_unknown_series_in_panel_raises_config_error(tmp_path: Path) -> None:
    result = make_result()
    result.figures = (FigureSpec("bad", "Bad", (Panel(("velocity",), "v [m/s]"),)),)
    with pytest.raises(ConfigError, match=r"velocity.*available: force, mode, position"):
        plot_figures(result, tmp_path)
    assert not (tmp_path / "bad.png").exists()


@pytest.mark.parametrize("ref", ["position[3]", "force[0]", "nothing[0]"])
def test_bad_column_reference_raises_config_error(tmp_path: Path, ref: str) -> None:
    result = make_result()
    result.figures = (FigureSpec("bad", "Bad", (Panel((ref,), "x"),)),)
    with pytest.raises(ConfigError):
        plot_figures(result, tmp_path)


def test_bad_topics_and_series_raise_config_error(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with pytest.raises(ConfigError, match="velocity"):
        write_mcap(make_result(topics={"/x": ("velocity",)}), path)
    with pytest.raises(ConfigError, match="reserved"):
        write_mcap(make_result(topics={"/metrics": ("force",)}), path)
    result = make_result(topics={})
    result.series["cube"] = np.zeros((N, 2, 2))
    with pytest.raises(ConfigError, match="shape"):
        write_mcap(result, path)
    assert not path.exists()


def test_empty_run_writes_config_and_metrics(tmp_path: Path) -> None:
    result = RunResult("empty", {}, 0, np.zeros(0), {}, {}, {"n": 0})
    logged = read_mcap(write_mcap(result, tmp_path / "run.mcap"))
    assert logged == {
        "/config": [{"scenario": "empty", "seed": 0, "config": {}}],
        "/run": [],
        "/metrics": [{"n": 0}],
    }


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all\n" * 10, b"\x89MCAP0\r\n"])
def test_read_mcap_of_garbage_raises_decode_error(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "garbage.mcap"
    path.write_bytes(content)
    with pytest.raises(DecodeError) as info:
        read_mcap(path)
    assert "\n" not in str(info.value) and "garbage.mcap" in str(info.value)


def test_read_mcap_of_truncated_file_raises_decode_error(tmp_path: Path) -> None:
    path = write_mcap(make_result(), tmp_path / "run.mcap")
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(DecodeError):
        read_mcap(path)


def test_plot_comparison_writes_png(tmp_path: Path) -> None:
    runs = [make_result(0.0), make_result(0.5)]
    panels = [Panel(("force",), "force [N]"), Panel(("position",), "position [m]")]
    path = plot_comparison(runs, ["0 s", "0.5 s"], panels, tmp_path / "cmp" / "c.png", "Delay")
    assert path.read_bytes()[:8] == PNG_MAGIC
    with pytest.raises(ConfigError):
        plot_comparison(runs, ["only one"], panels, tmp_path / "x.png", "Delay")


def test_write_mcap_is_fast(tmp_path: Path) -> None:
    n = 10_000
    rng = np.random.default_rng(1)
    series = {f"s{i}": rng.random((n, 3) if i % 2 else n) for i in range(10)}
    result = RunResult("bench", {}, 0, np.arange(n) * 1e-3, series, {}, {})
    start = time.perf_counter()
    write_mcap(result, tmp_path / "run.mcap")
    elapsed = time.perf_counter() - start
    assert elapsed < 3.0, f"write_mcap took {elapsed:.2f} s for 10,000 samples x 10 series"


@settings(max_examples=25, deadline=None)
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=2, max_side=6)))
def test_any_float_series_round_trips(values: np.ndarray) -> None:
    t = np.arange(len(values)) * 1e-3
    result = RunResult("prop", {}, 0, t, {"x": values}, {"x": "m"}, {})
    with tempfile.TemporaryDirectory() as folder:
        run = read_mcap(write_mcap(result, Path(folder) / "run.mcap"))["/run"]
    expected = np.where(np.isfinite(values), values, np.nan).astype(object)
    expected[~np.isfinite(values)] = None
    assert [m["x"] for m in run] == expected.tolist()


def _legends(monkeypatch: pytest.MonkeyPatch) -> list[list[list[str]]]:
    """Each figure drawn from now on: the legend texts of each of its axes."""
    drawn: list[list[list[str]]] = []
    save = figures._save

    def record(figure: Any, path: Path) -> None:
        drawn.append(
            [
                [t.get_text() for t in ax.get_legend().get_texts()] if ax.get_legend() else []
                for ax in figure.axes
            ]
        )
        save(figure, path)

    monkeypatch.setattr(figures, "_save", record)
    return drawn


def test_panel_labels_are_the_legend(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    result = make_result()
    panel = Panel(("position", "force"), "position [m], force [N]", ("tool x", "tool y", "tool z", "push"))
    result.figures = (FigureSpec("labelled", "Labelled", (panel,)),)
    assert line_labels(result, panel) == ["tool x", "tool y", "tool z", "push"]
    drawn = _legends(monkeypatch)
    plot_figures(result, tmp_path)
    assert drawn == [[["tool x", "tool y", "tool z", "push"]]]


def test_labels_fall_back_to_words_from_the_keys() -> None:
    result = make_result()
    result.series["operator_position"] = result.series["position"]
    result.series["planar_speed"] = result.series["position"][:, :2]
    result.series["wide_thing"] = np.zeros((N, 4))
    panel = Panel(("operator_position[0]", "planar_speed", "wide_thing[3]", "force"), "mixed [-]")
    assert line_labels(result, panel) == [
        "operator position, x",
        "planar speed, x",
        "planar speed, y",
        "wide thing, column 3",
        "force",
    ]
    assert series_words("operator_position", 2, 3) == "operator position, z"


def test_comparison_legend_names_runs_and_lines(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    drawn = _legends(monkeypatch)
    runs = [make_result(0.0), make_result(0.5)]
    labelled = Panel(("position[0]", "position[1]"), "position [m]", ("tool x", "tool y"))
    plot_comparison(
        runs, ["0 s", "0.5 s"], [labelled, Panel(("force",), "force [N]")], tmp_path / "c.png", "D"
    )
    assert drawn == [[["0 s: tool x", "0 s: tool y", "0.5 s: tool x", "0.5 s: tool y"], ["0 s", "0.5 s"]]]


def test_label_count_mismatch_raises_a_readable_config_error(tmp_path: Path) -> None:
    result = make_result()
    result.figures = (
        FigureSpec("fine", "Fine", (Panel(("force",), "force [N]", ("push",)),)),
        FigureSpec("miscounted", "Bad", (Panel(("position",), "position [m]", ("x", "y")),)),
    )
    with pytest.raises(ConfigError) as info:
        plot_figures(result, tmp_path)
    message = str(info.value)
    assert "\n" not in message
    assert re.search(r"figure 'miscounted'.*2 labels for its 3 lines", message), message
    assert not list(tmp_path.iterdir())  # checked before anything is drawn
    with pytest.raises(ConfigError, match="2 labels for its 3 lines"):
        plot_comparison([result], ["run"], result.figures[1].panels, tmp_path / "c.png", "C")


def test_narrowed_keeps_the_labels_of_the_lines_left() -> None:
    panel = Panel(("a[0]", "b", "c"), "v [m]", ("a x", "b x", "b y", "c"))
    xy = XYFigure("xy", "XY", (("a", "a[0]", "a[1]"), ("b", "b[0]", "b[1]")), "x [m]", "y [m]")
    figure = FigureSpec("f", "F", (panel,))
    two = np.zeros((3, 2))
    _, (kept, kept_xy), _ = narrowed({"b": two, "c": np.zeros(3)}, {}, (figure, xy), {})
    assert isinstance(kept, FigureSpec) and kept.panels[0] == Panel(("b", "c"), "v [m]", ("b x", "b y", "c"))
    assert isinstance(kept_xy, XYFigure) and [c[0] for c in kept_xy.curves] == ["b"]
    # one missing whole series: as wide as the labels left over
    _, (kept,), _ = narrowed({"a": two, "c": np.zeros(3)}, {}, (figure,), {})
    assert isinstance(kept, FigureSpec) and kept.panels[0].labels == ("a x", "c")
    # two missing whole series: their widths cannot be told, so the keys name the lines
    _, (kept,), _ = narrowed(
        {"a": two}, {}, (FigureSpec("g", "G", (Panel(("a[0]", "b", "c"), "v", ("1", "2", "3")),)),), {}
    )
    assert isinstance(kept, FigureSpec) and kept.panels[0].labels == ()


_RAW_KEY = re.compile(r"\w+\[\d+\]")
_UNIT = re.compile(r"\[.+\]|1 = yes|\(code\)")
"""An axis label's unit: in brackets, or a flag's or a code's words."""


def _short(config: Any) -> Any:
    """``config`` for a short run: half a second, one trial of one attempt where it has trials."""
    names = {info.name for info in describe(config)}
    settings = {"duration": "0.5", "trials": "1", "max_attempts": "1"}
    return apply_overrides(config, [f"{k}={v}" for k, v in settings.items() if k in names])


@pytest.mark.parametrize("name", sorted(scenarios()))
def test_every_figure_names_its_lines_in_words(name: str) -> None:
    scenario = scenarios()[name]
    result = scenario.run(_short(scenario.default_config()), seed=0)
    assert result.figures, name
    for spec in result.figures:
        labels = figure_labels(result, spec)
        assert labels, spec.name
        raw = [label for label in labels if "_" in label or _RAW_KEY.search(label)]
        assert not raw, f"{name}/{spec.name}: {raw}"
        axes = [spec.xlabel, spec.ylabel] if isinstance(spec, XYFigure) else [p.ylabel for p in spec.panels]
        assert all("_" not in a and _UNIT.search(a) for a in axes), f"{name}/{spec.name}: {axes}"
