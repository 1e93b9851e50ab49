"""The real-time factor of one ``catching`` trial (the space paper), against its target of 20,
beside the same trial with both sites in one process (``link.split_sites=false``) and with
the paper's propagation loop (``link.propagation=paper_loop``: T_d / T_s Ralston steps every
2 ms sample), and where the time of a tick goes.

One trial at 1 s round trip with the full prediction: the pod is pushed at 0.5 s and caught
about 3 s later (seeds 0, 1, ...: trials of 3.7-8.2 s). The component costs come from one
profiled trial (µs per 1 ms tick, the scheduler's per-call timing averaged over the trial's
ticks), per site: split, the two sites run at once, each in its own process.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from lagless.bench.timing import real_time_factor
from lagless.config import apply_overrides
from lagless.scenarios import get_scenario
from lagless.systems.space.trial import OPERATOR_SITE, ROBOT_SITE
from lagless.tables import print_table

__all__ = ["catching_runs", "print_catching"]

_TARGET = 20.0  # real-time factor
_SETTINGS = ["delay=1", "mode=full", "trials=1"]


def catching_runs(repeat: int) -> dict[str, Any]:
    """The real-time factor of ``min(repeat, 3)`` single trials (seeds 0, 1, ...) with the
    incremental propagator, one with the paper's loop, and a profiled trial's tick costs."""
    scenario = get_scenario("catching")
    config = apply_overrides(scenario.default_config(), _SETTINGS)
    scenario.run(apply_overrides(config, ["duration=1"]), seed=0)  # warm-up, not counted
    runs = max(1, repeat)
    factors = [real_time_factor(scenario.run(config, seed=i)) for i in range(runs)]
    one_process = apply_overrides(config, ["link.split_sites=false"])
    unsplit = [real_time_factor(scenario.run(one_process, seed=i)) for i in range(runs)]
    paper = real_time_factor(scenario.run(apply_overrides(config, ["link.propagation=paper_loop"]), seed=0))
    profiled = scenario.run(config, seed=0, profile=True)
    timing = profiled.timing
    costs: dict[str, float] = {}
    if timing is not None and timing.ticks:
        costs = {name: float(c.sum() / timing.ticks * 1e6) for name, c in timing.component_cost_s.items()}
    median = float(np.median(factors))
    return {
        "settings": " ".join(_SETTINGS),
        "sim_seconds_per_run": float(profiled.metrics["sim_time_s"]),  # type: ignore[arg-type]
        "runs": runs,
        "real_time_factor_median": median,
        "real_time_factor_min": float(np.min(factors)),
        "real_time_factor_one_process_median": float(np.median(unsplit)),
        "real_time_factor_one_process_min": float(np.min(unsplit)),
        "real_time_factor_paper_loop": paper,
        "tick_cost_us": costs,
        "target": {
            "figure": "real_time_factor_median",
            "op": ">=",
            "value": _TARGET,
            "met": median >= _TARGET,
        },
    }


def print_catching(console: Console, result: dict[str, Any]) -> None:
    """The rows of :func:`catching_runs` as a table."""
    costs = result["tick_cost_us"]
    sites = []
    for site, names in (("operator's site", OPERATOR_SITE), ("robot site", ROBOT_SITE)):
        mine = {name: us for name, us in costs.items() if name in names}
        parts = ", ".join(f"{n} {us:.0f}" for n, us in sorted(mine.items(), key=lambda kv: -kv[1]) if us >= 1)
        sites.append(f"{site} {sum(mine.values()):.0f} ({parts})")
    table = Table(
        title="catching trial (space paper)",
        caption=f"{result['settings']}; µs per 1 ms tick, each site in its own process: {'; '.join(sites)}",
    )
    for column in ("what", "median", "min", "target", "meets target"):
        table.add_column(column, justify="left" if column == "what" else "right")
    table.add_row(
        f"RTF, {result['runs']} trials, the sites split over two processes",
        f"{result['real_time_factor_median']:.2f}",
        f"{result['real_time_factor_min']:.2f}",
        f"≥ {_TARGET:g}",
        "yes" if result["target"]["met"] else "no",
    )
    table.add_row(
        "RTF, both sites in one process (link.split_sites=false)",
        f"{result['real_time_factor_one_process_median']:.2f}",
        f"{result['real_time_factor_one_process_min']:.2f}",
        "",
        "",
    )
    table.add_row(
        "RTF, the paper's loop (T_d / T_s steps a sample)",
        f"{result['real_time_factor_paper_loop']:.2f}",
        "",
        "",
        "",
    )
    print_table(console, table)
