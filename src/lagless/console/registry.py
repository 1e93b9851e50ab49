"""The scenarios that have a console, by name (the one place the console names a system)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from lagless.console.sites import ConsoleSites
from lagless.devices import InputDevice
from lagless.errors import ConfigError

__all__ = ["CONSOLE_SCENARIOS", "SitesFactory", "console_sites"]

SitesFactory = Callable[[Any, InputDevice, Callable[[], float], int], ConsoleSites]
"""(config, the person's device, the wall clock, seed) → the scenario's console sites."""

CONSOLE_SCENARIOS = ("direct",)
"""The scenarios that have a console so far."""


def console_sites(scenario: str) -> SitesFactory:
    """The console sites of ``scenario``; one that has none is refused in one line."""
    if scenario == "direct":
        from lagless.systems.direct.console import DirectConsoleSites

        return DirectConsoleSites
    have = ", ".join(CONSOLE_SCENARIOS)
    raise ConfigError(f"scenario {scenario!r} has no console yet; consoles: {have}")
