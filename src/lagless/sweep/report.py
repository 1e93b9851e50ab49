"""``lagless report DIR``: a sweep's figures and summary, from its tables.

A figure's x axis is the ``delay`` swept (or else the first numeric key of the grid), and it
has one line per value of the other grid keys (e.g. per coupling). The values over the seeds
of one point are the runs of one cell (for a scenario of trials, each seed's trials put
together first: ``cells.parquet``). Into ``DIR/figures``:

- ``metric-NAME.png``: every numeric metric (the timing ones aside), the mean over the seeds
  with its 95 % Student t interval (:func:`~lagless.sweep.stats.mean_interval`);
- ``stability.png``: the share of seeds whose run is ``stable``, per line and delay, as a
  heat strip; the **stable region** of a line is the delays from the smallest up to the one
  before the first at which any seed is unstable (:func:`stable_region`);
- ``packet_rates.png``: the forward and backward packet rates against the delay;
- ``catch_rate.png`` (a sweep of ``catching``): catches over trials (catches and misses),
  pooled over the seeds, with the Wilson 95 % score interval
  (:func:`~lagless.sweep.stats.wilson_interval`).

Rows with an error are left out (the summary counts them).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from lagless.config import describe
from lagless.errors import ConfigError
from lagless.scenarios import NONDETERMINISTIC_METRICS, get_scenario
from lagless.sweep.grid import SweepSpec
from lagless.sweep.labels import metric_words, parameter_words
from lagless.sweep.stats import Interval, mean_interval, wilson_interval
from lagless.sweep.table import read_table

__all__ = ["Point", "SweepReport", "make_report", "stable_region"]

_DPI = 120
_NOT_METRICS = {"scenario", "cell", "seed", "trial", "trials_done", "digest", "error", "wall_time_s"}
_TIMING = NONDETERMINISTIC_METRICS | {f"metric.{name}" for name in NONDETERMINISTIC_METRICS}


class Point(NamedTuple):
    """One cell of a figure: its line's label, its x, the seeds' runs without error, and the
    ones with."""

    line: str
    x: float
    rows: list[dict[str, Any]]
    errors: int


class SweepReport(NamedTuple):
    """What :func:`make_report` drew and found: the figures; per cell (line, x): runs, errors,
    share of stable seeds (None without a ``stable`` metric), catch rate (None unless
    ``catching``); per line, the stable region's largest delay (None: not stable at the
    smallest)."""

    figures: list[Path]
    x_label: str
    points: list[Point]
    stable_share: dict[tuple[str, float], float]
    catch_rate: dict[tuple[str, float], Interval]
    stable_up_to: dict[str, float | None]


def stable_region(shares: dict[float, float]) -> float | None:
    """The largest x such that every seed is stable at it and at every smaller x (None when
    a seed is unstable at the smallest)."""
    largest = None
    for x in sorted(shares):
        if shares[x] < 1.0:
            break
        largest = x
    return largest


def _numeric(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _points(spec: SweepSpec, rows: list[dict[str, Any]], x_key: str, config: object) -> list[Point]:
    line_keys = [key for key in spec.grid if key != x_key]
    groups: dict[tuple[str, float], Point] = {}
    for row in rows:
        label = ", ".join(f"{parameter_words(config, k)}: {row[k]}" for k in line_keys) or "all"
        point = groups.setdefault((label, float(row[x_key])), Point(label, float(row[x_key]), [], 0))
        if row["error"]:
            groups[(label, point.x)] = point._replace(errors=point.errors + 1)
        else:
            point.rows.append(row)
    order = list(dict.fromkeys(label for label, _ in groups))
    return sorted(groups.values(), key=lambda p: (order.index(p.line), p.x))


def _lines(points: Sequence[Point]) -> dict[str, list[Point]]:
    lines: dict[str, list[Point]] = {}
    for point in points:
        lines.setdefault(point.line, []).append(point)
    return lines


def _draw(
    path: Path,
    title: str,
    x_label: str,
    panels: Sequence[tuple[str, Callable[[Point], Interval]]],
    points: Sequence[Point],
) -> Path:
    """One figure of ``panels`` (y label, a point's estimate), a line with error bars per line."""
    figure = Figure(figsize=(7.0, 3.2 * len(panels) + 0.8), dpi=_DPI)
    FigureCanvasAgg(figure)
    axes: list[Axes] = [figure.add_subplot(len(panels), 1, k + 1) for k in range(len(panels))]
    for ax, (y_label, estimate) in zip(axes, panels, strict=True):
        for label, line in _lines(points).items():
            found = [(p.x, estimate(p)) for p in line if p.rows]
            xs = [x for x, _ in found]
            values = [e.value for _, e in found]
            below = [e.value - e.low if math.isfinite(e.low) else 0.0 for _, e in found]
            above = [e.high - e.value if math.isfinite(e.high) else 0.0 for _, e in found]
            ax.errorbar(xs, values, yerr=[below, above], marker="o", capsize=3, label=label)
        ax.set_ylabel(y_label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    axes[-1].set_xlabel(x_label)
    axes[0].set_title(title)
    figure.tight_layout()
    figure.savefig(path, format="png", dpi=_DPI)
    return path


def _mean_of(name: str) -> Callable[[Point], Interval]:
    return lambda p: mean_interval([float(r[name]) for r in p.rows if _numeric(r.get(name))])


def _catches(p: Point) -> Interval:
    caught = sum(int(r["catches"]) for r in p.rows)
    return wilson_interval(caught, caught + sum(int(r["misses"]) for r in p.rows))


def _stability_strip(path: Path, x_label: str, shares: dict[tuple[str, float], float]) -> Path:
    lines = list(dict.fromkeys(line for line, _ in shares))
    xs = sorted({x for _, x in shares})
    grid = [[shares.get((line, x), math.nan) for x in xs] for line in lines]
    figure = Figure(figsize=(1.2 + 0.9 * len(xs), 1.4 + 0.5 * len(lines)), dpi=_DPI)
    FigureCanvasAgg(figure)
    ax = figure.add_subplot(1, 1, 1)
    image = ax.imshow(grid, vmin=0.0, vmax=1.0, cmap="RdYlGn", aspect="auto")
    for i, row in enumerate(grid):
        for j, share in enumerate(row):
            if math.isfinite(share):
                ax.text(j, i, f"{100 * share:.0f} %", ha="center", va="center", fontsize="small")
    ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
    ax.set_yticks(range(len(lines)), lines)
    ax.set_xlabel(x_label)
    ax.set_title("share of seeds whose run is stable")
    figure.colorbar(image, ax=ax, label="stable seeds [-]")
    figure.tight_layout()
    figure.savefig(path, format="png", dpi=_DPI)
    return path


def _x_key(spec: SweepSpec) -> str:
    if "delay" in spec.grid:
        return "delay"
    for key, values in spec.grid.items():
        try:
            [float(v) for v in values]
        except ValueError:
            continue
        return key
    raise ConfigError("lagless report draws against a numeric grid key (such as delay); this sweep has none")


def make_report(folder: Path) -> SweepReport:
    """Draw the figures of the sweep in ``folder`` into ``folder/figures`` (see the module
    docstring)."""
    try:
        spec = SweepSpec.from_json(json.loads((folder / "sweep.json").read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{folder} holds no sweep (its sweep.json: {exc})") from None
    cells = folder / "cells.parquet"
    rows = read_table(cells if cells.exists() else folder / "results.parquet")
    config = get_scenario(spec.scenario).default_config()
    x_key = _x_key(spec)
    x_label = parameter_words(config, x_key)
    points = _points(spec, rows, x_key, config)
    out = folder / "figures"
    out.mkdir(exist_ok=True)
    columns = list(dict.fromkeys(key for row in rows for key in row))
    parameters = {info.name for info in describe(config)}
    metrics = [
        c
        for c in columns
        if c not in _NOT_METRICS
        and c not in _TIMING
        and c not in parameters
        and any(_numeric(r.get(c)) for r in rows if not r["error"])
        and not any(isinstance(r.get(c), bool) for r in rows)
    ]
    figures = [
        _draw(
            out / f"metric-{name.replace('.', '-')}.png",
            f"{metric_words(name)}: mean over the seeds, 95 % Student t interval",
            x_label,
            [(metric_words(name), _mean_of(name))],
            points,
        )
        for name in metrics
    ]
    rates = [name for name in ("packet_rate_forward_hz", "packet_rate_backward_hz") if name in metrics]
    if rates:
        panels = [(metric_words(name), _mean_of(name)) for name in rates]
        figures.append(_draw(out / "packet_rates.png", "packets per second", x_label, panels, points))
    stable_share: dict[tuple[str, float], float] = {}
    stable_up_to: dict[str, float | None] = {}
    if "stable" in columns:
        for p in points:
            if p.rows:
                stable_share[(p.line, p.x)] = sum(bool(r["stable"]) for r in p.rows) / len(p.rows)
        for line in dict.fromkeys(line for line, _ in stable_share):
            stable_up_to[line] = stable_region(
                {x: s for (name, x), s in stable_share.items() if name == line}
            )
        figures.append(_stability_strip(out / "stability.png", x_label, stable_share))
    catch_rate: dict[tuple[str, float], Interval] = {}
    if {"catches", "misses"} <= set(columns):
        catch_rate = {(p.line, p.x): _catches(p) for p in points if p.rows}
        panels = [("catch rate [-]", _catches)]
        figures.append(
            _draw(out / "catch_rate.png", "catches per trial (Wilson 95 % interval)", x_label, panels, points)
        )
    return SweepReport(figures, x_label, points, stable_share, catch_rate, stable_up_to)
