"""A space scenario's trial as a plan of two halves: what ``lagless serve remote|local
catching`` (or ``contact``) runs, one half on each machine.

A live run is one trial: the first attempt of the simulated run's first trial, its launch
and its random streams drawn from the seed as the simulated run draws them. Its length is
the scenario's longest trial (``duration``, or when 0 the slowest push's time limit): the
local side cannot know when the robot site's referee decided, so a live trial does not end
early. The remote side keeps its own control step (the position servo) behind the safety
layer. The metrics are that trial's, from the two halves' series:

* local: the operator's port (:func:`~lagless.systems.space.report.operator_metrics`), the
  share of each model in use and the switches to the local model;
* remote: the contacts and the first one's verdict (``outcome``: catch, hit or miss);
* joint: the on-line estimator's ``prediction_rmse_m`` and the local model's error.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from lagless.config import as_dict
from lagless.link import Capabilities, ChannelConfig, Endpoint
from lagless.operators import device_preset
from lagless.results import MetricValue, RunResult
from lagless.run import LocalHalf, Plan, RemoteHalf, Streams
from lagless.systems.space.halves import HandFactory, PodLocalHalf, PodRemoteHalf, StopRule
from lagless.systems.space.propagation import CONTROL_STEP
from lagless.systems.space.report import (
    converged_errors,
    free_flight_end,
    local_model_error,
    model_share,
    operator_metrics,
    rmse_xy,
    trial_result,
)
from lagless.systems.space.setup import Launch, SpaceConfig, setup_of
from lagless.systems.space.trial import RECORD_EVERY

__all__ = ["TrialScenario", "trial_plan"]

_OUTCOMES = {0: "miss", 1: "catch", 2: "hit"}  # the first contact's verdict, as recorded


class TrialScenario(Protocol):
    """How a space scenario's trial is set up, for :func:`trial_plan`."""

    def launch(self, config: Any, draw: np.random.Generator | None) -> Launch:
        """The trial's launch (``draw``: the launch's own generator, if it is drawn)."""
        ...

    def launch_time(self, config: Any) -> float:
        """When the pod is launched [s] (known to both sides: a parameter)."""
        ...

    def hand(self, config: Any) -> HandFactory:
        """The simulated operator of the trial."""
        ...

    def stop_rule(self, config: Any) -> StopRule | None:
        """What ends a simulated trial early (None: its time limit)."""
        ...

    def longest(self, config: Any) -> float:
        """The longest trial [s]: a live trial's length."""
        ...

    def contact_y(self, config: Any) -> float:
        """The contact line's y [m]: where a pod's free flight ends without a contact."""
        ...


def _link_configs(config: SpaceConfig) -> tuple[ChannelConfig, ChannelConfig]:
    """Each direction half the round-trip delay, with the station's jitter and loss."""
    lp = config.link
    channel = ChannelConfig(delay=config.delay / 2, jitter=lp.jitter, loss=lp.loss)
    return channel, channel


def _capabilities(config: SpaceConfig, side: str) -> Capabilities:
    """The operator's haptic device, or the robot (three slides, their travel, the drives'
    force limit, the servo's stiffest axis)."""
    if side == "local":
        return device_preset(config.link.device).capabilities()
    kp, _, _ = config.world.gains
    return Capabilities(3, (0.19, 0.133, 0.095), config.world.force_limit, float(max(kp.max(), 1.0)))


def _local_metrics(config: SpaceConfig, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    switches = series["switches"]
    return {
        **operator_metrics([series], config.link.energy_tolerance),
        "model_active_share": model_share([series]),
        "switches_to_local": int(switches[-1]) if switches.size else 0,
    }


def _remote_metrics(config: SpaceConfig, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    contacts, first = series["contacts"], series["first_contact"]
    return {
        "contacts": int(contacts[-1]) if contacts.size else 0,
        "outcome": _OUTCOMES[int(first[-1])] if first.size else "miss",
    }


def _time(series: dict[str, np.ndarray]) -> np.ndarray:
    """The sample times [s] of a trial's series (every 2 ms from 0)."""
    return np.arange(len(series["pod_true"])) * CONTROL_STEP


def trial_plan(name: str, scenario: TrialScenario, streams: Callable[[int], Streams]) -> Plan:
    """The plan of scenario ``name``'s live trial (see the module notes); ``streams``: the
    seed's streams as the simulated run's first trial draws them (the remote half's are the
    launch's generator or none, then the world's and the tracker's; the local half's the
    operator's)."""

    def build_remote(
        config: Any, endpoint: Endpoint, rngs: tuple[np.random.Generator, ...], live: bool
    ) -> RemoteHalf:
        *draw, world_rng, tracker_rng = rngs
        launch = scenario.launch(config, draw[0] if draw else None)
        stop = scenario.stop_rule(config)
        return PodRemoteHalf(setup_of(config), launch, endpoint, world_rng, tracker_rng, stop)

    def build_local(
        config: Any, endpoint: Endpoint, rngs: tuple[np.random.Generator, ...], live: bool
    ) -> LocalHalf:
        return PodLocalHalf(setup_of(config), endpoint, scenario.hand(config), rngs[0])

    def joint_metrics(config: Any, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
        time, truth = _time(series), series["pod_true"]
        contacts = np.flatnonzero(series["contacts"] > 0)
        first = float(time[contacts[0]]) if contacts.size else None
        end = min(free_flight_end(time, truth, first, scenario.contact_y(config)), float(time[-1]))
        start = scenario.launch_time(config) + config.delay + config.settle
        errors = converged_errors(time, truth, series["pod_predicted"], series["prediction_time"], start, end)
        return {
            "prediction_rmse_m": rmse_xy([errors]),
            "local_model_error_m": local_model_error([(time, series)], config.delay),
        }

    def result(
        config: Any, seed: int, t: np.ndarray, series: dict[str, np.ndarray], metrics: dict[str, MetricValue]
    ) -> RunResult:
        what = f"live trial, {config.mode} display, {config.delay:g} s"
        return trial_result(name, as_dict(config), seed, t, series, metrics, what, config.delay)

    return Plan(
        name=name,
        streams=streams,
        link_configs=_link_configs,
        build_remote=build_remote,
        build_local=build_local,
        capabilities=_capabilities,
        remote_metrics=_remote_metrics,
        local_metrics=_local_metrics,
        joint_metrics=joint_metrics,
        result=result,
        own_control=True,
        record=RECORD_EVERY,
        duration=scenario.longest,
    )
