"""Test-wide settings, and the scenarios' default runs shared by the tests that read them."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from hypothesis import settings

from lagless.results import RunResult
from lagless.scenarios import get_scenario

# No per-example deadline: the first example of a test may compile (or load from numba's
# cache) the kernels it calls, and this machine's timing is noisy; speed is measured by
# ``lagless bench``, not by the tests.
settings.register_profile("lagless", deadline=None)
settings.load_profile("lagless")

DefaultRun = Callable[[str, int], RunResult]
"""A scenario's run at its defaults: (scenario name, seed) -> its result."""


@pytest.fixture(scope="session")
def default_run() -> DefaultRun:
    """Each scenario's run at its default config, made once per seed for the whole session:
    the golden metrics, the figures' labels and the scenarios' own tests read the same run
    (none of them changes it)."""
    made: dict[tuple[str, int], RunResult] = {}

    def run(name: str, seed: int) -> RunResult:
        if (name, seed) not in made:
            scenario = get_scenario(name)
            made[name, seed] = scenario.run(scenario.default_config(), seed=seed)
        return made[name, seed]

    return run
