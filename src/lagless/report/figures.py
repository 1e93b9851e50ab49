"""PNG figures of a run, and of several runs overlaid, drawn with Matplotlib's Agg canvas.

A figure has one subplot per :class:`Panel`, stacked vertically on a shared time axis [s].
A panel's series reference is ``"name"`` (a 1-D series, or every column of a 2-D series,
labelled ``name[0]``, ``name[1]``, ...) or ``"name[k]"`` (column ``k`` of a 2-D series).
Only the object-oriented :class:`~matplotlib.figure.Figure` API is used, so drawing needs
no display and touches no global pyplot state.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from lagless.errors import ConfigError
from lagless.results import FigureSpec, Panel, RunResult, XYFigure

__all__ = ["plot_comparison", "plot_figures"]

DPI = 120
"""The resolution of written PNGs [dots per inch]."""

_WIDTH = 8.0
_PANEL_HEIGHT = 2.4
_TITLE_HEIGHT = 0.6
_LINESTYLES = ("-", "--", ":", "-.")
_COLUMN_REF = re.compile(r"^(?P<name>.+)\[(?P<index>\d+)\]$")

Line = tuple[str, np.ndarray]
"""A curve to draw: its label and its values, shape (N,)."""


def plot_figures(result: RunResult, out_dir: str | Path) -> list[Path]:
    """Draw each of ``result.figures`` as ``<name>.png`` in ``out_dir``.

    Returns the written paths in the order of ``result.figures``. Every figure is checked
    before any is drawn: an unknown series raises :class:`ConfigError` naming the available
    ones, and nothing is written.
    """
    out = Path(out_dir)
    for spec in result.figures:
        if isinstance(spec, XYFigure):
            for _, x_ref, y_ref in spec.curves:
                _resolve_ref(result, x_ref, f"figure {spec.name!r}")
                _resolve_ref(result, y_ref, f"figure {spec.name!r}")
    resolved = [
        (spec, _resolve_figure(result, spec)) for spec in result.figures if isinstance(spec, FigureSpec)
    ]
    out.mkdir(parents=True, exist_ok=True)
    by_name = {
        spec.name: _plot_xy(result, spec, out) for spec in result.figures if isinstance(spec, XYFigure)
    }
    for spec, panels in resolved:
        figure, axes = _new_figure(len(spec.panels), spec.title)
        for ax, panel, lines in zip(axes, spec.panels, panels, strict=True):
            for label, values in lines:
                ax.plot(result.time, values, label=label, linewidth=1.0)
            _finish_axes(ax, panel.ylabel)
        path = out / f"{spec.name}.png"
        _save(figure, path)
        by_name[spec.name] = path
    return [by_name[spec.name] for spec in result.figures]


def _plot_xy(result: RunResult, spec: XYFigure, out: Path) -> Path:
    """Draw one :class:`XYFigure` as ``<name>.png`` in ``out``."""
    figure = Figure(figsize=(_WIDTH, _WIDTH * 0.75), dpi=DPI)
    FigureCanvasAgg(figure)
    ax = figure.subplots()
    for label, xs, ys in spec.static:
        ax.plot(xs, ys, color="0.5", linewidth=2.0, label=label)
    for label, x_ref, y_ref in spec.curves:
        (_, x), *_ = _resolve_ref(result, x_ref, f"figure {spec.name!r}")
        (_, y), *_ = _resolve_ref(result, y_ref, f"figure {spec.name!r}")
        ax.plot(x, y, linewidth=1.0, label=label)
    if spec.equal_aspect:
        ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(spec.xlabel)
    figure.suptitle(spec.title)
    _finish_axes(ax, spec.ylabel)
    path = out / f"{spec.name}.png"
    _save(figure, path)
    return path


def plot_comparison(
    results: Sequence[RunResult],
    labels: Sequence[str],
    panels: Sequence[Panel],
    path: str | Path,
    title: str,
) -> Path:
    """Overlay the series of ``panels`` from several runs in one PNG at ``path``.

    Each run has its own colour and is labelled with its entry of ``labels``; within a
    panel, the different series (or columns) of one run differ by line style. Returns
    ``path``. Raises :class:`ConfigError` where ``results`` is empty, ``labels`` does not
    match it one to one, ``panels`` is empty, or a run lacks a series.
    """
    if not results:
        raise ConfigError("plot_comparison needs at least one run")
    if len(labels) != len(results):
        raise ConfigError(f"got {len(labels)} labels for {len(results)} runs")
    if not panels:
        raise ConfigError("plot_comparison needs at least one panel")
    resolved = [
        [_resolve_panel(result, panel, f"comparison {title!r}") for panel in panels] for result in results
    ]
    figure, axes = _new_figure(len(panels), title)
    for p, (ax, panel) in enumerate(zip(axes, panels, strict=True)):
        for r, (result, label) in enumerate(zip(results, labels, strict=True)):
            lines = resolved[r][p]
            for k, (name, values) in enumerate(lines):
                ax.plot(
                    result.time,
                    values,
                    color=f"C{r % 10}",
                    linestyle=_LINESTYLES[k % len(_LINESTYLES)],
                    linewidth=1.0,
                    label=label if len(lines) == 1 else f"{label}: {name}",
                )
        _finish_axes(ax, panel.ylabel)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _save(figure, path)
    return path


def _resolve_figure(result: RunResult, spec: FigureSpec) -> list[list[Line]]:  # time panels only
    """The curves of each panel of ``spec``."""
    if not spec.panels:
        raise ConfigError(f"figure {spec.name!r} has no panels")
    return [_resolve_panel(result, panel, f"figure {spec.name!r}") for panel in spec.panels]


def _resolve_panel(result: RunResult, panel: Panel, where: str) -> list[Line]:
    """The curves that ``panel`` draws from ``result``, each with its legend label."""
    lines: list[Line] = []
    for ref in panel.series:
        lines.extend(_resolve_ref(result, ref, where))
    return lines


def _resolve_ref(result: RunResult, ref: str, where: str) -> list[Line]:
    """The curves of one series reference: ``"name"`` or ``"name[k]"``."""
    column: int | None = None
    name = ref
    if ref not in result.series:
        match = _COLUMN_REF.match(ref)
        if match is not None and match["name"] in result.series:
            name, column = match["name"], int(match["index"])
        else:
            available = ", ".join(sorted(result.series)) or "none"
            raise ConfigError(f"{where}: unknown series {ref!r}; available: {available}")
    values = np.asarray(result.series[name])
    if values.ndim == 1:
        if column is not None:
            raise ConfigError(f"{where}: {ref!r} picks a column of 1-D series {name!r}")
        return [(name, values)]
    if values.ndim != 2:
        raise ConfigError(f"{where}: series {name!r} has shape {values.shape}, not (N,) or (N, k)")
    if column is None:
        return [(f"{name}[{k}]", values[:, k]) for k in range(values.shape[1])]
    if column >= values.shape[1]:
        raise ConfigError(f"{where}: {ref!r} is out of range; {name!r} has {values.shape[1]} columns")
    return [(ref, values[:, column])]


def _new_figure(n_panels: int, title: str) -> tuple[Figure, list[Axes]]:
    """A figure with ``n_panels`` stacked axes sharing the time axis."""
    height = _TITLE_HEIGHT + _PANEL_HEIGHT * n_panels
    figure = Figure(figsize=(_WIDTH, height), dpi=DPI)
    FigureCanvasAgg(figure)
    grid = figure.subplots(n_panels, 1, sharex=True, squeeze=False)
    axes: list[Axes] = list(grid[:, 0])
    figure.suptitle(title)
    axes[-1].set_xlabel("time [s]")
    return figure, axes


def _finish_axes(ax: Axes, ylabel: str) -> None:
    """Label, grid and (where anything is drawn) a legend for one panel."""
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize="small", framealpha=0.8)


def _save(figure: Figure, path: Path) -> None:
    """Lay out ``figure`` tightly, write it as PNG to ``path``, and release it."""
    figure.tight_layout()
    figure.savefig(path, format="png", dpi=DPI)
    figure.clear()
