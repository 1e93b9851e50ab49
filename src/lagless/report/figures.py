"""PNG figures of a run, and of several runs overlaid, drawn with Matplotlib's Agg canvas.

A figure has one subplot per :class:`Panel`, stacked vertically on a shared time axis [s].
A panel's series reference is ``"name"`` (a 1-D series, or every column of a 2-D series)
or ``"name[k]"`` (column ``k`` of a 2-D series). Each drawn line is named in the legend by
the panel's ``labels`` (one per line, in words); a panel without them falls back to words
made from the key (:func:`series_words`: ``operator_position[0]`` is "operator position, x").
An :class:`XYFigure` draws series against each other (a path seen from above or from the
side), its curves named by their own labels. Only the object-oriented
:class:`~matplotlib.figure.Figure` API is used, so drawing needs no display and touches no
global pyplot state.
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

__all__ = ["figure_labels", "line_labels", "plot_comparison", "plot_figures", "series_words"]

DPI = 120
"""The resolution of written PNGs [dots per inch]."""

_WIDTH = 8.0
_PANEL_HEIGHT = 2.4
_TITLE_HEIGHT = 0.6
_LINESTYLES = ("-", "--", ":", "-.")
_COLUMN_REF = re.compile(r"^(?P<name>.+)\[(?P<index>\d+)\]$")
_AXES = {2: ("x", "y"), 3: ("x", "y", "z")}

Line = tuple[str, np.ndarray]
"""A curve to draw: its label and its values, shape (N,)."""


def plot_figures(result: RunResult, out_dir: str | Path) -> list[Path]:
    """Draw each of ``result.figures`` as ``<name>.png`` in ``out_dir``.

    Returns the written paths in the order of ``result.figures``. Every figure is checked
    before any is drawn: an unknown series raises :class:`ConfigError` naming the available
    ones, as does a panel whose ``labels`` do not name its lines one to one, and nothing is
    written.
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
    panel, the different series (or columns) of one run differ by line style and are
    labelled ``"label: line"`` with the panel's words for the line (:func:`line_labels`).
    Returns ``path``. Raises :class:`ConfigError` where ``results`` is empty, ``labels``
    does not match it one to one, ``panels`` is empty, a run lacks a series, or a panel's
    ``labels`` do not match its lines.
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
    if not panel.labels:
        return lines
    if len(panel.labels) != len(lines):
        raise ConfigError(
            f"{where}: panel {panel.ylabel!r} has {len(panel.labels)} labels for its {len(lines)} lines "
            f"({', '.join(panel.series)})"
        )
    return [(label, values) for label, (_, values) in zip(panel.labels, lines, strict=True)]


def line_labels(result: RunResult, panel: Panel, where: str = "panel") -> list[str]:
    """The legend labels of the lines ``panel`` draws from ``result``, in order: its
    ``labels``, or else words made from each series key (:func:`series_words`). Raises
    :class:`ConfigError` (prefixed with ``where``) for an unknown series or a count of
    ``labels`` that is not the count of lines."""
    return [label for label, _ in _resolve_panel(result, panel, where)]


def figure_labels(result: RunResult, spec: FigureSpec | XYFigure) -> list[str]:
    """Every legend label of ``spec`` drawn from ``result``, without drawing: each panel's
    :func:`line_labels`, or an :class:`XYFigure`'s static and curve labels. Raises
    :class:`ConfigError` where the figure could not be drawn."""
    where = f"figure {spec.name!r}"
    if isinstance(spec, XYFigure):
        for _, x_ref, y_ref in spec.curves:
            _resolve_ref(result, x_ref, where)
            _resolve_ref(result, y_ref, where)
        return [label for label, _, _ in spec.static] + [label for label, _, _ in spec.curves]
    return [label for lines in _resolve_figure(result, spec) for label, _ in lines]


def series_words(name: str, column: int | None = None, width: int = 1) -> str:
    """A series key in words: underscores become spaces, and column ``column`` of a series
    ``width`` wide is named x, y (, z) for a 2- or 3-wide series and "column k" otherwise;
    ``series_words("operator_position", 0, 3)`` is "operator position, x"."""
    words = " ".join(name.split("_")).strip() or name
    if column is None:
        return words
    axes = _AXES.get(width)
    part = axes[column] if axes is not None and column < len(axes) else f"column {column}"
    return f"{words}, {part}"


def _resolve_ref(result: RunResult, ref: str, where: str) -> list[Line]:
    """The curves of one series reference, ``"name"`` or ``"name[k]"``, each labelled in
    words (:func:`series_words`)."""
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
        return [(series_words(name), values)]
    if values.ndim != 2:
        raise ConfigError(f"{where}: series {name!r} has shape {values.shape}, not (N,) or (N, k)")
    width = values.shape[1]
    if column is None:
        return [(series_words(name, k, width), values[:, k]) for k in range(width)]
    if column >= width:
        raise ConfigError(f"{where}: {ref!r} is out of range; {name!r} has {width} columns")
    return [(series_words(name, column, width), values[:, column])]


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
    """Label, grid and (where anything is drawn) a legend for one panel, placed where it
    covers the least of the lines."""
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize="small", framealpha=0.8)


def _save(figure: Figure, path: Path) -> None:
    """Lay out ``figure`` tightly, write it as PNG to ``path``, and release it."""
    figure.tight_layout()
    figure.savefig(path, format="png", dpi=DPI)
    figure.clear()
