"""``lagless bench --sweep``: how many runs a minute a sweep does on 1 and 2 Dask workers, and
what Dask costs per task against a plain ``concurrent.futures.ProcessPoolExecutor``.

The tasks are short runs of ``direct`` (2 s simulated; round-trip delays 0-0.3 s, seeds
0-3), each the sweep's own :func:`~lagless.sweep.engine.run_task`. Every worker runs one task
first (its imports and compiled kernels loaded), so the numbers are of warm workers; the
clusters' start is timed apart.

- **throughput**: all tasks submitted at once, runs per minute of wall time, on a
  ``LocalCluster`` of 1 and of 2 worker processes (one thread each), and on a 2-process pool;
- **overhead per task**: one worker (or one pool process), one task at a time: the time from
  submit to result less the run's own time on the worker (``wall_time_s``): the
  scheduling, pickling and transport of the task and its row [s], median and p99.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor
from concurrent.futures import wait as wait_all
from typing import Any

import numpy as np
from distributed import Client, LocalCluster
from rich.console import Console
from rich.table import Table

from lagless.config import apply_overrides, as_dict
from lagless.scenarios import get_scenario
from lagless.sweep.engine import run_task
from lagless.sweep.grid import Task, flatten, task_digest

__all__ = ["print_sweep_bench", "sweep_bench"]

_DELAYS = (0.0, 0.1, 0.2, 0.3)
_SEEDS = range(4)
_SEQUENTIAL = 20  # tasks run one at a time for the overhead


def _tasks() -> list[Task]:
    scenario = get_scenario("direct")
    tasks: list[Task] = []
    for cell, delay in enumerate(_DELAYS):
        overrides = ("duration=2", f"delay={delay}")
        config = flatten(as_dict(apply_overrides(scenario.default_config(), overrides)))
        tasks.extend(
            Task("direct", overrides, s, cell, None, task_digest("direct", config, s)) for s in _SEEDS
        )
    return tasks


def _cluster(workers: int) -> tuple[LocalCluster, Client, float]:
    start = time.perf_counter()
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    client = Client(cluster)
    return cluster, client, time.perf_counter() - start


def _dask_runs(client: Client, tasks: list[Task]) -> float:
    """Runs per minute of ``tasks`` submitted at once, on warm workers."""
    for address in client.scheduler_info()["workers"]:
        client.submit(run_task, tasks[0], workers=[address], pure=False).result()  # warm
    start = time.perf_counter()
    client.gather(client.map(run_task, tasks, pure=False))
    return 60 * len(tasks) / (time.perf_counter() - start)


def _overheads(submit: Callable[[Task], dict[str, Any]], tasks: list[Task]) -> list[float]:
    """Submit-to-result time less the run's own time [s], one task at a time."""
    submit(tasks[0])  # warm
    out = []
    for task in (tasks * 2)[:_SEQUENTIAL]:
        start = time.perf_counter()
        row = submit(task)
        out.append(time.perf_counter() - start - float(row["wall_time_s"]))
    return out


def _on_dask(client: Client) -> Callable[[Task], dict[str, Any]]:
    def submit(task: Task) -> dict[str, Any]:
        row: dict[str, Any] = client.submit(run_task, task, pure=False).result()
        return row

    return submit


def _pool(workers: int) -> Executor:
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))


def _pool_runs(pool: Executor, workers: int, tasks: list[Task]) -> float:
    wait_all([pool.submit(run_task, tasks[0]) for _ in range(workers)])  # warm (most likely each process)
    start = time.perf_counter()
    list(pool.map(run_task, tasks))
    return 60 * len(tasks) / (time.perf_counter() - start)


def _stats(values: list[float]) -> dict[str, float]:
    return {"median_s": float(np.median(values)), "p99_s": float(np.percentile(values, 99))}


def sweep_bench() -> dict[str, Any]:
    """Measure (see the module docstring); the rows as a dict."""
    tasks = _tasks()
    rows: dict[str, Any] = {"tasks": len(tasks), "task": "direct, 2 s simulated", "cpus": os.cpu_count()}
    rows["load_average_before"] = os.getloadavg()[0]  # what else this machine was running
    for workers in (1, 2):
        cluster, client, started = _cluster(workers)
        with cluster, client:
            rows[f"dask_{workers}_runs_per_min"] = _dask_runs(client, tasks)
            rows[f"dask_{workers}_start_s"] = started
            if workers == 1:
                rows["dask_overhead"] = _stats(_overheads(_on_dask(client), tasks))
    rows["dask_speedup_2_over_1"] = rows["dask_2_runs_per_min"] / rows["dask_1_runs_per_min"]
    with _pool(1) as pool:
        rows["pool_overhead"] = _stats(_overheads(lambda t: pool.submit(run_task, t).result(), tasks))
    with _pool(2) as pool:
        rows["pool_2_runs_per_min"] = _pool_runs(pool, 2, tasks)
    return rows


def print_sweep_bench(console: Console, rows: dict[str, Any]) -> None:
    """The tables of :func:`sweep_bench`."""
    table = Table(title=f"sweep throughput ({rows['tasks']} tasks: {rows['task']}, warm workers)")
    for column in ("engine", "workers", "runs per minute", "cluster start"):
        table.add_column(column, justify="left" if column == "engine" else "right")
    for workers in (1, 2):
        table.add_row(
            "Dask LocalCluster",
            str(workers),
            f"{rows[f'dask_{workers}_runs_per_min']:.0f}",
            f"{rows[f'dask_{workers}_start_s']:.1f} s",
        )
    table.add_row("ProcessPoolExecutor", "2", f"{rows['pool_2_runs_per_min']:.0f}", "-")
    table.caption = (
        f"2 workers over 1: {rows['dask_speedup_2_over_1']:.2f}x, on {rows['cpus']} CPUs "
        f"(1-minute load average {rows['load_average_before']:.2f} before)"
    )
    console.print(table)
    overhead = Table(title="overhead per task, one at a time on one worker (submit to result, less the run)")
    for column in ("engine", "median", "p99"):
        overhead.add_column(column, justify="left" if column == "engine" else "right")
    for name, key in (("Dask", "dask_overhead"), ("ProcessPoolExecutor", "pool_overhead")):
        overhead.add_row(name, f"{1e3 * rows[key]['median_s']:.1f} ms", f"{1e3 * rows[key]['p99_s']:.1f} ms")
    console.print(overhead)
