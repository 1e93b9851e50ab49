"""A sweep's results on disk: one part file per finished task, and the tidy tables made of them.

- ``parts/DIGEST.json``: one finished task's row, written (atomically: a temporary file,
  then a rename) as soon as the task returns, so a killed sweep keeps every finished run;
- ``results.parquet`` and ``results.csv``: one row per task, in the sweep's order: its
  ``scenario``, ``cell``, ``seed`` and ``trial`` (empty for a whole run), its whole config
  (every parameter, dotted names), every metric (dict-valued ones as dotted names, e.g.
  ``prediction_rmse_m.x``; a metric named like a parameter as ``metric.NAME``), then
  ``digest``, ``error`` (empty when the run succeeded) and ``wall_time_s`` (the task's run
  on its worker [s]);
- for a scenario made of trials, ``cells.parquet`` and ``cells.csv``: one row per cell and
  seed, its trials put together (:func:`cell_rows`).
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from lagless.errors import ConfigError

__all__ = ["cell_rows", "read_parts", "read_table", "write_part", "write_table"]

PARTS = "parts"


def write_part(out: Path, row: Mapping[str, Any]) -> None:
    """Keep one finished task's row as ``out/parts/DIGEST.json``."""
    folder = out / PARTS
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{row['digest']}.json"
    temporary = path.with_suffix(".tmp")
    temporary.write_text(json.dumps(dict(row)), encoding="utf-8")
    os.replace(temporary, path)


def read_parts(out: Path) -> dict[str, dict[str, Any]]:
    """Every finished task's row under ``out/parts``, by digest (an unreadable part is left out:
    its task runs again)."""
    rows: dict[str, dict[str, Any]] = {}
    for path in sorted((out / PARTS).glob("*.json")):
        with contextlib.suppress(OSError, ValueError):
            row = json.loads(path.read_text(encoding="utf-8"))
            rows[str(row["digest"])] = row
    return rows


def _column(values: list[Any]) -> pa.Array:
    """One column; values of mixed kinds (a number in one row, a text in another) as text."""
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.array([None if v is None else str(v) for v in values], type=pa.string())


def write_table(out: Path, name: str, rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """``rows`` as ``out/NAME.parquet`` and ``out/NAME.csv``; columns in the order first seen."""
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    table = pa.table({key: _column([row.get(key) for row in rows]) for key in columns})
    paths = [out / f"{name}.parquet", out / f"{name}.csv"]
    pq.write_table(table, paths[0])
    pa_csv.write_csv(table, paths[1])
    return paths


def read_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a Parquet table that :func:`write_table` wrote."""
    try:
        return list(pq.read_table(path).to_pylist())
    except (OSError, pa.ArrowInvalid) as exc:
        raise ConfigError(f"cannot read {path}: {exc}") from None


def _combined(values: list[Any]) -> Any:
    """Trials' values of one metric as one: counts summed, true only if every trial's is,
    other numbers the mean, texts joined by commas."""
    present = [v for v in values if v is not None]
    if not present:
        return None
    if all(isinstance(v, bool) for v in present):
        return all(present)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return sum(present)
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return sum(present) / len(present)
    return ",".join(str(v) for v in present)


def cell_rows(
    rows: Iterable[Mapping[str, Any]], cell_configs: Mapping[int, Mapping[str, Any]], metrics: Sequence[str]
) -> list[dict[str, Any]]:
    """One row per cell and seed from per-trial rows: ``scenario``, ``cell``, ``seed``, the
    cell's config (``trials`` and ``first_trial`` as swept), ``trials_done`` (trials that
    ran without error), each metric over those trials (:func:`_combined`: e.g. ``catches``
    and ``hits`` summed, ``stable`` only if every trial was), ``error`` (the failed trials'
    errors, ``trial K: ...``) and ``wall_time_s`` (summed)."""
    groups: dict[tuple[int, int], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((int(row["cell"]), int(row["seed"])), []).append(row)
    combined = []
    for (cell, seed), trials in groups.items():
        ok = [r for r in trials if not r["error"]]
        out: dict[str, Any] = {"scenario": trials[0]["scenario"], "cell": cell, "seed": seed}
        out.update(cell_configs[cell])
        out["trials_done"] = len(ok)
        out.update({name: _combined([r.get(name) for r in ok]) for name in metrics})
        out["error"] = "; ".join(f"trial {r['trial']}: {r['error']}" for r in trials if r["error"])
        out["wall_time_s"] = sum(float(r["wall_time_s"]) for r in trials)
        combined.append(out)
    return combined
