"""The registered scenarios, by name, and the scenario contract every system builds on.

The systems' scenario modules import this package's contract (:mod:`.base`,
:mod:`.loop`), so the registry imports them only when asked for the scenarios: a system's
module imports first in any process without a cycle.
"""

from __future__ import annotations

from lagless.errors import ConfigError
from lagless.scenarios.base import NONDETERMINISTIC_METRICS, STANDARD_METRICS, ProgressFn, Scenario

__all__ = [
    "NONDETERMINISTIC_METRICS",
    "STANDARD_METRICS",
    "ProgressFn",
    "Scenario",
    "get_scenario",
    "scenarios",
]


def scenarios() -> dict[str, Scenario]:
    """Every registered scenario, by name."""
    from lagless.systems.direct.scenario import DirectScenario
    from lagless.systems.planar.willaert import WillaertBilateral, WillaertEstimator
    from lagless.systems.pointcloud.exploration import XuExploration
    from lagless.systems.pointcloud.wave_comparator import XuWave
    from lagless.systems.space.catching import SpaceCatching
    from lagless.systems.space.contact import SpaceContact

    found: list[Scenario] = [
        DirectScenario(),
        WillaertEstimator(),
        WillaertBilateral(),
        XuExploration(),
        XuWave(),
        SpaceCatching(),
        SpaceContact(),
    ]
    return {s.name: s for s in found}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; an unknown name is refused with the list of names."""
    known = scenarios()
    try:
        return known[name]
    except KeyError:
        raise ConfigError(f"unknown scenario {name!r}; scenarios: {', '.join(known)}") from None
