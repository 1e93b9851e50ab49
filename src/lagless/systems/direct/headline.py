"""The headline of ``make demo``: every coupling of ``direct`` on the same wall at a 0.5 s and a
1 s round trip, in one figure and one line per coupling (and the one-port controller's
published damper beside its bounded default).

Each run is ``direct``'s default (seed 0, 8 s: the scripted operator approaches, presses,
holds and withdraws) with only ``coupling`` and ``delay`` set (and, for the published
one-port controller, ``tdpa.stable_damper=false``). The figure's rows are the delays; its
columns the handle's depth beyond the wall face, the force the operator felt and the energy
the operator's port generated, the running maximum of ``−E(t)``: above zero only where the
loop gave out energy it never took in, so that a rising line is an unstable loop.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from rich.console import Console

from lagless.config import apply_overrides
from lagless.progress import task_counter
from lagless.results import MetricValue, RunResult
from lagless.run import run_plan
from lagless.systems.direct.scenario import DirectConfig, direct_plan
from lagless.systems.direct.world import WallParams

__all__ = [
    "DELAYS",
    "LABELS",
    "VARIANTS",
    "headline_line",
    "headline_runs",
    "plot_headline",
    "run_demo",
    "write_headline_table",
]

DELAYS = (0.5, 1.0)
"""The round trips of the headline [s]."""

VARIANTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "direct": ("direct", ()),
    "wave": ("wave", ()),
    "tdpa1": ("tdpa1", ()),
    "tdpa1_published": ("tdpa1", ("tdpa.stable_damper=false",)),
    "tdpa2": ("tdpa2", ()),
    "deadband": ("deadband", ()),
    "mmt": ("mmt", ()),
}
"""The headline's runs by name: each coupling at its defaults, and the one-port controller
with its published, unbounded damper too (passive, but it chatters at the device's peak):
name → (coupling, further settings)."""

LABELS = {
    "direct": "direct position-force",
    "wave": "wave variables",
    "tdpa1": "TDPA, one-port",
    "tdpa1_published": "TDPA, one-port, published",
    "tdpa2": "TDPA, two-port",
    "deadband": "perceptual deadband",
    "mmt": "model mediation",
}
"""Each variant's name in words."""

_COLUMNS = (
    "stable",
    "energy_generated_J",
    "felt_stiffness_N_per_m",
    "force_error_rms_N",
    "position_drift_m",
    "max_contact_force_N",
    "packet_rate_forward_hz",
    "packet_rate_backward_hz",
)


def headline_runs(
    variants: tuple[str, ...] = tuple(VARIANTS),
    delays: tuple[float, ...] = DELAYS,
    seed: int = 0,
    on_run: Callable[[str, float], None] | None = None,
) -> Iterator[tuple[str, float, RunResult]]:
    """Run ``direct`` once per variant (:data:`VARIANTS`) and delay [s], yielding each
    (variant, delay, result) as it ends; ``on_run(variant, delay)`` is called before each."""
    plan = direct_plan()
    for variant in variants:
        coupling, settings = VARIANTS[variant]
        for delay in delays:
            if on_run is not None:
                on_run(variant, delay)
            overrides = [f"coupling={coupling}", f"delay={delay:g}", *settings]
            yield variant, delay, run_plan(plan, apply_overrides(DirectConfig(), overrides), seed=seed)


def _cell(metrics: dict[str, MetricValue]) -> str:
    """One run's key figures in words."""
    if not metrics["stable"]:
        return f"UNSTABLE ({_float(metrics['energy_generated_J']):.3g} J generated)"
    felt = metrics["felt_stiffness_N_per_m"]
    if _float(metrics["max_contact_force_N"]) < 0.1:
        wall = "the robot never touched the wall"  # what is felt is the coupling's own force
    elif felt is None:
        wall = "no contact felt"
    else:
        wall = f"wall felt {_float(felt):.0f} N/m"
    return (
        f"stable, {wall}, force error {_float(metrics['force_error_rms_N']):.2f} N, "
        f"drift {1000.0 * _float(metrics['position_drift_m']):.1f} mm, "
        f"{_float(metrics['packet_rate_forward_hz']):.0f}/{_float(metrics['packet_rate_backward_hz']):.0f} "
        "packets/s"
    )


def _float(value: MetricValue) -> float:
    if not isinstance(value, int | float):
        raise TypeError(f"expected a number, got {value!r}")
    return float(value)


def headline_line(variant: str, cells: dict[float, dict[str, MetricValue]]) -> str:
    """One variant's line: its key figures at each delay."""
    parts = [f"{delay:g} s: {_cell(metrics)}" for delay, metrics in sorted(cells.items())]
    return f"{LABELS[variant]:<26} " + " | ".join(parts)


def write_headline_table(rows: list[tuple[str, float, dict[str, MetricValue]]], path: Path) -> Path:
    """The key metrics of each run, one CSV row per variant and delay."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["variant", "delay_s", *_COLUMNS])
        for variant, delay, metrics in rows:
            writer.writerow([variant, delay, *(metrics[name] for name in _COLUMNS)])
    return path


def plot_headline(results: list[tuple[str, float, RunResult]], path: Path) -> Path:
    """The headline figure: a row per delay; the handle's depth beyond the wall face [mm], the
    force felt along the wall's normal [N] and the energy generated at the operator's port [J],
    one line per variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    delays = sorted({delay for _, delay, _ in results})
    fig, axes = plt.subplots(len(delays), 3, figsize=(15, 4.2 * len(delays)), squeeze=False, sharex=True)
    colours = dict(zip(VARIANTS, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    defaults = DirectConfig()
    face = defaults.wall_distance - WallParams().tool_radius  # where the tool's centre meets it
    normal = np.asarray(defaults.task.normal)  # into the wall; not a parameter, so every run's
    for variant, delay, result in results:
        row = axes[delays.index(delay)]
        depth = 1000.0 * (result.series["operator_position"] @ normal - face)
        felt = -(result.series["display_force"] @ normal)
        generated = np.maximum.accumulate(-result.series["operator_energy"]).clip(min=0.0)
        published = variant.endswith("_published")  # drawn faint and behind: it chatters
        style = {"color": colours[variant], "label": LABELS[variant], "linewidth": 0.6 if published else 1.2}
        style |= {"linestyle": "--", "alpha": 0.35, "zorder": 1} if published else {"zorder": 2}
        row[0].plot(result.time, depth, **style)
        row[1].plot(result.time, felt, **style)
        row[2].plot(result.time, generated, **style)
    for row, delay in zip(axes, delays, strict=True):
        row[0].set_ylabel(f"{delay:g} s round trip\nhandle beyond the wall face [mm]")
        row[0].axhline(0.0, color="black", linewidth=0.6)
        row[1].set_ylabel("force felt, into the wall's normal [N]")
        row[2].set_ylabel("energy generated at the operator's port [J]")
        row[2].set_yscale("symlog", linthresh=0.01)
        row[2].set_ylim(bottom=0.0)
        for ax in row:
            ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes[0][0].legend(loc="upper left", fontsize=8)
    axes[0][1].set_title("The same wall and operator, each coupling (seed 0)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_demo(console: Console, out: Path) -> None:
    """``lagless demo``: every variant at each of :data:`DELAYS`, a progress bar while they
    run, one line per variant on ``console`` as its runs end, each run saved under ``out``,
    then ``headline.csv`` and ``headline.png`` there."""
    console.print(
        f"direct's wall, every coupling at {' s and '.join(f'{d:g}' for d in DELAYS)} s round trip "
        "(seed 0, 8 s each):",
        highlight=False,
    )
    results: list[tuple[str, float, RunResult]] = []
    cells: dict[str, dict[float, dict[str, MetricValue]]] = {}
    with task_counter("demo runs", len(VARIANTS) * len(DELAYS)) as update:
        for variant, delay, result in headline_runs():
            result.save(out / f"{variant}_delay_{delay:g}s")
            results.append((variant, delay, result))
            update(len(results))
            cells.setdefault(variant, {})[delay] = result.metrics
            if len(cells[variant]) == len(DELAYS):
                console.print(headline_line(variant, cells[variant]), highlight=False)
    rows = [(variant, delay, result.metrics) for variant, delay, result in results]
    table = write_headline_table(rows, out / "headline.csv")
    figure = plot_headline(results, out / "headline.png")
    console.print(f"figure: {figure}; table: {table}; each run's folder is in {out}", highlight=False)
