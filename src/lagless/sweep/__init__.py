"""Sweeps: a scenario over a grid of parameters and many seeds, on Dask, into a tidy table.

Read in this order: :mod:`.grid` (the spec, its cells and tasks, digests), :mod:`.engine`
(running the tasks on a Dask cluster, resuming), :mod:`.table` (the part files, Parquet and
CSV tables, a cell's trials put together), :mod:`.stats` (Wilson and Student t intervals),
:mod:`.labels` (column names in words), :mod:`.report` (``lagless report``'s figures) and
:mod:`.summary` (its terminal tables).
"""

from lagless.sweep.engine import SweepOutcome, run_sweep, run_task
from lagless.sweep.grid import SweepSpec, Task, parse_grid, parse_seeds

__all__ = ["SweepOutcome", "SweepSpec", "Task", "parse_grid", "parse_seeds", "run_sweep", "run_task"]
