"""What a sweep runs: its spec (a scenario, a grid of parameter values, fixed settings, seeds),
parsed from the command line and checked up front, and the tasks it splits into.

A **cell** is one combination of the grid's values; a **task** is one run of a cell at one
seed, or, for a scenario whose runs are made of trials (a config with ``trials`` and
``first_trial``: ``catching``, ``contact``), one trial of it (``trials=1,
first_trial=k``), so that a cell's trials spread over the workers. Each task has a
**digest**: a short sha256 of the result format, the scenario, its whole config (every
parameter, dotted names) and the seed, by which a resumed sweep knows what it has done.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

from lagless.config import apply_overrides, as_dict
from lagless.errors import ConfigError
from lagless.scenarios import get_scenario

__all__ = [
    "RESULT_FORMAT",
    "SweepSpec",
    "Task",
    "flatten",
    "parse_grid",
    "parse_seeds",
    "task_digest",
]

RESULT_FORMAT = 1
"""The version of a sweep's row layout; part of every digest, so a new layout reruns all."""


def parse_seeds(text: str) -> tuple[int, ...]:
    """Seeds from ``A-B`` ranges (inclusive) and comma lists, e.g. ``0-19`` or ``0,3,5-7``."""
    seeds: list[int] = []
    for item in text.split(","):
        low, dash, high = item.strip().partition("-")
        try:
            first = int(low)
            last = int(high) if dash else first
        except ValueError:
            raise ConfigError(
                f"--seeds expects whole numbers as A-B ranges or A,B lists, got {text!r}"
            ) from None
        if first < 0 or last < first:
            raise ConfigError(
                f"--seeds range {item.strip()!r} must run from a seed >= 0 up to one not below it"
            )
        seeds.extend(range(first, last + 1))
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds {text!r} names a seed twice")
    return tuple(seeds)


def parse_grid(items: Sequence[str]) -> dict[str, tuple[str, ...]]:
    """``KEY=v1,v2,...`` items (``--grid``) as key → values, in the order given."""
    grid: dict[str, tuple[str, ...]] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        values = tuple(v.strip() for v in text.split(","))
        if not sep or not key or not all(values):
            raise ConfigError(f"--grid expects KEY=VALUE,VALUE,..., got {item!r}")
        if key in grid:
            raise ConfigError(f"--grid names {key!r} twice")
        if len(set(values)) != len(values):
            raise ConfigError(f"--grid {key} lists a value twice")
        grid[key] = values
    return grid


def flatten(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts as one level of dotted keys (``tdpa.stable_damper``); a list or a tuple
    becomes its JSON text (a table cell holds one value)."""
    flat: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        elif isinstance(value, list | tuple):
            flat[name] = json.dumps(value)
        else:
            flat[name] = value
    return flat


def task_digest(scenario: str, flat_config: Mapping[str, Any], seed: int) -> str:
    """The task's identity: sha256 of the result format, scenario, whole config and seed,
    as 16 hex digits."""
    text = json.dumps(
        {"format": RESULT_FORMAT, "scenario": scenario, "config": dict(flat_config), "seed": seed},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class Task(NamedTuple):
    """One run a worker does: small and picklable.

    overrides: the ``--set`` assignments that make its config from the scenario's defaults
    cell: index of its cell in the sweep; trial: the trial it runs (None: a whole run)
    """

    scenario: str
    overrides: tuple[str, ...]
    seed: int
    cell: int
    trial: int | None
    digest: str


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A sweep: ``scenario`` at every cell (``cells``: one value per grid key, in the grid's
    order) and seed, with ``settings`` (``--set`` assignments) applied to every run.

    grid: key → the values swept (what the report draws lines over)
    """

    scenario: str
    grid: dict[str, tuple[str, ...]]
    cells: tuple[tuple[str, ...], ...]
    settings: tuple[str, ...]
    seeds: tuple[int, ...]

    @classmethod
    def of_grid(
        cls, scenario: str, grid: dict[str, tuple[str, ...]], settings: Sequence[str], seeds: Sequence[int]
    ) -> SweepSpec:
        """Every combination of the grid's values (a grid with no key: one cell)."""
        cells = tuple(itertools.product(*grid.values()))
        return cls(scenario, grid, cells, tuple(settings), tuple(seeds))

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ConfigError("a sweep needs at least one seed")
        shared = set(self.grid) & {item.partition("=")[0].strip() for item in self.settings}
        if shared:
            raise ConfigError(f"{', '.join(sorted(shared))} is both swept (--grid) and set (--set)")

    def cell_overrides(self, cell: int) -> tuple[str, ...]:
        """The assignments of cell ``cell``: the settings, then its grid values."""
        values = self.cells[cell]
        return (*self.settings, *(f"{key}={value}" for key, value in zip(self.grid, values, strict=True)))

    def cell_config(self, cell: int) -> Any:
        """Cell ``cell``'s config; a bad key or value raises :class:`ConfigError`."""
        scenario = get_scenario(self.scenario)
        return apply_overrides(scenario.default_config(), self.cell_overrides(cell))

    def tasks(self) -> list[Task]:
        """Every task, cell by cell, seed by seed, trial by trial; every config is built, so
        a bad key or value anywhere raises :class:`ConfigError` before anything runs."""
        scenario = get_scenario(self.scenario)
        tasks = []
        for cell in range(len(self.cells)):
            overrides = self.cell_overrides(cell)
            config = self.cell_config(cell)
            split = hasattr(config, "trials") and hasattr(config, "first_trial")
            trials: list[int | None] = (
                list(range(config.first_trial, config.first_trial + config.trials)) if split else [None]
            )
            for seed in self.seeds:
                for trial in trials:
                    task_overrides = (
                        overrides if trial is None else (*overrides, "trials=1", f"first_trial={trial}")
                    )
                    task_config = apply_overrides(scenario.default_config(), task_overrides)
                    digest = task_digest(self.scenario, flatten(as_dict(task_config)), seed)
                    tasks.append(Task(self.scenario, task_overrides, seed, cell, trial, digest))
        return tasks

    def to_json(self) -> dict[str, Any]:
        """The spec as ``sweep.json`` keeps it."""
        return {
            "format": RESULT_FORMAT,
            "scenario": self.scenario,
            "grid": {key: list(values) for key, values in self.grid.items()},
            "cells": [list(cell) for cell in self.cells],
            "settings": list(self.settings),
            "seeds": list(self.seeds),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> SweepSpec:
        """The spec that :meth:`to_json` wrote."""
        return cls(
            str(data["scenario"]),
            {str(key): tuple(str(v) for v in values) for key, values in data["grid"].items()},
            tuple(tuple(str(v) for v in cell) for cell in data["cells"]),
            tuple(str(s) for s in data["settings"]),
            tuple(int(s) for s in data["seeds"]),
        )
