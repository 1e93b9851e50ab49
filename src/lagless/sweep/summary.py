"""The terminal tables of ``lagless report``: each cell's runs, and each line's stable region."""

from __future__ import annotations

import math

from rich.console import Console
from rich.table import Table

from lagless.sweep.report import SweepReport
from lagless.tables import print_table

__all__ = ["print_summary"]


def _percent(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{100 * value:.0f} %"


def print_summary(console: Console, report: SweepReport) -> None:
    """Print the cells (runs, errors, share of stable seeds, catch rate) and, with a
    ``stable`` metric, the largest delay of each line's stable region."""
    table = Table(title="sweep, per cell")
    for column in ("line", report.x_label, "runs", "errors", "stable", "catch rate (95 %)"):
        table.add_column(column)
    for p in report.points:
        share = report.stable_share.get((p.line, p.x))
        rate = report.catch_rate.get((p.line, p.x))
        table.add_row(
            p.line,
            f"{p.x:g}",
            str(len(p.rows)),
            str(p.errors),
            "-" if share is None else _percent(share),
            "-" if rate is None else f"{_percent(rate.value)} ({_percent(rate.low)}-{_percent(rate.high)})",
        )
    print_table(console, table)
    if report.stable_up_to:
        region = Table(title="stable region: every seed stable up to")
        region.add_column("line")
        region.add_column(report.x_label)
        for line, largest in report.stable_up_to.items():
            region.add_row(line, "not at the smallest" if largest is None else f"{largest:g}")
        print_table(console, region)
