"""The run loop: every scenario is a plan and two halves, composed in one way.

A scenario's two halves share nothing but a link's packets:

* the **remote half** (:class:`RemoteHalf`): the world, the robot, its sensors, the
  estimation and the remote side;
* the **local half** (:class:`LocalHalf`): the operator (simulated or a person), the device,
  and the feedback or local model.

Its **plan** (:class:`Plan`) says how to build each half from the config, how a seed splits
into the halves' random streams, what the link's two directions are, and how metrics and
the result come out of the recorded series. The same plan runs

* in simulation, by :func:`run_plan`: both halves over a :class:`~lagless.link.SimulatedLink`
  in one scheduler, or the robot site in a process of its own where the delay allows
  (:mod:`lagless.split_run`, same results);
* live, one half per process, by :mod:`lagless.live` (``lagless serve remote|local``), with
  the same half code.

Within a tick the local half's components run first, then its recorder, then the remote
half's (:func:`schedule_robot_site`: control, world, sense) and its recorder.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from lagless.clock import Rate, RunTiming, Scheduler, StepFn, ticks_for
from lagless.link import Capabilities, ChannelConfig, Endpoint, SimulatedLink
from lagless.local import LocalSide
from lagless.messages import Message
from lagless.metrics import link_metrics, timing_metrics
from lagless.recorder import Recorder
from lagless.results import MetricValue, RunResult
from lagless.safety import CartesianSide
from lagless.scenarios.base import ProgressFn

__all__ = [
    "EVERY_TICK",
    "Extra",
    "HalfDefaults",
    "LocalHalf",
    "Plan",
    "RemoteHalf",
    "Series",
    "SideControl",
    "SitesRun",
    "Streams",
    "record_site",
    "run_plan",
    "run_sites",
    "schedule_robot_site",
    "symmetric_channels",
]

Series = dict[str, np.ndarray]

EVERY_TICK = Rate(1)
"""The default recording rate: every tick."""


class Streams(NamedTuple):
    """A run's random streams, as its seed gives them: the link's (each direction gets a
    child of it, as :class:`~lagless.link.SimulatedLink` spawns them), the remote half's and
    the local half's."""

    link: np.random.Generator
    remote: tuple[np.random.Generator, ...] = ()
    local: tuple[np.random.Generator, ...] = ()


class RemoteHalf(Protocol):
    """The robot site of a scenario: its world, robot, sensors and remote side."""

    @property
    def layout(self) -> dict[str, int]:
        """The recorded series and their widths, in the order of :meth:`row`."""
        ...

    @property
    def remote(self) -> CartesianSide:
        """The remote side, for the safety layer to wrap."""
        ...

    def schedule(self, scheduler: Scheduler, control: StepFn | None = None) -> None:
        """Add the half's components, with ``control`` as the control step (default: the
        remote side's own)."""
        ...

    def row(self) -> list[float]: ...

    def finish(self, series: Series) -> None:
        """Convert the recorded series in place, once the run ended."""
        ...

    def outcome(self) -> Any:
        """What the run leaves on the robot site besides its series (picklable; None for
        most scenarios)."""
        ...

    def over(self, t: float) -> bool:
        """Whether the run is over at ``t`` [s] (polled every 100 ticks)."""
        ...

    def close(self) -> None:
        """Stop the half's workers, if any, once the run ended."""
        ...


class HalfDefaults:
    """What most halves do at the end of a run: nothing to convert, nothing to stop, no
    outcome, and no end before the duration (a half may subclass it for these)."""

    def finish(self, series: Series) -> None:
        """Nothing to convert."""

    def outcome(self) -> Any:
        """No outcome."""
        return None

    def over(self, t: float) -> bool:
        """Never over before the duration."""
        return False

    def close(self) -> None:
        """Nothing to stop."""


class LocalHalf(Protocol):
    """The operator's site of a scenario: the operator, the device and the local side."""

    @property
    def layout(self) -> dict[str, int]: ...

    @property
    def local(self) -> LocalSide:
        """The local side, for a live run to watch its link."""
        ...

    def schedule(self, scheduler: Scheduler) -> None: ...

    def row(self) -> list[float]: ...

    def finish(self, series: Series) -> None: ...

    def close(self) -> None: ...


class _Stepped(Protocol):
    def step(self) -> None: ...


class _Side(Protocol):
    def control(self, tick: int, t: float) -> None: ...

    def sense(self, tick: int, t: float) -> None: ...


Extra = tuple[str, Rate | str, StepFn]
"""A component added to the robot site's schedule: its name, its rate and its step."""


