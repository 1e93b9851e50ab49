"""``lagless replay DIR``: a saved console run again, with its recorded input in the person's
place.

The run's folder holds ``console.json`` (the scenario, the seed, the settings as ``--set``
took them, the ticks run), ``input.npz`` (every reading of the person's device,
:mod:`lagless.console.input_log`) and ``metrics.json``. :func:`replay` builds the same rig
(:class:`~lagless.console.rig.ConsoleRig`) with a :class:`~lagless.console.input_log.RecordedDevice`,
runs the same ticks as fast as it can (no pacing: the halves know only simulated time),
and compares every metric with the saved ones, bit for bit, except those that measure the
machine (:data:`~lagless.scenarios.NONDETERMINISTIC_METRICS`, the wall time).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lagless.clock import Scheduler
from lagless.config import apply_overrides
from lagless.console.app import CONSOLE_FILE
from lagless.console.input_log import RecordedDevice
from lagless.console.rig import ConsoleRig
from lagless.errors import ConfigError
from lagless.results import RunResult, jsonable
from lagless.scenarios import NONDETERMINISTIC_METRICS, get_scenario

__all__ = ["Replayed", "replay"]

_MACHINE = NONDETERMINISTIC_METRICS | {"wall_time_s"}


@dataclass
class Replayed:
    """What a replay gave.

    result: the replayed run's result
    compared: the metrics compared
    differ: those that differ: name → (saved, replayed)
    """

    result: RunResult
    compared: int
    differ: dict[str, tuple[Any, Any]]

    @property
    def same(self) -> bool:
        """Every compared metric is the same."""
        return not self.differ


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ConfigError(f"cannot read {path}: {e}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path} is not a JSON object")
    return data


def replay(folder: Path) -> Replayed:
    """Re-run the console run saved in ``folder`` and compare its metrics (module notes);
    a folder that is not a console run's is refused in one line."""
    about = _read_json(folder / CONSOLE_FILE)
    try:
        scenario, seed, settings, ticks = about["scenario"], about["seed"], about["set"], about["ticks"]
    except KeyError as e:
        raise ConfigError(f"{folder / CONSOLE_FILE} lacks {e}") from None
    config = apply_overrides(get_scenario(scenario).default_config(), settings)
    device = RecordedDevice.load(folder)
    if len(device) != ticks:
        raise ConfigError(f"{folder}: the input log has {len(device)} readings for {ticks} ticks")
    rig = ConsoleRig(scenario, config, device, lambda: 0.0, int(seed))
    scheduler = Scheduler()
    rig.schedule(scheduler)
    try:
        timing = scheduler.run(int(ticks))
    finally:
        rig.close()
    result = rig.result(timing)
    saved = _read_json(folder / "metrics.json").get("metrics", {})
    now = json.loads(json.dumps(jsonable(result.metrics), default=str))  # as saved: through JSON
    differ = {}
    compared = 0
    for name in sorted(set(saved) | set(now)):
        if name in _MACHINE:
            continue
        compared += 1
        a, b = saved.get(name), now.get(name)
        if not _same(a, b):
            differ[name] = (a, b)
    return Replayed(result, compared, differ)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)
