"""Each scenario's objects on the console's page, by name (the one place the console names
a system). Every scenario runs in a console (:class:`~lagless.console.rig.ConsoleRig` takes
any plan, and so does a live operator's ``--console``); this says what its page shows
besides the handle, the force and the status."""

from __future__ import annotations

from collections.abc import Callable

from lagless.console.scene import ConsoleScene, ConsoleSite
from lagless.scenarios import get_scenario

__all__ = ["SceneFactory", "console_scene"]

SceneFactory = Callable[[ConsoleSite], ConsoleScene]
"""The operator's site → the scenario's objects on the page."""


def console_scene(scenario: str) -> SceneFactory:
    """The page's scene of ``scenario``; an unknown scenario is refused in one line."""
    get_scenario(scenario)  # refuses an unknown name, with the list of names
    if scenario == "direct":
        from lagless.systems.direct.console import DirectScene

        return DirectScene
    if scenario in ("catching", "contact"):
        from lagless.systems.space.console import PodScene

        return PodScene
    if scenario == "xu_exploration":
        from lagless.systems.pointcloud.console import CloudScene

        return CloudScene
    if scenario == "xu_wave":
        from lagless.systems.pointcloud.console import WaveScene

        return WaveScene
    if scenario.startswith("willaert_"):
        from lagless.systems.planar.console import PlaneScene

        return PlaneScene
    return ConsoleScene  # a scenario with no objects of its own yet: the handle and the force
