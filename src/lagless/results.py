"""The result of a run: time series, metrics, and how to plot them."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lagless.clock import RunTiming
from lagless.errors import ConfigError

__all__ = ["FigureSpec", "Panel", "RunResult", "XYFigure", "check_writable", "jsonable", "narrowed"]

MetricValue = float | int | bool | str | dict[str, float] | None


@dataclass(frozen=True)
class Panel:
    """One axes of a figure: the listed series against time.

    series: names in :attr:`RunResult.series`; a 2-D series may be narrowed to one
        column with ``"name[k]"`` (for example ``"robot_position[0]"`` for x)
    ylabel: the axis label in words, with its unit in brackets (for example
        ``"x, into the wall [m]"``)
    labels: the legend's words, one per drawn line in the order drawn (a ``"name"`` of a
        2-D series draws one line per column, ``"name[k]"`` one line), for example
        ``("handle (operator's device)", "robot tool")``; empty: words made from the
        series keys (``operator_position[0]`` is "operator position, x")
    """

    series: tuple[str, ...]
    ylabel: str
    labels: tuple[str, ...] = ()


@dataclass(frozen=True)
class FigureSpec:
    """A figure that a run draws: ``name`` is the PNG's file stem."""

    name: str
    title: str
    panels: tuple[Panel, ...]


@dataclass(frozen=True)
class XYFigure:
    """A figure that plots series against each other (a trajectory: a path seen from above
    or from the side), not against time.

    curves: (label, x series reference, y series reference) for each curve, the label in
        words (the legend's)
    xlabel, ylabel: the axis labels in words, with their units in brackets
    static: (label, xs, ys) curves that do not come from the run (for example the true
        surface, or a wall's face)
    equal_aspect: draw both axes to the same scale
    """

    name: str
    title: str
    curves: tuple[tuple[str, str, str], ...]
    xlabel: str
    ylabel: str
    static: tuple[tuple[str, tuple[float, ...], tuple[float, ...]], ...] = ()
    equal_aspect: bool = True


@dataclass
class RunResult:
    """What a scenario run returns.

    scenario: the scenario's registered name
    config: the parameter values used (SI units, see ``lagless params``)
    seed: the seed of every random draw
    time: sample times [s], shape (N,)
    series: named samples, each of shape (N,) or (N, k), taken at ``time``
    units: the unit of each series, for example ``{"robot_force": "N"}``
    metrics: named scalar results (documented in the README)
    figures: the figures to draw from ``series``
    topics: MCAP channel name → the series it carries (default: one ``/run`` channel)
    timing: how the scheduler run went (with per-component costs when profiled)
    """

    scenario: str
    config: dict[str, Any]
    seed: int
    time: np.ndarray
    series: dict[str, np.ndarray]
    units: dict[str, str]
    metrics: dict[str, MetricValue]
    figures: tuple[FigureSpec | XYFigure, ...] = ()
    topics: dict[str, tuple[str, ...]] = field(default_factory=dict)
    timing: RunTiming | None = None

    def __post_init__(self) -> None:
        n = len(self.time)
        for name, values in self.series.items():
            if len(values) != n:
                raise ValueError(f"series {name!r} has {len(values)} samples, time has {n}")
        for spec in self.figures:
            if not spec.name.replace("_", "").replace("-", "").isalnum():
                raise ValueError(f"figure name {spec.name!r} must be letters, digits, '_' or '-'")

    def summary(self) -> dict[str, Any]:
        """Scenario, seed, config and metrics as plain JSON-able values."""
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "config": jsonable(self.config),
            "metrics": jsonable(self.metrics),
        }

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`summary` as JSON text."""
        return json.dumps(self.summary(), indent=indent, default=str)

    def save(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``metrics.json``, ``run.mcap`` and the PNG figures into ``out_dir``.

        Returns the written paths by kind (``"metrics"``, ``"mcap"``, and one per figure).
        """
        from lagless.report import plot_figures, write_mcap

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths: dict[str, Path] = {}
        metrics_path = out / "metrics.json"
        metrics_path.write_text(self.to_json() + "\n")
        paths["metrics"] = metrics_path
        paths["mcap"] = write_mcap(self, out / "run.mcap")
        for spec, path in zip(self.figures, plot_figures(self, out), strict=True):
            paths[spec.name] = path
        return paths


