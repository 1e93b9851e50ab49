"""The scenarios that can be served live, each declared as its two halves.

A servable scenario says how to build its remote half (the world and the robot site) and
its local half (the operator's site) from its config and an endpoint, what each records,
and how metrics come out of the records: the same functions its simulated run composes, so
a live run and a simulated run share every piece but the link. :func:`get_servable` finds
one by name; a scenario not (yet) declared here is refused with the list of servable ones.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from lagless.errors import ConfigError
from lagless.link import Capabilities, ChannelConfig, Endpoint
from lagless.results import MetricValue, RunResult
from lagless.scenarios.halves import LocalHalf, RemoteHalf, Series

__all__ = ["LiveScenario", "LocalHalf", "RemoteHalf", "get_servable", "servable"]


@dataclass(frozen=True)
class LiveScenario:
    """A scenario's two halves, as a live run builds them.

    name: the scenario's registered name
    streams: seed → (link generator, sensor generator), as the simulated run splits the seed
    link_configs: config → (forward, backward) channel impairments
    build_remote: (config, endpoint, sensor generator) → the remote half
    build_local: (config, endpoint) → the local half
    capabilities: (config, side) → what the side's device can do, for the handshake
    remote_metrics, local_metrics: (config, the half's series) → its metrics
    joint_metrics: (config, both halves' series) → the metrics that need both
    result: (config, seed, time, series, metrics) → the run's result
    own_control: the remote side has a control step of its own (a model-mediated side),
        which the safety layer keeps (:class:`~lagless.safety.SafeCommandedSide`) instead
        of replacing it (:class:`~lagless.safety.SafeRemoteSide`)
    """

    name: str
    streams: Callable[[int], tuple[np.random.Generator, np.random.Generator]]
    link_configs: Callable[[Any], tuple[ChannelConfig, ChannelConfig]]
    build_remote: Callable[[Any, Endpoint, np.random.Generator], RemoteHalf]
    build_local: Callable[[Any, Endpoint], LocalHalf]
    capabilities: Callable[[Any, str], Capabilities]
    remote_metrics: Callable[[Any, Series], dict[str, MetricValue]]
    local_metrics: Callable[[Any, Series], dict[str, MetricValue]]
    joint_metrics: Callable[[Any, Series], dict[str, MetricValue]]
    result: Callable[[Any, int, np.ndarray, Series, dict[str, MetricValue]], RunResult]
    own_control: bool = False


def _direct() -> LiveScenario:
    from lagless.operators import device_preset
    from lagless.systems.direct import scenario as direct
    from lagless.systems.direct.world import JOINT_RANGE

    def capabilities(config: direct.DirectConfig, side: str) -> Capabilities:
        if side == "local":
            return device_preset(config.device).capabilities()
        # The robot: three slides, their travel, the drive rating, the position stiffness.
        travel = (JOINT_RANGE, JOINT_RANGE, JOINT_RANGE)
        return Capabilities(3, travel, config.robot_force_limit, config.robot_stiffness)

    return LiveScenario(
        name="direct",
        streams=direct.direct_streams,
        link_configs=direct.direct_link_configs,
        build_remote=direct.DirectRemoteHalf,
        build_local=direct.DirectLocalHalf,
        capabilities=capabilities,
        remote_metrics=lambda config, series: direct.robot_metrics(series),
        local_metrics=direct.operator_metrics,
        joint_metrics=direct.tracking_metrics,
        result=direct.direct_result,
    )


def _xu() -> LiveScenario:
    from lagless.systems.pointcloud import report as xu_report
    from lagless.systems.pointcloud import sides as xu_sides

    return LiveScenario(
        name="xu_exploration",
        streams=xu_sides.xu_streams,
        link_configs=xu_sides.xu_link_configs,
        build_remote=xu_sides.XuRemoteHalf,
        build_local=lambda config, endpoint: xu_sides.XuLocalHalf(config, endpoint, live=True),
        capabilities=xu_sides.xu_capabilities,
        remote_metrics=xu_report.xu_remote_metrics,
        local_metrics=xu_report.xu_local_metrics,
        joint_metrics=xu_report.xu_joint_metrics,
        result=xu_report.xu_result,
        own_control=True,
    )


_SERVABLE: dict[str, Callable[[], LiveScenario]] = {"direct": _direct, "xu_exploration": _xu}


def servable() -> tuple[str, ...]:
    """The names of the scenarios that can be served live."""
    return tuple(_SERVABLE)


def get_servable(name: str) -> LiveScenario:
    """The live declaration of scenario ``name``; any other name is refused in one line."""
    build = _SERVABLE.get(name)
    if build is None:
        raise ConfigError(
            f"scenario {name!r} cannot be served live; servable scenarios: {', '.join(_SERVABLE)}"
        )
    return build()
