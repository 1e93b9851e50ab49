"""The scenarios that can be served live: every scenario whose run is a plan of two halves.

A scenario's :class:`~lagless.run.Plan` says how to build its remote half (the world and
the robot site) and its local half (the operator's site) from its config and an endpoint,
what each records, and how metrics come out of the records: the same plan its simulated
run composes (:func:`~lagless.run.run_plan`), so a live run and a simulated run share
every piece but the link. :func:`get_servable` finds one by name; a name that is not
servable is refused with the list of servable ones.
"""

from __future__ import annotations

from lagless.errors import ConfigError
from lagless.run import LocalHalf, Plan, RemoteHalf

__all__ = ["LocalHalf", "Plan", "RemoteHalf", "get_servable", "servable"]


def _plans() -> dict[str, Plan]:
    from lagless.scenarios import scenarios

    return {name: scenario.plan() for name, scenario in scenarios().items()}


def servable() -> tuple[str, ...]:
    """The names of the scenarios that can be served live."""
    return tuple(_plans())


def get_servable(name: str) -> Plan:
    """The plan of scenario ``name``; any other name is refused in one line."""
    plans = _plans()
    plan = plans.get(name)
    if plan is None:
        raise ConfigError(f"scenario {name!r} cannot be served live; servable scenarios: {', '.join(plans)}")
    return plan
