"""Every scenario's metrics at its defaults, seeds 0 and 1, are the recorded ones, bit for bit.

The recordings in ``tests/golden/`` guard behaviour through refactors: moving code must
not change a single number (the timing metrics aside, which measure the machine). A change
that is meant to alter results records them anew, in a commit of its own that says why:

    python tests/test_golden.py            write every recording
    python tests/test_golden.py direct     write one scenario's
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest

from conftest import DefaultRun
from lagless.results import jsonable
from lagless.scenarios import NONDETERMINISTIC_METRICS, get_scenario, scenarios

GOLDEN = Path(__file__).resolve().parent / "golden"
SEEDS = (0, 1)


def _path(name: str) -> Path:
    return GOLDEN / f"{name}.json"


def current_metrics(name: str, seed: int) -> dict[str, Any]:
    """The scenario's metrics at its defaults and ``seed``, as JSON gives them back."""
    scenario = get_scenario(name)
    return recordable(scenario.run(scenario.default_config(), seed=seed).metrics)


def recordable(metrics: dict[str, Any]) -> dict[str, Any]:
    """``metrics`` without the timing ones, as JSON gives them back."""
    kept = {key: value for key, value in metrics.items() if key not in NONDETERMINISTIC_METRICS}
    loaded: dict[str, Any] = json.loads(json.dumps(jsonable(kept)))
    return loaded


def _same(a: Any, b: Any) -> bool:
    """Equal to the last bit, NaN equal to NaN, in nested lists and dicts."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", sorted(scenarios()))
def test_metrics_are_the_recorded_ones(name: str, seed: int, default_run: DefaultRun) -> None:
    recorded = json.loads(_path(name).read_text(encoding="utf-8"))[str(seed)]
    now = recordable(default_run(name, seed).metrics)
    assert now.keys() == recorded.keys()
    differing = {key: (recorded[key], now[key]) for key in now if not _same(now[key], recorded[key])}
    assert not differing, f"{name} seed {seed}: (recorded, now) {differing}"


def test_every_scenario_has_a_recording() -> None:
    assert {path.stem for path in GOLDEN.glob("*.json")} == set(scenarios())


def _write(names: list[str]) -> None:
    GOLDEN.mkdir(exist_ok=True)
    for name in names:
        recorded = {str(seed): current_metrics(name, seed) for seed in SEEDS}
        _path(name).write_text(json.dumps(recorded, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        print(f"wrote {_path(name)}")


if __name__ == "__main__":
    _write(sys.argv[1:] or sorted(scenarios()))