def schedule_robot_site(
    scheduler: Scheduler,
    remote: _Side,
    world: _Stepped,
    control: StepFn | None = None,
    *,
    before_physics: Sequence[Extra] = (),
    after_physics: Sequence[Extra] = (),
) -> None:
    """Add the robot site's tick to ``scheduler``, in this order: "remote_control"
    (``control``, default the remote side's own), the ``before_physics`` components, "world"
    (one physics step), the ``after_physics`` components, "remote_sense"; the three named
    ones at the robot control rate. Every scenario's robot site runs this schedule."""
    scheduler.add("remote_control", "robot_control", remote.control if control is None else control)
    for name, rate, step in before_physics:
        scheduler.add(name, rate, step)
    scheduler.add("world", "robot_control", lambda tick, t: world.step())
    for name, rate, step in after_physics:
        scheduler.add(name, rate, step)
    scheduler.add("remote_sense", "robot_control", remote.sense)


class _Recorded(Protocol):
    @property
    def layout(self) -> dict[str, int]: ...

    def row(self) -> list[float]: ...


def record_site(scheduler: Scheduler, name: str, half: _Recorded, duration: float, every: Rate) -> Recorder:
    """Add the component ``name`` that records ``half``'s row ``every`` so many ticks for
    ``duration`` [s], after the components added so far; return its recorder."""
    recorder = Recorder(-(-ticks_for(duration) // every.period), half.layout, half.row)
    scheduler.add(name, every, lambda tick, t: recorder.sample(t))
    return recorder


@dataclass
class SitesRun:
    """What :func:`run_sites` returns: the timing, the sample times [s], both halves' series
    (finished) and the remote half's :meth:`~RemoteHalf.outcome`."""

    timing: RunTiming
    time: np.ndarray
    series: Series
    outcome: Any


def run_sites(
    local: LocalHalf,
    remote: RemoteHalf,
    link: SimulatedLink,
    duration: float,
    *,
    record: Rate = EVERY_TICK,
    split: bool = False,
    on_progress: ProgressFn | None = None,
    profile: bool = False,
) -> SitesRun:
    """Run both halves over ``link`` for ``duration`` [s], or until the remote half says it is
    over, recording each half's row ``record`` so many ticks; close both at the end.

    split: run the robot site in a process of its own where the link's delay allows it
    (:func:`~lagless.split_run.split_window`); the results are the same.
    """
    from lagless.split_run import run_split, split_window

    n = ticks_for(duration)
    window = split_window(link) if split else 0
    operator_site = Scheduler()
    robot_site = Scheduler() if window > 0 else operator_site  # unsplit: one scheduler, both sites
    local.schedule(operator_site)
    local_recorder = record_site(operator_site, "local_recorder", local, duration, record)
    remote.schedule(robot_site)
    remote_recorder = record_site(robot_site, "remote_recorder", remote, duration, record)
    report = None if on_progress is None else (lambda done: on_progress(done / max(n, 1)))

    def stop() -> bool:
        return remote.over(robot_site.time)

    def robot_site_result() -> tuple[Series, Any]:
        series = remote_recorder.result()[1]
        remote.finish(series)
        return series, remote.outcome()

    try:
        if window > 0:
            timing, (remote_series, outcome) = run_split(
                operator_site,
                robot_site,
                link,
                n,
                window,
                remote_result=robot_site_result,
                remote_stop=stop,
                on_progress=report,
                profile=profile,
            )
        else:
            timing = operator_site.run(n, on_progress=report, should_stop=stop, profile=profile)
            remote_series, outcome = robot_site_result()
    finally:
        remote.close()
        local.close()
    t, local_series = local_recorder.result()
    local.finish(local_series)
    return SitesRun(timing, t, {**local_series, **remote_series}, outcome)


class _Impaired(Protocol):
    @property
    def delay(self) -> float: ...
    @property
    def jitter(self) -> float: ...
    @property
    def loss(self) -> float: ...


def symmetric_channels(config: _Impaired) -> tuple[ChannelConfig, ChannelConfig]:
    """The (forward, backward) channels of a config with a round-trip ``delay`` [s], a
    ``jitter`` [s] and a ``loss`` [-]: each direction half the delay, with that jitter and loss."""
    channel = ChannelConfig(delay=config.delay / 2, jitter=config.jitter, loss=config.loss)
    return channel, channel


MetricsFn = Callable[[Any, Series], dict[str, MetricValue]]


class SideControl(NamedTuple):
    """How a remote side is driven, for the live safety layer: ``own`` whether it keeps a
    control step of its own (see :attr:`Plan.own_control`), ``drive_messages`` the message
    types that drive it without a position (see :attr:`Plan.drive_messages`)."""

    own: bool
    drive_messages: tuple[type[Message], ...] = ()


@dataclass(frozen=True)
class Plan:
    """A scenario's plan: how to build and run its two halves, and read the result.

    name: the scenario's registered name
    streams: seed → the run's :class:`Streams`
    link_configs: config → the (forward, backward) channels
    build_remote: (config, endpoint, remote streams, live) → the remote half; ``live`` is true
        in a live run whose robot side keeps slow work (perception) off its control loop
    build_local: (config, endpoint, local streams, live) → the local half; ``live`` is true
        in a live run, where the half may move slow work off the haptic loop
    capabilities: (config, side) → what the side's device can do, for the handshake
    remote_metrics, local_metrics: (config, the half's series) → its metrics
    joint_metrics: (config, both halves' series) → the metrics that need both
    result: (config, seed, time, series, metrics) → the run's result
    own_control: the remote side has a control step of its own (a model-mediated side),
        which the live safety layer keeps (:class:`~lagless.safety.SafeCommandedSide`)
        instead of replacing it (:class:`~lagless.safety.SafeRemoteSide`)
    record: how often the halves' rows are recorded
    split: config → whether a simulated run puts the robot site in a process of its own
        where the delay allows
    extra_metrics: (config, seed) → metrics of a simulated run beyond the halves' (another
        run's, for a comparison), or None
    duration: config → the run's length [s] (default: the config's ``duration``)
    drive_messages: message types that drive a side of its own control without a position
        (a wave variable): the live safety layer takes each as a command to stay where the
        robot is, and passes it on to the side
    control: config → the remote side's :class:`SideControl`, for a plan whose sides depend
        on the config (a coupling); None: ``own_control`` and ``drive_messages`` for every
        config
    """

    name: str
    streams: Callable[[int], Streams]
    link_configs: Callable[[Any], tuple[ChannelConfig, ChannelConfig]]
    build_remote: Callable[[Any, Endpoint, tuple[np.random.Generator, ...], bool], RemoteHalf]
    build_local: Callable[[Any, Endpoint, tuple[np.random.Generator, ...], bool], LocalHalf]
    capabilities: Callable[[Any, str], Capabilities]
    remote_metrics: MetricsFn
    local_metrics: MetricsFn
    joint_metrics: MetricsFn
    result: Callable[[Any, int, np.ndarray, Series, dict[str, MetricValue]], RunResult]
    own_control: bool = False
    record: Rate = EVERY_TICK
    split: Callable[[Any], bool] = lambda config: False
    extra_metrics: Callable[[Any, int], dict[str, MetricValue]] | None = None
    duration: Callable[[Any], float] = lambda config: float(config.duration)
    drive_messages: tuple[type[Message], ...] = ()
    control: Callable[[Any], SideControl] | None = None

    def side_control(self, config: Any) -> SideControl:
        """How the live safety layer guards the remote side of a run with ``config``."""
        if self.control is not None:
            return self.control(config)
        return SideControl(self.own_control, self.drive_messages)


def run_plan(
    plan: Plan,
    config: Any,
    *,
    seed: int = 0,
    on_progress: ProgressFn | None = None,
    profile: bool = False,
) -> RunResult:
    """A simulated run of ``plan`` with ``config`` for its duration [s]: both halves
    over a simulated link (:func:`run_sites`), every random draw from ``seed``; its metrics
    are the halves', the joint ones, the extra ones, the link's and the run's timing."""
    streams = plan.streams(seed)
    link = SimulatedLink(*plan.link_configs(config), streams.link)
    remote = plan.build_remote(config, link.remote, streams.remote, False)
    local = plan.build_local(config, link.local, streams.local, False)
    run = run_sites(
        local,
        remote,
        link,
        plan.duration(config),
        record=plan.record,
        split=plan.split(config),
        on_progress=on_progress,
        profile=profile,
    )
    timing, series = run.timing, run.series
    metrics: dict[str, MetricValue] = {
        **plan.local_metrics(config, series),
        **plan.remote_metrics(config, series),
        **plan.joint_metrics(config, series),
        **({} if plan.extra_metrics is None else plan.extra_metrics(config, seed)),
        **link_metrics(link.forward.stats, link.backward.stats, timing.sim_time_s),
        **timing_metrics(timing.sim_time_s, timing.wall_time_s),
    }
    result = plan.result(config, seed, run.time, series, metrics)
    result.timing = timing
    return result
