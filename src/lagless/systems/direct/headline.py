"""The headline of ``make demo``: every coupling of ``direct`` on the same wall at a 0.5 s and a
1 s round trip, in one figure and one line per coupling.

Each run is ``direct``'s default (seed 0, 8 s: the scripted operator approaches, presses,
holds and withdraws) with only ``coupling`` and ``delay`` set. The figure's rows are the
delays; its columns the handle's depth beyond the wall face, the force the operator felt and
the energy the operator's port generated (the observer's deficit, above zero only where the
loop put out energy it never took in, so that a rising line is an unstable loop).
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from lagless.config import apply_overrides
from lagless.results import MetricValue, RunResult
from lagless.run import run_plan
from lagless.systems.direct.scenario import COUPLINGS, DirectConfig, direct_plan
from lagless.systems.direct.world import WallParams

__all__ = ["DELAYS", "LABELS", "headline_line", "headline_runs", "plot_headline", "write_headline_table"]

DELAYS = (0.5, 1.0)
"""The round trips of the headline [s]."""

LABELS = {
    "direct": "direct position-force",
    "wave": "wave variables",
    "tdpa1": "TDPA, one-port",
    "tdpa2": "TDPA, two-port",
    "deadband": "perceptual deadband",
    "mmt": "model mediation",
}
"""Each coupling's name in words."""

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
    couplings: tuple[str, ...] = COUPLINGS,
    delays: tuple[float, ...] = DELAYS,
    seed: int = 0,
    on_run: Callable[[str, float], None] | None = None,
) -> Iterator[tuple[str, float, RunResult]]:
    """Run ``direct`` once per coupling and delay [s], yielding each result as it ends;
    ``on_run(coupling, delay)`` is called before each run."""
    plan = direct_plan()
    for coupling in couplings:
        for delay in delays:
            if on_run is not None:
                on_run(coupling, delay)
            config = apply_overrides(DirectConfig(), [f"coupling={coupling}", f"delay={delay:g}"])
            yield coupling, delay, run_plan(plan, config, seed=seed)


def _cell(metrics: dict[str, MetricValue]) -> str:
    """One run's key figures in words."""
    if not metrics["stable"]:
        return f"UNSTABLE ({_float(metrics['energy_generated_J']):.3g} J generated)"
    felt = metrics["felt_stiffness_N_per_m"]
    wall = f"wall felt {_float(felt):.0f} N/m" if felt is not None else "no contact felt"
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


def headline_line(coupling: str, cells: dict[float, dict[str, MetricValue]]) -> str:
    """One coupling's line: its key figures at each delay."""
    parts = [f"{delay:g} s: {_cell(metrics)}" for delay, metrics in sorted(cells.items())]
    return f"{LABELS[coupling]:<22} " + " | ".join(parts)


def write_headline_table(rows: list[tuple[str, float, dict[str, MetricValue]]], path: Path) -> Path:
    """The key metrics of each run, one CSV row per coupling and delay."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["coupling", "delay_s", *_COLUMNS])
        for coupling, delay, metrics in rows:
            writer.writerow([coupling, delay, *(metrics[name] for name in _COLUMNS)])
    return path


def plot_headline(results: list[tuple[str, float, RunResult]], path: Path) -> Path:
    """The headline figure: a row per delay; the handle's depth beyond the wall face [mm], the
    force felt along the wall's normal [N] and the energy generated at the operator's port [J],
    one line per coupling."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    delays = sorted({delay for _, delay, _ in results})
    fig, axes = plt.subplots(len(delays), 3, figsize=(15, 4.2 * len(delays)), squeeze=False, sharex=True)
    colours = dict(zip(COUPLINGS, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    defaults = DirectConfig()
    face = defaults.wall_distance - WallParams().tool_radius  # where the tool's centre meets it
    normal = np.asarray(defaults.task.normal)  # into the wall; not a parameter, so every run's
    for coupling, delay, result in results:
        row = axes[delays.index(delay)]
        depth = 1000.0 * (result.series["operator_position"] @ normal - face)
        felt = -(result.series["display_force"] @ normal)
        generated = np.maximum.accumulate(-result.series["operator_energy"]).clip(min=0.0)
        style = {"color": colours[coupling], "label": LABELS[coupling], "linewidth": 1.2}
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
