"""``lagless bench``: real-time factor and per-tick component costs, side by side.

It is a benchmark, not a test: numbers depend on the machine and on what else it runs.
Each figure is a median (and p99) over many samples, never one run.
"""

from __future__ import annotations

import json
import pickle
import time
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from lagless.config import apply_overrides
from lagless.link import SimulatedLink
from lagless.messages import OperatorCommand, decode, encode
from lagless.results import RunResult
from lagless.scenarios import get_scenario

__all__ = ["run_bench"]


def _percentiles(samples_s: np.ndarray) -> dict[str, float]:
    return {
        "p50_us": float(np.percentile(samples_s, 50) * 1e6),
        "p99_us": float(np.percentile(samples_s, 99) * 1e6),
    }


def _time_calls(fn: Any, n: int) -> np.ndarray:
    samples = np.empty(n)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        fn()
        samples[i] = clock() - t0
    return samples * 1e-9


def _codec_rows(n: int = 20000) -> dict[str, dict[str, float]]:
    """Our binary codec against pickle, the straightforward way to serialise a message."""
    command = OperatorCommand((0.01, 0.02, 0.03), (0.1, 0.2, 0.3), (1.0, 2.0, 3.0))
    ours = encode(command, 1, 0.5)
    pickled = pickle.dumps((1, 0.5, command))
    return {
        "codec lagless (encode+decode)": {
            **_percentiles(_time_calls(lambda: decode(encode(command, 1, 0.5)), n)),
            "bytes": len(ours),
        },
        "codec pickle (dumps+loads)": {
            **_percentiles(_time_calls(lambda: pickle.loads(pickle.dumps((1, 0.5, command))), n)),
            "bytes": len(pickled),
        },
    }


def _link_row(n: int = 20000) -> dict[str, float]:
    link = SimulatedLink.symmetric(0.5, np.random.default_rng(0), jitter=0.01, loss=0.01)
    command = OperatorCommand((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    tick = [0]

    def one() -> None:
        t = tick[0] * 0.001
        link.local.send(command, t)
        link.remote.receive(t)
        tick[0] += 1

    return _percentiles(_time_calls(one, n))


def _real_time_factor(result: RunResult) -> float:
    value = result.metrics["real_time_factor"]
    return float(value) if isinstance(value, int | float) else 0.0


def run_bench(console: Console, *, duration: float, repeat: int, as_json: bool) -> dict[str, Any]:
    """Measure and print; returns what was printed as a dict."""
    scenario = get_scenario("direct")
    config = apply_overrides(scenario.default_config(), [f"duration={duration}", "delay=0.5"])
    scenario.run(config, seed=0)  # warm-up, not counted: first-run costs (caches, lazy imports)
    factors = [_real_time_factor(scenario.run(config, seed=i)) for i in range(repeat)]
    profiled = scenario.run(config, seed=0, profile=True)
    assert profiled.timing is not None
    components = {name: _percentiles(cost) for name, cost in profiled.timing.component_cost_s.items()}
    tick_total = sum(profiled.timing.component_cost_s.values())
    results: dict[str, Any] = {
        "direct": {
            "sim_seconds_per_run": duration,
            "runs": repeat,
            "real_time_factor_median": float(np.median(factors)),
            "real_time_factor_min": float(np.min(factors)),
            "tick_p50_us": float(np.percentile(tick_total, 50) * 1e6),
            "tick_p99_us": float(np.percentile(tick_total, 99) * 1e6),
        },
        "components": components,
        "codec": _codec_rows(),
        "link_send_receive": _link_row(),
    }
    if as_json:
        print(json.dumps(results, indent=2))
        return results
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
    for name, row in components.items():
        table.add_row(name, f"{row['p50_us']:.2f}", f"{row['p99_us']:.2f}", "")
    for name, row in results["codec"].items():
        table.add_row(name, f"{row['p50_us']:.2f}", f"{row['p99_us']:.2f}", str(row["bytes"]))
    link = results["link_send_receive"]
    table.add_row("link send + receive (1 packet)", f"{link['p50_us']:.2f}", f"{link['p99_us']:.2f}", "")
    console.print(table)
    return results
