"""The real-time factor of ``xu_exploration`` (the point-cloud MMT paper), against its target."""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from lagless.bench.timing import real_time_factor
from lagless.config import apply_overrides
from lagless.scenarios import get_scenario
from lagless.tables import print_table

__all__ = ["print_xu", "xu_runs"]

_TARGET = 3.0  # real-time factor


def xu_runs(repeat: int) -> dict[str, Any]:
    """The real-time factor of whole default runs (without the wave comparator), median of
    ``min(repeat, 3)`` runs after a warm-up of 2 s."""
    scenario = get_scenario("xu_exploration")
    config = apply_overrides(scenario.default_config(), ["wave_comparison=false"])
    scenario.run(apply_overrides(config, ["duration=2"]), seed=0)  # warm-up, not counted
    runs = max(1, min(repeat, 3))
    factors = [real_time_factor(scenario.run(config, seed=i)) for i in range(runs)]
    median = float(np.median(factors))
    return {
        "sim_seconds_per_run": config.duration,
        "runs": runs,
        "real_time_factor_median": median,
        "real_time_factor_min": float(np.min(factors)),
        "target": {
            "figure": "real_time_factor_median",
            "op": ">=",
            "value": _TARGET,
            "met": median >= _TARGET,
        },
    }


def print_xu(console: Console, result: dict[str, Any]) -> None:
    """The row of :func:`xu_runs` as a table."""
    table = Table(title="point-cloud MMT (xu_exploration)")
    for column in ("what", "median", "min", "target", "meets target"):
        table.add_column(column, justify="left" if column == "what" else "right")
    table.add_row(
        f"RTF, {result['runs']} runs of {result['sim_seconds_per_run']:g} s",
        f"{result['real_time_factor_median']:.2f}",
        f"{result['real_time_factor_min']:.2f}",
        f"≥ {_TARGET:g}",
        "yes" if result["target"]["met"] else "no",
    )
    print_table(console, table)
