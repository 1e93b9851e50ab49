"""Every registered scenario runs briefly, and the same seed gives the same numbers."""

import numpy as np
import pytest

from lagless.config import apply_overrides, describe
from lagless.errors import ConfigError
from lagless.scenarios import NONDETERMINISTIC_METRICS, STANDARD_METRICS, get_scenario, scenarios


@pytest.mark.parametrize("name", sorted(scenarios()))
def test_same_seed_same_result(name):
    scenario = get_scenario(name)
    config = apply_overrides(scenario.default_config(), ["duration=1.0", "delay=0.1"])
    first, second = (scenario.run(config, seed=3) for _ in range(2))
    other = scenario.run(config, seed=4)

    def fixed(metrics):
        return {k: v for k, v in metrics.items() if k not in NONDETERMINISTIC_METRICS}

    assert fixed(first.metrics) == fixed(second.metrics)
    for key, values in first.series.items():
        assert np.array_equal(values, second.series[key], equal_nan=True), key
    assert any(not np.array_equal(v, other.series[k], equal_nan=True) for k, v in first.series.items())
    for key in STANDARD_METRICS:
        assert key in first.metrics, key


@pytest.mark.parametrize("name", sorted(scenarios()))
def test_every_parameter_is_documented(name):
    for info in describe(get_scenario(name).default_config()):
        assert info.unit and info.help, info.name


def test_unknown_scenario():
    with pytest.raises(ConfigError, match="scenarios: direct"):
        get_scenario("nope")
