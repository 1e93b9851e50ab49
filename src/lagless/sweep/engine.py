"""Running a sweep's tasks on Dask distributed, keeping each result as it comes.

:func:`run_sweep` skips the tasks whose part file (:mod:`lagless.sweep.table`) holds a
successful row and runs the others (a task that failed before runs again), on a
``LocalCluster`` of worker processes on this machine (one thread each) or on the cluster
whose scheduler ``scheduler`` names (e.g. one that dask-jobqueue started on a SLURM
machine). Each finished task's row is written at once; a worker that dies takes with it
only the tasks it was running, which Dask runs again elsewhere. At the end, the parts of
this sweep's tasks are put together in the tables.

A worker runs :func:`run_task`: it builds the task's config from the scenario's defaults
and the task's overrides and runs the scenario; an exception in the run becomes the row's
``error`` (its type and message, one line), with no metrics, and the sweep goes on.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

from distributed import Client, Future, LocalCluster, as_completed

from lagless import __version__
from lagless.config import apply_overrides, as_dict
from lagless.errors import ConfigError
from lagless.progress import task_counter
from lagless.results import check_writable, jsonable
from lagless.scenarios import get_scenario
from lagless.sweep.grid import SweepSpec, Task, flatten
from lagless.sweep.table import cell_rows, read_parts, write_part, write_table

__all__ = ["SweepOutcome", "connect", "run_sweep", "run_task"]

_TASK_COLUMNS = ("scenario", "cell", "seed", "trial")
_OUTCOME_COLUMNS = ("digest", "error", "wall_time_s")


def one_line(exc: BaseException) -> str:
    """An exception as one line: its type and message."""
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def _row(
    task: Task, config: Mapping[str, Any], metrics: Mapping[str, Any], error: str, wall: float
) -> dict[str, Any]:
    row: dict[str, Any] = {
        "scenario": task.scenario,
        "cell": task.cell,
        "seed": task.seed,
        "trial": task.trial,
    }
    row.update(config)
    for name, value in metrics.items():
        taken = name in row or name in _OUTCOME_COLUMNS
        row[f"metric.{name}" if taken else name] = value
    row.update(digest=task.digest, error=error, wall_time_s=wall)
    return row


def _config_of(task: Task) -> dict[str, Any]:
    scenario = get_scenario(task.scenario)
    return flatten(jsonable(as_dict(apply_overrides(scenario.default_config(), task.overrides))))


def run_task(task: Task) -> dict[str, Any]:
    """Run one task (on a worker); its row: the task's columns, its config, its metrics
    (flattened), ``digest``, ``error`` ("" when it ran) and ``wall_time_s`` [s]."""
    start = time.perf_counter()
    config: dict[str, Any] = {}
    try:
        config = _config_of(task)
        scenario = get_scenario(task.scenario)
        result = scenario.run(apply_overrides(scenario.default_config(), task.overrides), seed=task.seed)
        metrics, error = flatten(jsonable(result.metrics)), ""
    except Exception as exc:  # a failed run is a row of the table, not the sweep's end
        metrics, error = {}, one_line(exc)
    return _row(task, config, metrics, error, time.perf_counter() - start)


@contextmanager
def connect(scheduler: str | None, workers: int | None) -> Iterator[Client]:
    """A client of the cluster at ``scheduler``, or of a ``LocalCluster`` of ``workers`` worker
    processes (default: one per CPU), one thread each, closed at the end."""
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler at {scheduler}: {one_line(exc)}") from None
        with client:
            yield client
        return
    cluster = LocalCluster(
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    with cluster, Client(cluster) as client:
        yield client


class SweepOutcome(NamedTuple):
    """What :func:`run_sweep` did: ``tasks`` in the sweep, ``ran`` now (the others were done
    before), ``errors`` among all rows, and the tables it wrote."""

    tasks: int
    ran: int
    errors: int
    tables: list[Path]


def run_sweep(
    spec: SweepSpec,
    out: Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> SweepOutcome:
    """Run the sweep's unfinished tasks and write its tables into ``out`` (see the module
    docstring); ``on_row`` is called with each row as it is kept."""
    tasks = spec.tasks()  # every config checked before anything runs
    check_writable(out)
    (out / "sweep.json").write_text(json.dumps({**spec.to_json(), "lagless": __version__}, indent=1) + "\n")
    done = read_parts(out)
    todo = list({t.digest: t for t in tasks if t.digest not in done or done[t.digest]["error"]}.values())
    if todo:
        with (
            connect(scheduler, workers) as client,
            task_counter(f"sweep {spec.scenario}", len(tasks), enabled=progress) as count,
        ):
            finished = len({t.digest for t in tasks}) - len(todo)
            count(finished)
            futures: dict[Future[dict[str, Any]], Task] = dict(
                zip(client.map(run_task, todo, pure=False), todo, strict=True)
            )
            for future in as_completed(futures):
                task = futures[future]
                try:
                    row = future.result()
                except Exception as exc:  # the task itself could not finish (e.g. its workers kept dying)
                    row = _row(task, _config_of(task), {}, one_line(exc), 0.0)
                write_part(out, row)
                done[task.digest] = row
                if on_row is not None:
                    on_row(row)
                finished += 1
                count(finished)
    rows = [{**done[t.digest], "cell": t.cell, "trial": t.trial} for t in tasks]
    tables = write_table(out, "results", rows)
    if any(t.trial is not None for t in tasks):
        tables += write_table(out, "cells", _cells(spec, rows))
    return SweepOutcome(len(tasks), len(todo), sum(1 for r in rows if r["error"]), tables)


def _cells(spec: SweepSpec, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    configs = {cell: flatten(jsonable(as_dict(spec.cell_config(cell)))) for cell in range(len(spec.cells))}
    fixed = set(_TASK_COLUMNS) | set(_OUTCOME_COLUMNS) | set(configs[0])
    metrics = list(dict.fromkeys(key for row in rows for key in row if key not in fixed))
    return cell_rows(rows, configs, metrics)
