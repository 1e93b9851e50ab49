"""The first table's rows: the ``direct`` scenario's real-time factor and per-tick component
costs, our message codec beside pickle, and one packet through the simulated link.

The ``direct`` scenario runs at 0.5 s round-trip delay: a warm-up run (first-run costs:
caches, lazy imports) is not counted, then the median of ``repeat`` runs, then one profiled
run for the per-component costs.
"""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from lagless.bench.timing import percentiles, real_time_factor, time_calls
from lagless.config import apply_overrides
from lagless.link import SimulatedLink
from lagless.messages import OperatorCommand, decode, encode
from lagless.scenarios import get_scenario
from lagless.tables import print_table

__all__ = ["codec_rows", "direct_rows", "link_row", "print_direct"]


def direct_rows(duration: float, repeat: int) -> dict[str, Any]:
    """The ``direct`` scenario's real-time factor and whole-tick cost (key ``direct``), and the
    per-call cost of each of its components from one profiled run (key ``components``)."""
    scenario = get_scenario("direct")
    config = apply_overrides(scenario.default_config(), [f"duration={duration}", "delay=0.5"])
    scenario.run(config, seed=0)  # warm-up, not counted: first-run costs (caches, lazy imports)
    factors = [real_time_factor(scenario.run(config, seed=i)) for i in range(repeat)]
    profiled = scenario.run(config, seed=0, profile=True)
    assert profiled.timing is not None
    components = {name: percentiles(cost) for name, cost in profiled.timing.component_cost_s.items()}
    tick_total = sum(profiled.timing.component_cost_s.values())
    return {
        "direct": {
            "sim_seconds_per_run": duration,
            "runs": repeat,
            "real_time_factor_median": float(np.median(factors)),
            "real_time_factor_min": float(np.min(factors)),
            "tick_p50_us": float(np.percentile(tick_total, 50) * 1e6),
            "tick_p99_us": float(np.percentile(tick_total, 99) * 1e6),
        },
        "components": components,
    }


def codec_rows(n: int = 20000) -> dict[str, dict[str, float]]:
    """Our binary codec against pickle, the straightforward way to serialise a message."""
    command = OperatorCommand((0.01, 0.02, 0.03), (0.1, 0.2, 0.3), (1.0, 2.0, 3.0))
    ours = encode(command, 1, 0.5)
    pickled = pickle.dumps((1, 0.5, command))
    return {
        "codec lagless (encode+decode)": {
            **percentiles(time_calls(lambda: decode(encode(command, 1, 0.5)), n)),
            "bytes": len(ours),
        },
        "codec pickle (dumps+loads)": {
            **percentiles(time_calls(lambda: pickle.loads(pickle.dumps((1, 0.5, command))), n)),
            "bytes": len(pickled),
        },
    }


def link_row(n: int = 20000) -> dict[str, float]:
    """One command sent and received through a 0.5 s link with jitter and loss, per 1 ms tick."""
    link = SimulatedLink.symmetric(0.5, np.random.default_rng(0), jitter=0.01, loss=0.01)
    command = OperatorCommand((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    tick = [0]

    def one() -> None:
        t = tick[0] * 0.001
        link.local.send(command, t)
        link.remote.receive(t)
        tick[0] += 1

    return percentiles(time_calls(one, n))


def print_direct(console: Console, results: dict[str, Any], duration: float, repeat: int) -> None:
    """The ``direct`` scenario's summary line and the first table: per-call costs of its
    components, the codecs and the link."""
    d = results["direct"]
    console.print(
        f"direct, {duration:g} s simulated, {repeat} runs: real-time factor median "
        f"{d['real_time_factor_median']:.1f} (min {d['real_time_factor_min']:.1f}); "
        f"whole tick p50 {d['tick_p50_us']:.1f} µs, p99 {d['tick_p99_us']:.1f} µs",
        highlight=False,
    )
    table = Table(title="per-call cost (profiled run)")
    for column in ("what", "p50 [µs]", "p99 [µs]", "bytes"):
        table.add_column(column, justify="right" if column != "what" else "left")
    for name, row in results["components"].items():
        table.add_row(name, f"{row['p50_us']:.2f}", f"{row['p99_us']:.2f}", "")
    for name, row in results["codec"].items():
        table.add_row(name, f"{row['p50_us']:.2f}", f"{row['p99_us']:.2f}", str(row["bytes"]))
    link = results["link_send_receive"]
    table.add_row("link send + receive (1 packet)", f"{link['p50_us']:.2f}", f"{link['p99_us']:.2f}", "")
    print_table(console, table)