def jsonable(value: Any) -> Any:
    """``value`` with NumPy scalars and arrays turned into plain Python values."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        f = float(value)
        return f if np.isfinite(f) else None
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def narrowed(
    series: dict[str, Any],
    units: dict[str, str],
    figures: tuple[FigureSpec | XYFigure, ...],
    topics: dict[str, tuple[str, ...]],
) -> tuple[dict[str, str], tuple[FigureSpec | XYFigure, ...], dict[str, tuple[str, ...]]]:
    """A scenario's units, figures and MCAP topics narrowed to the series present (a live
    side records only its half): a series with no unit gets "-", one in no topic goes to
    ``/live``, and a panel, curve or figure left with no series is dropped (a panel's
    ``labels`` keep those of the lines left)."""
    names = set(series)
    kept_units = {k: v for k, v in units.items() if k in names}
    kept_units.update({k: "-" for k in names - set(kept_units)})
    kept_topics = {k: tuple(n for n in v if n in names) for k, v in topics.items()}
    extra = tuple(n for n in series if not any(n in v for v in topics.values()))
    if extra:
        kept_topics["/live"] = extra
    kept_figures: list[FigureSpec | XYFigure] = []
    for spec in figures:
        if isinstance(spec, XYFigure):
            curves = tuple(c for c in spec.curves if {r.partition("[")[0] for r in c[1:]} <= names)
            if curves:
                kept_figures.append(dataclasses.replace(spec, curves=curves))
            continue
        panels = []
        for panel in spec.panels:
            refs = tuple(r for r in panel.series if r.partition("[")[0] in names)
            if refs:
                panels.append(Panel(refs, panel.ylabel, _kept_labels(panel, names, series)))
        if panels:
            kept_figures.append(FigureSpec(spec.name, spec.title, tuple(panels)))
    return kept_units, tuple(kept_figures), {k: v for k, v in kept_topics.items() if v}


def _kept_labels(panel: Panel, names: set[str], series: dict[str, Any]) -> tuple[str, ...]:
    """The labels of ``panel``'s lines whose series are in ``names``: a ``"name[k]"``
    reference draws one line, a present ``"name"`` one per column of ``series[name]``; a
    missing ``"name"`` is as wide as the labels left over (empty where that cannot be told:
    two or more missing ``"name"`` references; the figure then names its lines from the
    keys)."""
    if not panel.labels or all(r.partition("[")[0] in names for r in panel.series):
        return panel.labels
    widths: list[int | None] = []
    for ref in panel.series:
        if "[" in ref:
            widths.append(1)
        elif ref in names:
            values = np.asarray(series[ref])
            widths.append(values.shape[1] if values.ndim == 2 else 1)
        else:
            widths.append(None)
    unknown = widths.count(None)
    rest = len(panel.labels) - sum(w for w in widths if w is not None)
    if unknown == 0 and rest != 0:
        return panel.labels  # miscounted already: drawing it says so
    if unknown > 1 or rest < 0:
        return ()
    kept: list[str] = []
    start = 0
    for ref, width in zip(panel.series, widths, strict=True):
        count = rest if width is None else width
        if ref.partition("[")[0] in names:
            kept.extend(panel.labels[start : start + count])
        start += count
    return tuple(kept)


def keep_recording(
    out: Path, time: np.ndarray, series: dict[str, np.ndarray], config: dict[str, Any], error: str
) -> list[Path]:
    """What a run recorded, kept in ``out`` when its result could not be made: the sample
    times [s] and every series (``series.npz``, NumPy's format: ``time`` and one array per
    series), the run's config (``config.json``) and the error (``error.txt``)."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "series.npz", out / "config.json", out / "error.txt"]
    arrays: dict[str, Any] = {"time": time, **series}
    np.savez(paths[0], **arrays)
    paths[1].write_text(json.dumps(jsonable(config), indent=2) + "\n")
    paths[2].write_text(error)
    return paths


def check_writable(out: Path) -> None:
    """Make the output folder ``out`` and check that it takes a file, before a run: a
    :class:`~lagless.errors.ConfigError` line naming ``--out`` if not."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".lagless-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"cannot write to --out {out}: {exc.strerror or exc}") from None
