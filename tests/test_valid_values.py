"""Every value ``lagless params`` lists as valid runs: a property test over each scenario's
declared parameters, one changed at a time to a value from its range (the edges included)
or its choices, in a short run. No traceback, and every number in the metrics is a number
(a metric that cannot be computed in the run is None, as the README lists). A refusal is
allowed only where another parameter rules the value out, in one line naming both (a
range's edge against another's default: ``speed_min`` above ``speed_max``)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lagless.config import apply_overrides
from lagless.errors import ConfigError
from lagless.scenarios import get_scenario, scenarios

SHORT = {
    "direct": ["duration=0.3"],
    "willaert_estimator": ["duration=0.3"],
    "willaert_bilateral": ["duration=0.3"],
    "xu_exploration": ["duration=0.3", "wave_comparison=false"],
    "xu_wave": ["duration=0.3"],
    "catching": ["duration=0.4", "trials=1", "max_attempts=1"],
    "contact": ["duration=0.4", "trials=1"],
}
FIXED = {"duration", "trials", "max_attempts", "wave_comparison"}  # set by SHORT, to keep runs short


def declared(config: object, prefix: str = "") -> list[tuple[str, dict[str, Any], Any]]:
    """(name, metadata, default) of every declared parameter with a range or choices (or a
    true/false), groups included."""
    out = []
    for f in dataclasses.fields(config):  # type: ignore[arg-type]
        value = getattr(config, f.name)
        if f.metadata.get("group"):
            out.extend(declared(value, prefix + f.name + "."))
        elif "unit" in f.metadata and f.name not in FIXED:
            m = f.metadata
            if m["choices"] or isinstance(f.default, bool) or m["low"] is not None:
                out.append((prefix + f.name, dict(m), f.default))
    return out


def names_another(message: str, changed: str, params: list[str]) -> bool:
    """Whether a refusal names the changed parameter and another one (a pair of values valid
    alone but not together), or says the scenario needs another choice of a shared group."""
    mine = changed.rpartition(".")[2]
    others = {p.rpartition(".")[2] for p in params} - {mine}
    return mine in message and (any(o in message for o in others) or " needs " in message)


def values(meta: dict[str, Any], default: Any) -> st.SearchStrategy[Any]:
    """A valid value: one of the choices, true or false, a rate of 1000/n Hz (as its help says),
    or a number of the range, its edges at least as often as any inside."""
    if meta["choices"]:
        return st.sampled_from(meta["choices"])
    if isinstance(default, bool):
        return st.booleans()
    low, high = meta["low"], meta["high"]
    assert high is not None, "a range needs both ends"
    if meta["unit"] == "Hz" and "1000/n" in meta["help"]:  # a rate: a whole number of ticks
        n = st.integers(math.ceil(1000 / high - 1e-9), math.floor(1000 / low + 1e-9))
        return n.map(lambda ticks: 1000.0 / ticks)
    if "a multiple of 2 ms" in meta["help"]:  # the space scenarios' delay: whole 2 ms samples
        return st.integers(0, round(high / 0.002)).map(lambda k: round(k * 0.002, 3))
    if isinstance(default, int):
        return st.sampled_from([int(low), int(high)]) | st.integers(int(low), int(high))
    edges = st.sampled_from([low, high, default])
    return edges | st.floats(low, high, allow_nan=False)


def test_every_scenario_is_sampled() -> None:
    assert set(SHORT) == set(scenarios())


@pytest.mark.parametrize("name", list(SHORT))
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_a_valid_value_runs_to_the_end(name: str, data: st.DataObject) -> None:
    scenario = get_scenario(name)
    base = apply_overrides(scenario.default_config(), SHORT[name])
    params = declared(base)
    pname, meta, default = data.draw(st.sampled_from(params), label="parameter")
    value = data.draw(values(meta, default), label="value")
    text = (
        str(value).lower()
        if isinstance(value, bool)
        else repr(value)
        if isinstance(value, float)
        else str(value)
    )
    try:
        config = apply_overrides(base, [f"{pname}={text}"])
        result = scenario.run(config, seed=0)
    except ConfigError as refused:  # only for a value that another parameter rules out
        assert "\n" not in str(refused) and names_another(str(refused), pname, [p for p, _, _ in params])
        return
    for key, metric in result.metrics.items():
        for number in metric.values() if isinstance(metric, dict) else [metric]:
            if isinstance(number, float):
                assert not math.isnan(number), (pname, value, key)
